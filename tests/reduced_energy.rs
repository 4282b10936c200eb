//! The real-time model's energy balance through a drop: the spin energy the rotor loses goes
//! into the dissipation it counts (friction, contact damping, drag, damper film) and the energy
//! the inner races and the lateral motion gain, as the high-fidelity drop's does
//! (tests/drop.rs, `lost_spin_energy_matches_dissipation`).

use touchdown::config::{MachineConfig, SupportKind};
use touchdown::model::rotor::Rotor;
use touchdown::sim::drop::{EnergyTerms, levitated_full_state};
use touchdown::sim::reduced::{Inputs, Options, Outputs, ReducedModel, State};

/// The reduced model's drop on `support` (bearings unpowered, the levitated rotor released),
/// run for `duration_s`: the energy at the start, at the end, and the end state.
fn drop(support: SupportKind, duration_s: f64) -> (EnergyTerms, EnergyTerms, State) {
    let config = MachineConfig::paper().expect("paper machine");
    let drop = config.drop.clone().expect("[drop]");
    let mut options = Options::from_config(&config);
    options.support = support;
    let mut model = ReducedModel::new(&config, &options).expect("reduced model");
    let rotor = Rotor::from_config(&config.rotor);
    let (q, qd) = levitated_full_state(&config, &drop, &rotor).expect("levitated");
    let speed_rad_s = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let mut state = model.from_full(&rotor.mass, &q, &qd, speed_rad_s);
    let start = model.energy(&state);
    let mut out = Outputs::default();
    for _ in 0..(duration_s / model.step_s()).round() as u64 {
        model
            .step(&mut state, &Inputs::UNPOWERED, &mut out)
            .expect("step");
    }
    (start, model.energy(&state), state)
}

/// The balance's residual over the spin energy lost, and the terms, for a message.
fn residual(e0: &EnergyTerms, e1: &EnergyTerms, state: &State) -> (f64, f64, String) {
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
    let (e0, e1, state) = drop(support, duration_s);
    let (lost, residual, text) = residual(&e0, &e1, &state);
    assert!(lost > 100.0, "the drop must brake the rotor: {text}");
    assert!(
        residual.abs() < 0.01 * lost,
        "residual {residual:.2} J: {text}"
    );
    assert!(state.dissipated_j.iter().all(|&w| w >= 0.0), "{text}");
}

/// On the squirrel cage, 80 ms (the high-fidelity test's case): within 1%.
#[test]
fn lost_spin_energy_matches_dissipation_on_the_soft_support() {
    assert_balance(SupportKind::Soft, 0.08);
}

/// In the damper (the film dissipating too), 0.2 s, through the whirl's onset: within 1%.
#[test]
fn lost_spin_energy_matches_dissipation_in_the_damper() {
    assert_balance(SupportKind::Sfd, 0.2);
}
