//! The ball bearing model: load sharing, contact angles, centrifugal force and drag.

use std::f64::consts::PI;

use touchdown::config::MachineConfig;
use touchdown::model::ball_bearing::{Ball, BallBearing, Races};

fn bearing() -> BallBearing {
    let config = MachineConfig::paper().unwrap();
    BallBearing::from_config(config.auxiliary_bearing.as_ref().unwrap())
}

/// Quasi-static balls under an inner-race displacement −δ ŷ with the outer race fixed and ball 0
/// at the bottom: the upward force of the balls on the inner race and each ball's contact.
fn radial_load(b: &BallBearing, delta_m: f64) -> (f64, Vec<(f64, f64, f64)>) {
    let races = Races {
        inner_xy_m: [0.0, -delta_m],
        cage_angle_rad: -PI / 2.0,
        ..Races::default()
    };
    let mut fy = 0.0;
    let mut balls = Vec::new();
    for j in 0..b.ball_count {
        let (_, c) = b.equilibrium_ball(&races, j, Ball::default());
        fy += c.force_on_inner_n[1];
        balls.push((c.azimuth_rad, c.inner_load_n, c.outer_load_n));
    }
    (fy, balls)
}

/// Stribeck's load distribution for a radial load with zero clearance (Harris & Kotzalas §7):
/// Q(ψ) = Q_max cos^1.5 ψ on the loaded half, Q_max = F_r / (z J_r cos α), J_r(ε = 0.5) = 0.2288.
#[test]
fn radial_load_is_shared_as_stribeck_says() {
    let b = bearing();
    let target_n = 5000.0;
    let (mut lo, mut hi) = (0.0, 1e-4);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if radial_load(&b, mid).0 < target_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (fy, balls) = radial_load(&b, 0.5 * (lo + hi));
    assert!((fy - target_n).abs() < 1e-3 * target_n, "{fy}");
    let q_max = target_n / (b.ball_count as f64 * 0.2288 * b.contact_angle_rad.cos());
    for (azimuth, inner, outer) in balls {
        let psi = azimuth + PI / 2.0; // from the bottom
        let expect = if psi.cos() > 0.0 {
            q_max * psi.cos().powf(1.5)
        } else {
            0.0
        };
        assert!(
            (inner - expect).abs() < 0.03 * q_max,
            "ψ = {:.0}°: Q = {inner:.1} N vs {expect:.1} N",
            psi.to_degrees()
        );
        // Without centrifugal force the ball passes its load straight through.
        assert!((inner - outer).abs() < 1e-6 * q_max.max(1.0));
    }
}

/// The heaviest ball's deflection is Hertz's: δ = (Q/K_n)^(2/3) with inner and outer in series,
/// and the inner race moves δ/cos α (Harris & Kotzalas §7).
#[test]
fn heaviest_ball_deflection_is_hertzian() {
    let b = bearing();
    let delta_r = 20e-6;
    let (_, balls) = radial_load(&b, delta_r);
    let q0 = balls[0].1;
    let kn = touchdown::model::contact::series_point_stiffness(
        b.inner_stiffness_n_m15,
        b.outer_stiffness_n_m15,
    );
    let predicted = (q0 / kn).powf(2.0 / 3.0) / b.contact_angle_rad.cos();
    assert!(
        (predicted / delta_r - 1.0).abs() < 0.01,
        "{predicted} vs {delta_r}"
    );
}

/// A spinning cage presses every ball onto the outer race with m r ω_c² (eq. 27). The outer
/// contact's axial component wedges the ball against the axially held inner race, so at
/// equilibrium the outer load exceeds the inner by the centrifugal force, radially, and the
/// axial components cancel.
#[test]
fn centrifugal_force_loads_the_outer_race() {
    let b = bearing();
    let cage_speed = 1000.0;
    let races = Races {
        cage_speed_rad_s: cage_speed,
        ..Races::default()
    };
    let (ball, c) = b.equilibrium_ball(&races, 3, Ball::default());
    let fc = b.ball_mass_kg * (b.pitch_radius_m + ball.radial_m) * cage_speed * cage_speed;
    assert!(c.outer_load_n > c.inner_load_n);
    let radial =
        c.outer_load_n * c.outer_angle_rad.cos() - c.inner_load_n * c.inner_angle_rad.cos();
    assert!((radial - fc).abs() < 1e-6 * fc, "{radial} vs {fc}");
    let axial = c.outer_load_n * c.outer_angle_rad.sin() - c.inner_load_n * c.inner_angle_rad.sin();
    assert!(axial.abs() < 1e-6 * fc, "axial balance: {axial}");
}

/// Palmgren's viscous torque grows as n^(2/3) above ν₀n = 2000 and opposes the spin.
#[test]
fn drag_torque_opposes_spin() {
    let b = bearing();
    let t1 = b.drag.viscous_n_m(1000.0);
    let t8 = b.drag.viscous_n_m(8000.0);
    assert!((t8 / t1 - 4.0).abs() < 1e-9, "(8)^(2/3) = 4: {}", t8 / t1);
    assert!(b.drag.total_n_m(500.0, 1000.0, 0.0) < 0.0);
    assert!(b.drag.total_n_m(-500.0, 1000.0, 0.0) > 0.0);
    assert_eq!(b.drag.total_n_m(0.0, 1000.0, 0.0), 0.0);
}

/// Palmgren's load torque (eq. 28-29; Harris & Kotzalas, Essential Concepts, §11.2): with the
/// applied axial load (the default, 0 N on a horizontal rotor) F_β = F_s = F_r, so
/// T_dl = z (F_r/C_s)^y F_r d_m whatever the balls' internal axial load; a thrust F_a large
/// enough that 0.9 F_a cot α − 0.1 F_r > F_r takes over F_β. The ball-set option reads F_a from
/// the balls' Σ Q sin α instead.
#[test]
fn load_torque_takes_the_applied_axial_load() {
    use touchdown::config::DragAxialLoad;
    let mut b = bearing();
    let d = b.drag;
    assert_eq!(d.axial_load, DragAxialLoad::Applied);
    assert_eq!(d.applied_axial_load_n, 0.0);
    let (z, y) = (0.001, 0.33); // Table 2, angular contact
    let (cs, dm) = (d.static_load_rating_n, d.pitch_diameter_m);
    for fr in [100.0, 3_000.0, 30_000.0] {
        let expected = z * (fr / cs).powf(y) * fr * dm;
        for internal in [0.0, 7_000.0] {
            let t = d.load_n_m(fr, internal);
            assert!(
                (t / expected - 1.0).abs() < 1e-12,
                "F_r {fr}: {t} against {expected}"
            );
        }
    }
    // A 5 kN thrust at α = 30°: F_β = 0.9·5000·√3 − 0.1·1000 = 7694 N, F_s = 0.5·1000 + 0.33·5000.
    b.drag.applied_axial_load_n = 5_000.0;
    let f_beta = 0.9 * 5_000.0 * 3f64.sqrt() - 100.0;
    let expected = z * (2_150.0 / cs).powf(y) * f_beta * dm;
    let t = b.drag.load_n_m(1_000.0, 0.0);
    assert!(
        (t / expected - 1.0).abs() < 1e-9,
        "thrust: {t} against {expected}"
    );
    b.drag.axial_load = DragAxialLoad::BallSet;
    let t = b.drag.load_n_m(1_000.0, 5_000.0);
    assert!(
        (t / expected - 1.0).abs() < 1e-9,
        "ball set: {t} against {expected}"
    );
}

/// The quasi-static ball-set table: matches direct quasi-static solves between its points
/// (cage-averaged), is monotonic, and follows Hertz's δ^1.5 (a zero-clearance ball set's load
/// grows as δ^1.5: Harris & Kotzalas §7) to within 2% in its log slope.
#[test]
fn ball_set_table_is_hertzian_and_accurate() {
    let b = bearing();
    let table = b.ball_set_table(100e-6, 41, 6, 0.0);
    let direct = |d: f64| {
        let pitch = 2.0 * PI / b.ball_count as f64;
        (0..6)
            .map(|c| {
                let races = Races {
                    inner_xy_m: [d, 0.0],
                    cage_angle_rad: pitch * c as f64 / 6.0,
                    ..Races::default()
                };
                -(0..b.ball_count)
                    .map(|j| {
                        b.equilibrium_ball(&races, j, Ball::default())
                            .1
                            .force_on_inner_n[0]
                    })
                    .sum::<f64>()
            })
            .sum::<f64>()
            / 6.0
    };
    for d in [7.3e-6, 31.1e-6, 88.8e-6] {
        let (t, e) = (table.force_n(d), direct(d));
        assert!(
            (t / e - 1.0).abs() < 0.01,
            "{d} m: table {t} N vs direct {e} N"
        );
    }
    let mut last = 0.0;
    for k in 1..=100 {
        let f = table.force_n(k as f64 * 1e-6);
        assert!(f > last);
        last = f;
    }
    let slope = (table.force_n(80e-6) / table.force_n(40e-6)).ln() / 2f64.ln();
    assert!((slope - 1.5).abs() < 0.03, "log slope {slope}");
    assert_eq!(table.force_n(-1e-6), 0.0);
}

/// Races that translate together carry their quasi-static balls along (`quasi_static_ball`):
/// the balls' contacts are not compressed further, so they damp nothing, whether a ball is held
/// by both contacts (the cage still, the inner race pressed down) or by its outer contact alone
/// (the cage turning, races centred: the centrifugal force holds each ball out). A ball held by
/// both moves at the races' velocity along its radius (within 1%: turning, its centrifugal
/// force grows as it moves out).
#[test]
fn quasi_static_balls_ride_with_races_that_move_together() {
    let b = bearing();
    let v = [0.3, -0.2];
    let speed = 0.3f64.hypot(0.2);
    let pressed = Races {
        inner_xy_m: [0.0, -20e-6],
        inner_v_m_s: v,
        outer_v_m_s: v,
        cage_angle_rad: -PI / 2.0,
        ..Races::default()
    };
    let turning = Races {
        inner_v_m_s: v,
        outer_v_m_s: v,
        cage_speed_rad_s: 800.0,
        ..Races::default()
    };
    let mut held = [0, 0];
    for (case, races) in [pressed, turning].iter().enumerate() {
        for j in 0..b.ball_count {
            let (ball, c) = b.quasi_static_ball(races, j, Ball::default(), 1e-10, 400);
            if c.inner_load_n <= 0.0 && c.outer_load_n <= 0.0 {
                continue;
            }
            held[case] += 1;
            let along = v[0] * c.azimuth_rad.cos() + v[1] * c.azimuth_rad.sin();
            let both = c.inner_load_n > 0.0 && c.outer_load_n > 0.0;
            assert!(
                !both || (ball.radial_v_m_s - along).abs() < 1e-2 * speed,
                "case {case} ball {j}: {} vs {along} m/s",
                ball.radial_v_m_s
            );
            for (load, elastic, rate) in [
                (c.inner_load_n, c.inner_elastic_n, c.inner_rate_m_s),
                (c.outer_load_n, c.outer_elastic_n, c.outer_rate_m_s),
            ] {
                if load > 0.0 {
                    assert!(
                        rate.abs() < 1e-2 * speed,
                        "case {case} ball {j}: rate {rate} m/s"
                    );
                    assert!((load - elastic).abs() < 1e-3 * load, "case {case} ball {j}");
                }
            }
        }
    }
    // Some balls carry the pressed inner race; all of them are held out when turning.
    assert!(held[0] >= 3, "{held:?}");
    assert_eq!(held[1], b.ball_count);
}

/// A quasi-static ball is massless, so its contacts' damping must balance on it: with the inner
/// race pressed into the balls and moving, and the cage turning, the net force on each loaded
/// ball is its centrifugal force alone (the elastic balance) within 1e-6 of the damping force
/// its contacts carry, and the inner and outer races' damping forces through it are equal and
/// opposite. The damping then only takes energy out: each contact's damping force has the sign
/// of its penetration rate.
#[test]
fn quasi_static_balls_balance_their_contact_damping() {
    let b = bearing();
    let races = Races {
        inner_xy_m: [0.0, -20e-6],
        inner_v_m_s: [0.2, -0.4],
        outer_v_m_s: [-0.05, 0.1],
        cage_angle_rad: 0.3,
        cage_speed_rad_s: 800.0,
        ..Races::default()
    };
    let mut damped = 0;
    for j in 0..b.ball_count {
        let (ball, c) = b.quasi_static_ball(&races, j, Ball::default(), 1e-10, 400);
        let damping_n =
            (c.inner_load_n - c.inner_elastic_n).abs() + (c.outer_load_n - c.outer_elastic_n).abs();
        if c.inner_load_n <= 0.0 || c.outer_load_n <= 0.0 || damping_n < 1e-3 {
            continue;
        }
        damped += 1;
        let a = b.ball_acceleration(&races, &ball, &c);
        let net_n = (a[0] * b.ball_mass_kg).hypot(a[1] * b.ball_mass_kg);
        assert!(
            net_n < 1e-6 * damping_n + 1e-10 * c.inner_load_n.max(c.outer_load_n),
            "ball {j}: net {net_n} N against damping {damping_n} N"
        );
        for (load, elastic, rate) in [
            (c.inner_load_n, c.inner_elastic_n, c.inner_rate_m_s),
            (c.outer_load_n, c.outer_elastic_n, c.outer_rate_m_s),
        ] {
            assert!((load - elastic) * rate >= 0.0, "ball {j}");
        }
    }
    assert!(damped >= 3, "{damped} balls damped");
}
