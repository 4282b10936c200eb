//! The real-time model through a drop: its energy balance (the spin energy the rotor loses goes
//! into the dissipation it counts, friction, contact damping, drag and damper film, and into
//! what the inner races and the lateral motion gain, as the high-fidelity drop's does:
//! tests/physics/drop.rs, `lost_spin_energy_matches_dissipation`), and its substep in contact.

use touchdown::config::{MachineConfig, SupportKind};
use touchdown::model::rotor::Rotor;
use touchdown::sim::drop::levitated_full_state;
use touchdown::sim::offline::reduced_drop;
use touchdown::sim::reduced::{Inputs, Options, Outputs, ReducedModel, State};
use touchdown::sim::trace::{BearingEnergy, EnergyBalance, EnergyTerms};

/// A drop's energy at its start and end, its end state, and its peak contact force and
/// penetration.
struct Run {
    start: EnergyTerms,
    end: EnergyTerms,
    state: State,
    peak_force_n: f64,
    peak_penetration_m: f64,
}

/// The reduced model's drop on `support` (bearings unpowered, the levitated rotor released),
/// run for `duration_s` with `contact_substep_s` as the longest substep in contact (the
/// configuration's if `None`).
fn drop(support: SupportKind, duration_s: f64, contact_substep_s: Option<f64>) -> Run {
    let config = MachineConfig::paper().expect("paper machine");
    let mut options = Options::from_config(&config);
    options.support = support;
    if let Some(h) = contact_substep_s {
        options.contact_substep_s = h;
    }
    let (mut model, mut state) = released(&config, &options);
    let start = model.energy(&state);
    let mut out = Outputs::default();
    let (mut peak_force_n, mut peak_penetration_m) = (0.0_f64, 0.0_f64);
    for _ in 0..(duration_s / model.step_s()).round() as u64 {
        model
            .step(&mut state, &Inputs::UNPOWERED, &mut out)
            .expect("step");
        for b in &out.bearings {
            peak_force_n = peak_force_n.max(b.peak_contact_force_n);
            peak_penetration_m = peak_penetration_m.max(b.penetration_m);
        }
    }
    Run {
        start,
        end: model.energy(&state),
        state,
        peak_force_n,
        peak_penetration_m,
    }
}

/// The reduced model of `config` with `options`, and the levitated rotor at the drop speed
/// released into it (bearings unpowered).
fn released(config: &MachineConfig, options: &Options) -> (ReducedModel, State) {
    let drop = config.drop.clone().expect("[drop]");
    let mut model = ReducedModel::new(config, options).expect("reduced model");
    let rotor = Rotor::from_config(&config.rotor);
    let (q, qd) = levitated_full_state(config, &drop, &rotor).expect("levitated");
    let speed_rad_s = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let state = model.from_full(&rotor.mass, &q, &qd, speed_rad_s);
    (model, state)
}

/// The spin energy lost, the balance's residual, and the terms, for a message.
fn residual(run: &Run) -> (f64, f64, String) {
    let (e0, e1, state) = (&run.start, &run.end, &run.state);
    let lost = e0.rotor_spin_j - e1.rotor_spin_j;
    let dissipated: f64 = state.dissipated_j[..4].iter().sum();
    let gained = (e1.inner_spin_j - e0.inner_spin_j)
        + (e1.lateral_kinetic_j - e0.lateral_kinetic_j)
        + (e1.potential_j - e0.potential_j);
    let text = format!(
        "lost {lost:.1} J, dissipated {:?} J, gained {gained:.2} J (inner spin {:.1}, lateral \
         {:.2}, potential {:.2})",
        state.dissipated_j,
        e1.inner_spin_j - e0.inner_spin_j,
        e1.lateral_kinetic_j - e0.lateral_kinetic_j,
        e1.potential_j - e0.potential_j
    );
    (lost, lost - dissipated - gained, text)
}

/// Runs the drop and checks its balance within 1% of the spin energy lost.
fn assert_balance(support: SupportKind, duration_s: f64) {
    let run = drop(support, duration_s, None);
    let (lost, residual, text) = residual(&run);
    assert!(lost > 100.0, "the drop must brake the rotor: {text}");
    assert!(
        residual.abs() < 0.01 * lost,
        "residual {residual:.2} J: {text}"
    );
    assert!(run.state.dissipated_j.iter().all(|&w| w >= 0.0), "{text}");
    // Each bearing's share (issue 20, 5): the shares add up to the totals, and the summary's
    // balance is the one above.
    for k in 0..4 {
        let shares: f64 = run.state.bearings.iter().map(|b| b.energy_j[k]).sum();
        let total = run.state.dissipated_j[k];
        assert!(
            (shares - total).abs() <= 1e-9 * total.abs().max(1.0),
            "term {k}: shares {shares} J, total {total} J"
        );
    }
    let balance = EnergyBalance::new(
        &run.start,
        &run.end,
        run.state
            .bearings
            .iter()
            .map(|b| BearingEnergy::from_terms(&b.energy_j))
            .collect(),
    );
    assert!(
        (balance.mechanical_lost_j - balance.dissipated_j - residual).abs() < 1e-6 * lost,
        "{balance:?} against residual {residual} J"
    );
    assert!(balance.closure_error.abs() < 0.01 * lost / balance.mechanical_lost_j);
}

/// Without friction, a drop onto the fixed support loses its mechanical energy only to the
/// contacts' damping, which counts it: the gyroscopic term taken explicitly in the
/// kick–drift–kick step made it grow without bound instead (12.8 kJ in 0.2 s). Unbalance off,
/// so that no external force works on the rotor.
#[test]
fn a_frictionless_drop_keeps_its_energy() {
    let mut config = MachineConfig::paper().expect("paper machine");
    config.rotor.unbalances.clear();
    let ab = config
        .auxiliary_bearing
        .as_mut()
        .expect("[auxiliary_bearing]");
    ab.static_friction = 0.0;
    ab.dynamic_friction = 0.0;
    let mut options = Options::from_config(&config);
    options.support = SupportKind::Fixed;
    let (mut model, mut state) = released(&config, &options);
    let start = model.energy(&state);
    let mechanical = |e: &EnergyTerms| e.lateral_kinetic_j + e.potential_j;
    let mut out = Outputs::default();
    let mut impacts = 0;
    for _ in 0..2000 {
        model
            .step(&mut state, &Inputs::UNPOWERED, &mut out)
            .expect("step");
        impacts += usize::from(out.bearings.iter().any(|b| b.peak_contact_force_n > 0.0));
    }
    let end = model.energy(&state);
    let dissipated: f64 = state.dissipated_j[..4].iter().sum();
    assert!(
        impacts > 10,
        "the journal must hit its races: {impacts} steps in contact"
    );
    let drift_j = mechanical(&end) + dissipated - mechanical(&start);
    assert!(
        drift_j.abs() < 0.5,
        "mechanical energy {:.3} J to {:.3} J, {dissipated:.3} J dissipated",
        mechanical(&start),
        mechanical(&end)
    );
}

/// On the squirrel cage, 80 ms (the high-fidelity test's case).
#[test]
fn lost_spin_energy_matches_dissipation_on_the_soft_support() {
    assert_balance(SupportKind::Soft, 0.08);
}

/// In the damper (the film dissipating too), 0.2 s, through the whirl's onset.
#[test]
fn lost_spin_energy_matches_dissipation_in_the_damper() {
    assert_balance(SupportKind::Sfd, 0.2);
}

/// The substep in contact: over the first impacts on the squirrel cage, a substep a tenth as
/// long moves the penetration by less than 1%. The peak force of those impacts carries the
/// inner race's ringing, which the default substep (about a quarter of the race's cycle)
/// resolves only roughly: within 10% is asserted.
#[test]
fn the_contact_substep_carries_the_first_impacts() {
    let coarse = drop(SupportKind::Soft, 0.03, None);
    let fine = drop(SupportKind::Soft, 0.03, Some(3e-6));
    assert!(
        coarse.peak_force_n > 1000.0,
        "no impact: {} N",
        coarse.peak_force_n
    );
    let force = coarse.peak_force_n / fine.peak_force_n - 1.0;
    let penetration = coarse.peak_penetration_m / fine.peak_penetration_m - 1.0;
    assert!(
        force.abs() < 0.10 && penetration.abs() < 0.01,
        "peak force {:.1} vs {:.1} N, penetration {:.2} vs {:.2} um",
        coarse.peak_force_n,
        fine.peak_force_n,
        coarse.peak_penetration_m * 1e6,
        fine.peak_penetration_m * 1e6
    );
}

/// The substep in contact carries the whirl: over the paper's soft-support drop at eight rotor
/// angles (validate-reduced's case), the medians of the peak contact force and the penetration
/// move by less than 3% and 2% with a substep in contact a quarter as long as the default's.
/// (Not so in the 0.381 mm damper, where each drop's whirl onset is chaotic in the substep: its
/// medians over 32 angles move by 8%.)
#[test]
fn the_contact_substep_carries_the_whirl() {
    const ANGLES: u32 = 8;
    let figures = |contact_substep_s: Option<f64>, angles: &[u32]| -> Vec<(f64, f64)> {
        angles
            .iter()
            .map(|&k| {
                let mut config = MachineConfig::paper().expect("paper machine");
                config
                    .rotor
                    .turn_unbalances(360.0 * f64::from(k) / f64::from(ANGLES));
                if let Some(h) = contact_substep_s {
                    config.rt.contact_substep_s = h;
                }
                let mut drop = config.drop.clone().expect("[drop]");
                drop.support = SupportKind::Soft;
                let (summary, _) = reduced_drop(&config, &drop).expect("reduced drop");
                (summary.max_contact_force_n, summary.max_penetration_um)
            })
            .collect()
    };
    // Both halves of the angles at once, on the machine's two cores.
    let medians = |contact_substep_s: Option<f64>| {
        let (even, odd): (Vec<u32>, Vec<u32>) = (0..ANGLES).partition(|k| k % 2 == 0);
        let all: Vec<(f64, f64)> = std::thread::scope(|scope| {
            let other = scope.spawn(|| figures(contact_substep_s, &odd));
            let mut all = figures(contact_substep_s, &even);
            all.extend(other.join().expect("drops"));
            all
        });
        (
            median(all.iter().map(|f| f.0).collect()),
            median(all.iter().map(|f| f.1).collect()),
        )
    };
    let config = MachineConfig::paper().expect("paper machine");
    let model = ReducedModel::new(&config, &Options::from_config(&config)).expect("model");
    let substep_s = model.step_s() / f64::from(model.substeps().1);
    let (force_n, penetration_um) = medians(None);
    let (fine_force_n, fine_penetration_um) = medians(Some(0.25 * substep_s));
    let force = force_n / fine_force_n - 1.0;
    let penetration = penetration_um / fine_penetration_um - 1.0;
    assert!(
        force.abs() < 0.03 && penetration.abs() < 0.02,
        "median peak force {force_n:.0} vs {fine_force_n:.0} N, penetration \
         {penetration_um:.1} vs {fine_penetration_um:.1} um"
    );
    eprintln!(
        "soft support, {ANGLES} angles: median peak force {force_n:.0} vs {fine_force_n:.0} N, \
         penetration {penetration_um:.1} vs {fine_penetration_um:.1} um ({} substeps in contact)",
        model.substeps().1
    );
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len().is_multiple_of(2) {
        0.5 * (values[mid - 1] + values[mid])
    } else {
        values[mid]
    }
}

/// The inner race's spin-up is its angular momentum over the friction torque (eq. 32): from
/// first contact until it turns at 95% of the rotor's speed, I Δω_i = ∫ μ N R_b dt less the
/// drag and rolling torques, so the time is I Δω_i/(μ_d ⟨N⟩ R_b), a few percent longer for the
/// drag (eq. 28-31) and shorter for the Stribeck law's μ above μ_d at finite slip (eq. 39); N
/// and the friction are sampled at the end of each step. It holds on the soft support, where
/// the whirl presses the journal in and the race spins up in about 50 ms, and in the paper's
/// damper, where no whirl loads the contact and the race takes about five times as long (the
/// late burst of the issue on the paper's damper comes at its end).
#[test]
fn inner_race_spin_up_is_its_angular_momentum_over_the_friction_torque() {
    let config = MachineConfig::paper().expect("paper machine");
    let ab = config
        .auxiliary_bearing
        .as_ref()
        .expect("[auxiliary_bearing]");
    let bearing = touchdown::model::ball_bearing::BallBearing::from_config(ab);
    let drop = config.drop.clone().expect("[drop]");
    let rotor = Rotor::from_config(&config.rotor);
    let (q, qd) = levitated_full_state(&config, &drop, &rotor).expect("levitated");
    let speed_rad_s = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let mut times = Vec::new();
    for support in [SupportKind::Soft, SupportKind::Sfd] {
        let mut options = Options::from_config(&config);
        options.support = support;
        let mut model = ReducedModel::new(&config, &options).expect("reduced model");
        let mut state = model.from_full(&rotor.mass, &q, &qd, speed_rad_s);
        let mut out = Outputs::default();
        // First contact's time and inner speed; Σ N and Σ friction from then on.
        let mut first: Option<(f64, f64)> = None;
        let (mut normal_sum_n, mut friction_sum_n, mut samples) = (0.0, 0.0, 0usize);
        let spun_up = loop {
            model
                .step(&mut state, &Inputs::UNPOWERED, &mut out)
                .expect("step");
            let (b, inner_rad_s) = (&out.bearings[0], state.bearings[0].inner_speed_rad_s);
            if first.is_none() && b.contact_force_n > 0.0 {
                first = Some((state.time_s, inner_rad_s));
            }
            if first.is_some() {
                normal_sum_n += b.contact_force_n;
                friction_sum_n += b.friction_force_n;
                samples += 1;
            }
            if first.is_some() && inner_rad_s >= 0.95 * state.spin_speed_rad_s {
                break (state.time_s, inner_rad_s);
            }
            assert!(state.time_s < 1.0, "{support:?}: no spin-up in 1 s");
        };
        let ((t0, w0), (t1, w1)) = (first.expect("contact"), spun_up);
        let mean_normal_n = normal_sum_n / samples as f64;
        let momentum = bearing.inner_race_inertia_kg_m2 * (w1 - w0);
        let expected_s = momentum / (ab.dynamic_friction * mean_normal_n * bearing.bore_radius_m);
        let ratio = (t1 - t0) / expected_s;
        println!(
            "{support:?}: spin-up {:.4} s, mean contact force {mean_normal_n:.0} N, mean friction \
             coefficient {:.3}, I Δω/(μ_d N R_b) {expected_s:.4} s ({ratio:.3}x)",
            t1 - t0,
            friction_sum_n / normal_sum_n
        );
        assert!((0.9..1.15).contains(&ratio), "{support:?}: {ratio}");
        times.push(t1 - t0);
    }
    assert!(times[1] > 3.0 * times[0], "{times:?}");
}

/// Issue 20, 4: the reduced drop's inner-race damage split by phase (impact, spin-up,
/// sustained; [`touchdown::sim::trace::DropWindows`]) accounts for the whole count's damage of
/// the life-setting segment but for the cycles that straddle a phase boundary, and with the
/// S-N exponent of 10/3 on the load (Δτ ∝ Q^(1/3), eq. 52-55, m = 10) the phase of the peak
/// contact force carries most of the damage, on each support.
#[test]
fn the_damage_of_a_drop_splits_by_phase_and_follows_the_peak_force() {
    let config = MachineConfig::paper().expect("paper machine");
    for support in [SupportKind::Fixed, SupportKind::Sfd] {
        let mut drop = config.drop.clone().expect("[drop]");
        drop.support = support;
        let (summary, _) = reduced_drop(&config, &drop).expect("reduced drop");
        let w = summary.windows;
        let whole = w.damage_unsplit_per_drop;
        let life = summary.drops_to_failure.expect("a damaged race");
        assert!(
            (whole * life - 1.0).abs() < 1e-9,
            "{whole} against {life} drops"
        );
        let sum: f64 = w.damage_per_drop.iter().sum();
        println!(
            "{support:?}: damage per drop {whole:.4e}, by phase {:?} (sum {:.4}); peaks {:.0} / \
             {:.0} / {:.0} N",
            w.damage_per_drop.map(|d| d / whole),
            sum / whole,
            w.impact_max_contact_force_n,
            w.spin_up_max_contact_force_n,
            w.sustained_max_contact_force_n
        );
        assert!(
            (sum / whole - 1.0).abs() < 0.02,
            "{support:?}: {sum} against {whole}"
        );
        let peaks = [
            w.impact_max_contact_force_n,
            w.spin_up_max_contact_force_n,
            w.sustained_max_contact_force_n,
        ];
        let argmax = |v: [f64; 3]| (0..3).max_by(|&a, &b| v[a].total_cmp(&v[b])).expect("3");
        assert_eq!(
            argmax(w.damage_per_drop),
            argmax(peaks),
            "{support:?}: {w:?}"
        );
    }
}

/// A levitated machine's auxiliary bearings come to rest: on the squirrel cage and in the
/// damper, the inner races still turning at 1000 rad/s (as when the rotor is lifted off after a
/// touchdown), their races settle on the ball set (and the cage, and the film) and are held
/// there in at least half of 0.8 s (waking where the balls' rolling damping, easing as the spin
/// slows, moves their equilibrium), at a position where the model's own forces on the inner
/// race balance (its acceleration, under the resting bound of 0.01 m/s² at the step's start,
/// under twice that at its end, the spin slowing in between). While they
/// rest, the spin energy the inner races lose goes only into the drag and the balls' rolling
/// damping that the bearings count. (On the fixed support the inner race, on the ball set's
/// contact damping alone, rings at about 0.1 µm and 1 mm/s for longer than this, so it does
/// not rest.)
#[test]
fn levitated_bearings_rest_where_their_forces_balance() {
    let config = MachineConfig::paper().expect("paper machine");
    let speed_rad_s = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let inputs = Inputs::levitating(speed_rad_s);
    let bearing_terms = |state: &State| -> f64 {
        state
            .bearings
            .iter()
            .map(|b| b.energy_j[1] + b.energy_j[2])
            .sum()
    };
    for support in [SupportKind::Soft, SupportKind::Sfd] {
        let mut options = Options::from_config(&config);
        options.support = support;
        let mut model = ReducedModel::new(&config, &options).expect("reduced model");
        let mut state = model.levitated(speed_rad_s).expect("levitated");
        for bs in &mut state.bearings {
            bs.inner_speed_rad_s = 1000.0;
        }
        model.refresh_accelerations(&mut state);
        let mut out = Outputs::default();
        let (mut resting_steps, mut spin_lost_j, mut counted_j) = (0, 0.0, 0.0);
        for _ in 0..8000 {
            let before = state.clone();
            model.step(&mut state, &inputs, &mut out).expect("step");
            if !out.bearings.iter().all(|b| b.resting) {
                continue;
            }
            resting_steps += 1;
            spin_lost_j += model.energy(&before).inner_spin_j - model.energy(&state).inner_spin_j;
            counted_j += bearing_terms(&state) - bearing_terms(&before);
            let mut check = state.clone();
            model.refresh_accelerations(&mut check);
            for (b, bs) in check.bearings.iter().enumerate() {
                let a = bs.inner_a_m_s2[0].hypot(bs.inner_a_m_s2[1]);
                assert!(
                    a < 2e-2,
                    "{support:?} bearing {b}: resting at {} s with the inner race at {a} m/s²",
                    state.time_s
                );
            }
        }
        assert!(
            resting_steps >= 4000,
            "{support:?}: resting in {resting_steps} of 8000 steps"
        );
        assert!(
            spin_lost_j > 0.0 && (counted_j - spin_lost_j).abs() < 1e-4 * spin_lost_j,
            "{support:?}: resting, the inner races lost {spin_lost_j} J of spin, the bearings \
             counted {counted_j} J"
        )
    }
}
