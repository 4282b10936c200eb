//! The high-fidelity drop: statics, energy, step convergence, and the dry-friction whirl.

use std::f64::consts::PI;

use touchdown::config::{BallDynamics, DropConfig, MachineConfig, SupportKind};
use touchdown::model::ball_bearing::{Ball, BallBearing, Races};
use touchdown::model::contact::{Stribeck, hertz_force_n, line_contact_stiffness};
use touchdown::model::rotor::{Dof, Rotor, dof};
use touchdown::sim::drop::{DropSystem, simulate, simulate_from};
use touchdown::sim::integrator::{OdeSystem, Rk4};
use touchdown::sim::trace::DropSummary;

fn paper() -> MachineConfig {
    MachineConfig::paper().unwrap()
}

fn options(config: &MachineConfig, support: SupportKind, duration_s: f64) -> DropConfig {
    let mut o = config.drop.clone().unwrap();
    o.support = support;
    o.duration_s = duration_s;
    o
}

fn run(config: &MachineConfig, o: &DropConfig) -> (DropSystem, DropSummary, Vec<f64>) {
    let mut system = DropSystem::new(config, o, None).unwrap();
    let (summary, y) = simulate(&mut system, o, |_, _| true).unwrap();
    (system, summary, y)
}

/// Peak contact force and penetration of two runs agree within 1% (and there was contact).
fn assert_within_one_percent(a: &DropSummary, b: &DropSummary) {
    assert!(a.max_contact_force_n > 100.0);
    assert!(
        (a.max_contact_force_n / b.max_contact_force_n - 1.0).abs() < 0.01,
        "{} vs {} N",
        a.max_contact_force_n,
        b.max_contact_force_n
    );
    assert!(
        (a.max_penetration_um / b.max_penetration_um - 1.0).abs() < 0.01,
        "{} vs {} um",
        a.max_penetration_um,
        b.max_penetration_um
    );
}

/// Static reactions of a beam on two supports under its own weight and disks (statics).
fn reactions(rotor: &Rotor, za: f64, zb: f64) -> (f64, f64) {
    let f = rotor.gravity_force_n();
    let (mut total, mut moment) = (0.0, 0.0);
    for (node, z) in rotor.node_positions_m.iter().enumerate() {
        let fy = -f[dof(node, Dof::Y)];
        total += fy;
        moment += fy * (z - za);
        // Nodal moments of the consistent load about x add to the balance: M_α = −∂/∂z ...
        moment -= f[dof(node, Dof::Alpha)];
    }
    let wb = moment / (zb - za);
    (total - wb, wb)
}

/// A rotor at (nearly) zero speed set down on fixed bearings settles where gravity is carried by
/// the rotor–inner-race line contact (Palmgren) in series with the ball set (Hertz with the
/// quasi-static load distribution): journal drop = clearance + δ_line + δ_bearing. The rotor is
/// set down touching at the bottom (lowered rigidly by the clearance), so it bounces only
/// vertically; a rotor released from the centre would also rock in the clearance, rolling on
/// its free inner races.
#[test]
fn resting_rotor_settles_at_hertzian_deflection() {
    let mut config = paper();
    config.rotor.drop_speed_rpm = 1e-3;
    config.rotor.unbalances.clear();
    // Strong contact damping settles the bounce sooner; it does not move the static equilibrium.
    config
        .auxiliary_bearing
        .as_mut()
        .unwrap()
        .contact_damping_s_m = 5.0;
    let clearance = config
        .auxiliary_bearing
        .as_ref()
        .unwrap()
        .radial_clearance_m;
    let o = options(&config, SupportKind::Fixed, 0.3);
    let mut system = DropSystem::new(&config, &o, None).unwrap();
    let mut y0 = system.initial_state();
    let nodes = Rotor::from_config(&config.rotor).node_count();
    for node in 0..nodes {
        y0[dof(node, Dof::Y)] -= clearance;
    }
    let mut tail = Vec::new();
    simulate_from(&mut system, &o, y0, |s, _| {
        if s.time_s > 0.25 {
            tail.push(
                s.bearings
                    .iter()
                    .map(|b| b.journal_xy_m[1])
                    .collect::<Vec<_>>(),
            );
        }
        true
    })
    .unwrap();
    let ab = config.auxiliary_bearing.as_ref().unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    let (wa, wb) = reactions(&rotor, ab.positions_m[0], ab.positions_m[1]);
    let bearing = BallBearing::from_config(ab);
    let kl = line_contact_stiffness(
        ab.bearing.width_m,
        ab.bearing.young_modulus_pa,
        ab.bearing.poisson_ratio,
    );
    for (b, w) in [wa, wb].into_iter().enumerate() {
        // The inner race's own weight rides on the balls too.
        let on_balls = w + bearing.inner_race_mass_kg * rotor.gravity_m_s2;
        let line = (w / kl).powf(0.9);
        let balls = radial_deflection(&bearing, on_balls);
        let predicted = ab.radial_clearance_m + line + balls;
        let mean: f64 = tail.iter().map(|v| -v[b]).sum::<f64>() / tail.len() as f64;
        assert!(
            (mean - predicted).abs() < 0.01 * (line + balls),
            "bearing {b}: W = {w:.0} N, journal drop {mean:e} m vs {predicted:e} m"
        );
    }
}

/// Inner-race displacement that makes the quasi-static balls carry `load_n` (downward), with the
/// cage where the drop starts it (ball 0 on +x, so two balls straddle the bottom).
fn radial_deflection(b: &BallBearing, load_n: f64) -> f64 {
    let force = |d: f64| -> f64 {
        let races = Races {
            inner_xy_m: [0.0, -d],
            cage_angle_rad: 0.0,
            ..Races::default()
        };
        (0..b.ball_count)
            .map(|j| {
                b.equilibrium_ball(&races, j, Ball::default())
                    .1
                    .force_on_inner_n[1]
            })
            .sum()
    };
    let (mut lo, mut hi) = (0.0, 2e-4);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if force(mid) < load_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Energy: the rotor's lost spin energy equals the work of friction, contact damping and drag,
/// plus what the inner races and the lateral motion gained, within 1%. (Spinning an inner race
/// up from rest by friction dissipates as much as the race gains, so both terms matter.)
#[test]
fn lost_spin_energy_matches_dissipation() {
    let config = paper();
    let o = options(&config, SupportKind::Soft, 0.08);
    let (system, summary, y) = run(&config, &o);
    let e0 = system.energy(&system.initial_state());
    let e1 = system.energy(&y);
    let lost = e0.rotor_spin_j - e1.rotor_spin_j;
    let dissipated: f64 = summary.dissipated_j[..4].iter().sum();
    let gained = (e1.inner_spin_j - e0.inner_spin_j)
        + (e1.lateral_kinetic_j - e0.lateral_kinetic_j)
        + (e1.potential_j - e0.potential_j);
    assert!(lost > 100.0, "the drop must brake the rotor: {lost} J");
    let residual = lost - dissipated - gained;
    assert!(
        residual.abs() < 0.01 * lost,
        "lost {lost:.1} J, dissipated {dissipated:.1} J, gained {gained:.1} J, residual {residual:.2} J"
    );
    assert!(
        summary.dissipated_j.iter().all(|&w| w >= 0.0),
        "dissipation is never negative: {:?}",
        summary.dissipated_j
    );
    // The summary's balance (issue 20, 5): the bearings' shares add up to the totals, and it
    // closes as the one above.
    let balance = summary
        .energy
        .as_ref()
        .expect("an offline drop has its balance");
    assert_eq!(balance.bearings.len(), 2);
    let shares = |f: fn(&touchdown::sim::trace::BearingEnergy) -> f64| -> f64 {
        balance.bearings.iter().map(f).sum()
    };
    for (k, share) in [
        shares(|b| b.friction_heat_j),
        shares(|b| b.contact_damping_j),
        shares(|b| b.drag_heat_j),
        shares(|b| b.damper_j),
    ]
    .into_iter()
    .enumerate()
    {
        let total = summary.dissipated_j[k];
        assert!(
            (share - total).abs() <= 1e-9 * total.abs().max(1.0),
            "term {k}: shares {share} J, total {total} J"
        );
    }
    assert!(
        (balance.mechanical_lost_j - balance.dissipated_j - residual).abs() < 1e-6 * lost,
        "{balance:?} against residual {residual} J"
    );
}

/// The chosen step is converged: over the first impacts, peak contact force and penetration
/// change by less than 1% when the step is halved.
#[test]
fn time_step_is_converged() {
    let config = paper();
    let mut coarse = options(&config, SupportKind::Soft, 0.03);
    let mut fine = coarse.clone();
    coarse.time_step_s = config.drop.as_ref().unwrap().time_step_s;
    fine.time_step_s = coarse.time_step_s / 2.0;
    let (_, a, _) = run(&config, &coarse);
    let (_, b, _) = run(&config, &fine);
    assert_within_one_percent(&a, &b);
}

/// The paper's section 8 picture without the damper: on the soft support the rotor whirls
/// backward with large sustained contact force; the fixed outer race gives larger contact
/// forces but smaller excursions than the soft support.
#[test]
fn soft_support_whirls_backward_and_fixed_is_stiffer() {
    let config = paper();
    let (_, soft, _) = run(&config, &options(&config, SupportKind::Soft, 0.25));
    let (_, fixed, _) = run(&config, &options(&config, SupportKind::Fixed, 0.25));
    assert!(soft.backward_whirl, "{soft:?}");
    assert!(soft.whirl_ratio < 0.0);
    assert!(
        fixed.max_contact_force_n > soft.max_contact_force_n,
        "fixed {} N vs soft {} N",
        fixed.max_contact_force_n,
        soft.max_contact_force_n
    );
    assert!(
        fixed.max_penetration_um < soft.max_penetration_um,
        "fixed {} um vs soft {} um",
        fixed.max_penetration_um,
        soft.max_penetration_um
    );
}

/// A Jeffcott rotor (mass m, stiffness k, damping c) in a clearance with Coulomb friction μ
/// against a stator of stiffness k_s whirls backward, slipping, at |ω| solving
/// m ω² − (c/μ)|ω| − k = 0 (radial balance F_N = (mω² − k) r, tangential μ F_N = c |ω| r;
/// validation.md, after Black and Crandall), at the radius where k_s (r − c) = F_N.
///
/// Started on that orbit, the contact and friction laws hold it there. The branch is not an
/// attractor: d/d|ω| [μ(mω² − k) − c|ω|] = 2μm|ω| − c > 0 at the root, so a disturbance grows
/// with rate (2μm|ω| − c)/m (190 /s here) toward the stator-limited whirl; the run is kept to
/// 30 ms, where round-off has not grown.
#[test]
fn jeffcott_dry_friction_whirl_speed() {
    struct Jeffcott {
        m: f64,
        k: f64,
        c: f64,
        ks: f64,
        clearance: f64,
        spin_r: f64,
        friction: Stribeck,
    }
    impl OdeSystem for Jeffcott {
        fn state_len(&self) -> usize {
            4
        }
        fn derivative(&mut self, _t: f64, y: &[f64], dy: &mut [f64]) {
            let (x, yy, vx, vy) = (y[0], y[1], y[2], y[3]);
            let r = x.hypot(yy);
            let (mut fx, mut fy) = (-self.k * x - self.c * vx, -self.k * yy - self.c * vy);
            if r > self.clearance {
                let n = [x / r, yy / r];
                let t = [-n[1], n[0]];
                let normal = hertz_force_n(self.ks, 1.0, r - self.clearance, 0.0, 0.0);
                let slip = vx * t[0] + vy * t[1] + self.spin_r;
                let f = self.friction.coefficient(slip) * normal;
                fx += -normal * n[0] - f * t[0];
                fy += -normal * n[1] - f * t[1];
            }
            dy[0] = vx;
            dy[1] = vy;
            dy[2] = fx / self.m;
            dy[3] = fy / self.m;
        }
    }
    let mu = 0.3;
    let mut sys = Jeffcott {
        m: 10.0,
        k: 1e6,
        c: 200.0,
        ks: 1e8,
        clearance: 5e-4,
        spin_r: 500.0 * 0.03,
        friction: Stribeck {
            static_friction: mu,
            dynamic_friction: mu,
            steepness_s_m: 1e4,
            decay_s_m: 0.0,
        },
    };
    let expected =
        (sys.c / mu + ((sys.c / mu).powi(2) + 4.0 * sys.m * sys.k).sqrt()) / (2.0 * sys.m);
    let radius = sys.ks * sys.clearance / (sys.ks - (sys.m * expected * expected - sys.k));
    let mut y = [radius, 0.0, 0.0, -expected * radius];
    let mut rk = Rk4::new(4);
    let dt = 2e-6;
    let mut angle = 0.0;
    let mut last = y[1].atan2(y[0]);
    let (mut t, mut t_start, mut a_start) = (0.0, 0.0, 0.0);
    let mut radius_error: f64 = 0.0;
    while t < 0.03 {
        rk.step(&mut sys, t, &mut y, dt);
        t += dt;
        let a = y[1].atan2(y[0]);
        let mut d = a - last;
        d -= 2.0 * PI * (d / (2.0 * PI)).round();
        angle += d;
        last = a;
        radius_error = radius_error.max((y[0].hypot(y[1]) / radius - 1.0).abs());
        if t_start == 0.0 && t >= 0.005 {
            t_start = t;
            a_start = angle;
        }
    }
    let whirl = (angle - a_start) / (t - t_start);
    assert!(whirl < 0.0, "backward: {whirl}");
    assert!(
        (whirl.abs() / expected - 1.0).abs() < 0.01,
        "whirl {} rad/s vs analytic {expected} rad/s",
        whirl.abs()
    );
    assert!(
        radius_error < 1e-3,
        "orbit radius drifted by {radius_error}"
    );
}

/// Before the first contact nothing but gravity acts on the rotor, so its mass centre falls
/// freely, y_c(t) = y_c(0) − g t²/2, however it bends and whatever its unbalance. The mass centre
/// of the FE rotor is rᵀ M q / rᵀ M r (r the rigid translation along y) plus the unbalance
/// offset Σ U sin ψ / m.
#[test]
fn centre_of_mass_falls_freely_until_contact() {
    let config = paper();
    let o = options(&config, SupportKind::Soft, 0.006);
    let (system, summary, y) = run(&config, &o);
    assert!(
        summary.first_contact_s.iter().all(Option::is_none),
        "no contact yet: {:?}",
        summary.first_contact_s
    );
    let rotor = Rotor::from_config(&config.rotor);
    let n = rotor.dof_count();
    let mut r = nalgebra::DVector::zeros(n);
    for node in 0..rotor.node_count() {
        r[dof(node, Dof::Y)] = 1.0;
    }
    let mr = &rotor.mass * &r;
    let spin_angle = |state: &[f64]| state[2 * n];
    let com = |state: &[f64]| {
        let geometric = nalgebra::DVector::from_column_slice(&state[..n]).dot(&mr) / r.dot(&mr);
        let offset: f64 = rotor
            .unbalances
            .iter()
            .map(|u| u.magnitude_kg_m * (spin_angle(state) + u.phase_rad).sin())
            .sum::<f64>()
            / rotor.mass_kg();
        geometric + offset
    };
    let fallen = com(&system.initial_state()) - com(&y);
    let expected = 0.5 * rotor.gravity_m_s2 * 0.006f64.powi(2);
    assert!(
        (fallen / expected - 1.0).abs() < 1e-6,
        "{fallen} m vs {expected} m"
    );
}

/// The multirate damper coupling: refreshing the FE film every 10 µs (the default) instead of
/// every 2.5 µs changes peak contact force and penetration over the first impacts by < 1%.
#[test]
fn film_refresh_interval_is_converged() {
    let config = paper();
    let sfd = config.sfd.as_ref().unwrap();
    let run_with = |interval_s: f64| {
        let mut o = options(&config, SupportKind::Sfd, 0.03);
        o.sfd_update_interval_s = interval_s;
        let film = touchdown::sim::drop_film::fe_film(sfd, true).unwrap();
        let mut system = DropSystem::new(&config, &o, Some(film)).unwrap();
        simulate(&mut system, &o, |_, _| true).unwrap().0
    };
    let default_interval = config.drop.as_ref().unwrap().sfd_update_interval_s;
    let a = run_with(default_interval);
    let b = run_with(default_interval / 4.0);
    assert_within_one_percent(&a, &b);
}

/// Heat balance of the thermal network (eq. 48): the drag and sliding heat that went in equals
/// what the lumps store above ambient plus what they gave to ambient, to 1%; and the heat warms
/// the balls.
#[test]
fn thermal_network_heat_balance() {
    let config = paper();
    let o = options(&config, SupportKind::Soft, 0.08);
    let (system, summary, y) = run(&config, &o);
    let heat_in = summary.dissipated_j[0] + summary.dissipated_j[2];
    let stored = system.heat_stored_j(&y);
    let lost = summary.dissipated_j[4];
    assert!(heat_in > 100.0, "{heat_in} J");
    assert!(
        ((stored + lost) / heat_in - 1.0).abs() < 0.01,
        "in {heat_in:.1} J, stored {stored:.1} J, lost {lost:.3} J"
    );
    assert!(summary.max_ball_temp_rise_c > 0.0);
}

/// The damper's benefit the paper's section 8 reports: with the squeeze film damper (Table 5,
/// 0.254 mm) the sustained contact force after the first whirl transient is far below the
/// soft support's, and the balls stay cooler.
#[test]
fn damper_cuts_sustained_contact_force_and_heating() {
    let config = paper();
    let mean_late_force = |support: SupportKind| {
        let o = options(&config, support, 0.3);
        let film = (support == SupportKind::Sfd).then(|| {
            touchdown::sim::drop_film::fe_film(config.sfd.as_ref().unwrap(), true).unwrap()
        });
        let mut system = DropSystem::new(&config, &o, film).unwrap();
        let (mut sum, mut n) = (0.0, 0usize);
        let (summary, _) = simulate(&mut system, &o, |s, _| {
            if s.time_s >= 0.2 {
                sum += s.bearings.iter().map(|b| b.contact_force_n).sum::<f64>()
                    / s.bearings.len() as f64;
                n += 1;
            }
            true
        })
        .unwrap();
        (sum / n as f64, summary.max_ball_temp_rise_c)
    };
    let (soft_force, soft_temp) = mean_late_force(SupportKind::Soft);
    let (sfd_force, sfd_temp) = mean_late_force(SupportKind::Sfd);
    assert!(
        sfd_force < 0.5 * soft_force,
        "sustained force with damper {sfd_force:.0} N vs soft {soft_force:.0} N"
    );
    assert!(
        sfd_temp < soft_temp,
        "ball temperature rise with damper {sfd_temp:.2} C vs soft {soft_temp:.2} C"
    );
}

/// The balls ring on their Hertz contacts far faster than a first impact lasts (a few ms), so
/// over the first impact the quasi-static balls (`[drop] balls = "quasi_static"`) must give the
/// dynamic balls' drop: on the soft support, where the balls' mass rides with the outer race.
#[test]
fn quasi_static_balls_give_the_first_impact_of_dynamic_balls() {
    let config = paper();
    let dynamic = options(&config, SupportKind::Soft, 0.012);
    let quasi_static = DropConfig {
        balls: BallDynamics::QuasiStatic,
        ..dynamic.clone()
    };
    let (_, d, _) = run(&config, &dynamic);
    let (_, q, y) = run(&config, &quasi_static);
    assert!(y.iter().all(|v| v.is_finite()));
    assert_eq!(d.first_contact_s, q.first_contact_s);
    assert!(d.max_contact_force_n > 1000.0, "{}", d.max_contact_force_n);
    let force = q.max_contact_force_n / d.max_contact_force_n - 1.0;
    let penetration = q.max_penetration_um / d.max_penetration_um - 1.0;
    assert!(
        force.abs() < 0.04,
        "force {} vs {} N",
        q.max_contact_force_n,
        d.max_contact_force_n
    );
    assert!(
        penetration.abs() < 0.005,
        "penetration {} vs {} um",
        q.max_penetration_um,
        d.max_penetration_um
    );
}
