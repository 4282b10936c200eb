//! A drop run offline in either model from the same start: the high-fidelity drop with the FE
//! damper film, or the reduced real-time model at `rt.rate_hz` ([`reduced_drop`]).
//! `touchdown drop`, `study`, `sweep` and `validate-reduced` run their drops through
//! [`run_drop`].

use serde::{Deserialize, Serialize};

use crate::config::{DropConfig, MachineConfig, SupportKind};
use crate::model::fatigue::FatigueError;
use crate::model::rotor::Rotor;
use crate::model::rpm_to_rad_s;
use crate::model::sfd::SfdError;
use crate::sim::drop::{DropError, DropSystem, levitated_full_state, simulate};
use crate::sim::reduced::{BEARINGS, Inputs, Options, Outputs, ReducedError, ReducedModel};
use crate::sim::reduced_fatigue::{FatigueSample, ReducedFatigue, ReducedFatigueError};
use crate::sim::trace::{
    BearingEnergy, BearingSample, DropEvent, DropSample, DropSummary, EnergyBalance, WhirlTracker,
};

/// The model a drop runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropModel {
    /// The paper's model (`touchdown drop`): every ball, RK4 at `drop.time_step_s`.
    #[default]
    HighFidelity,
    /// The reduced real-time model (`touchdown emulate`'s) at `rt.rate_hz`.
    Reduced,
}

impl DropModel {
    /// Its name in reports and logs.
    pub fn name(self) -> &'static str {
        match self {
            DropModel::HighFidelity => "high-fidelity",
            DropModel::Reduced => "reduced",
        }
    }

    /// Its step on this configuration.
    pub fn step_s(self, config: &MachineConfig, drop: &DropConfig) -> f64 {
        match self {
            DropModel::HighFidelity => drop.time_step_s,
            DropModel::Reduced => config.rt.step_s(),
        }
    }
}

/// Why an offline drop did not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum OfflineDropError {
    /// The FE film of the damper could not be built.
    #[error("the damper film: {0}")]
    Film(SfdError),
    /// The high-fidelity drop failed.
    #[error(transparent)]
    HighFidelity(#[from] DropError),
    /// The reduced model failed.
    #[error("reduced drop: {0}")]
    Reduced(#[from] ReducedError),
    /// The reduced drop's inner-race fatigue count could not be set up.
    #[error("inner-race fatigue count: {0}")]
    FatigueSetup(#[from] ReducedFatigueError),
    /// The reduced drop's inner-race fatigue count refused a sample.
    #[error("inner-race fatigue count at t = {time_s:.6} s: {cause}")]
    Fatigue {
        /// Simulated time.
        time_s: f64,
        /// What the fatigue model said.
        cause: FatigueError,
    },
}

/// Runs `drop` on `config` in `model` (with the damper's fluid inertia as `config.sfd` says),
/// handing each sample and its events to `on_sample`, which stops the drop by returning
/// `false`.
pub fn run_drop(
    config: &MachineConfig,
    drop: &DropConfig,
    model: DropModel,
    on_sample: impl FnMut(&DropSample, &[DropEvent]) -> bool,
) -> Result<DropSummary, OfflineDropError> {
    match model {
        DropModel::HighFidelity => {
            let film = match (&config.sfd, drop.support) {
                (Some(sfd), SupportKind::Sfd) => Some(
                    crate::sim::drop_film::fe_film(sfd, sfd.fluid_inertia)
                        .map_err(OfflineDropError::Film)?,
                ),
                _ => None,
            };
            let mut system = DropSystem::new(config, drop, film)?;
            Ok(simulate(&mut system, drop, on_sample)?.0)
        }
        DropModel::Reduced => Ok(reduced_drop_with(config, drop, on_sample)?.0),
    }
}

/// The high-fidelity drop's case run through the reduced model: the same machine, support and
/// start (the levitated rotor released at power loss, bearings unpowered), judged by the same
/// [`WhirlTracker`] on every step.
pub fn reduced_drop(
    config: &MachineConfig,
    drop: &DropConfig,
) -> Result<(DropSummary, ReducedRun), OfflineDropError> {
    reduced_drop_with(config, drop, |_, _| true)
}

/// [`reduced_drop`], handing every step's sample and events to `on_sample`, which stops the
/// drop by returning `false` (the reduced model's trace of the drop, logged as the
/// high-fidelity one's is).
pub fn reduced_drop_with<F: FnMut(&DropSample, &[DropEvent]) -> bool>(
    config: &MachineConfig,
    drop: &DropConfig,
    mut on_sample: F,
) -> Result<(DropSummary, ReducedRun), OfflineDropError> {
    let mut options = Options::from_config(config);
    options.support = drop.support;
    let mut model = ReducedModel::new(config, &options)?;
    let rotor = Rotor::from_config(&config.rotor);
    let (q, qd) = levitated_full_state(config, drop, &rotor)
        .map_err(|_| ReducedError::Singular("levitated rotor's stiffness"))?;
    let mut state = model.from_full(
        &rotor.mass,
        &q,
        &qd,
        rpm_to_rad_s(config.rotor.drop_speed_rpm),
    );
    let start_energy = model.energy(&state);
    let inputs = Inputs::UNPOWERED;
    let steps = (drop.duration_s / model.step_s()).round() as u64;
    let mut tracker = WhirlTracker::new(
        BEARINGS,
        drop.duration_s * (1.0 - drop.whirl_window_fraction),
    );
    let mut sample = DropSample {
        bearings: vec![BearingSample::default(); BEARINGS],
        ..DropSample::default()
    };
    let mut events = Vec::with_capacity(8);
    let mut out = Outputs::default();
    let mut run = ReducedRun::default();
    let mut fatigue = ReducedFatigue::new(config)?.split_by_phase();
    for _ in 0..steps {
        model.step(&mut state, &inputs, &mut out)?;
        run.steps += 1;
        run.substeps += u64::from(out.substeps);
        model.observe_trace(&state, &out, &mut sample);
        events.clear();
        tracker.push(&sample, &mut events);
        fatigue
            .push_in(
                &FatigueSample::of(&state, &out),
                std::array::from_fn(|b| tracker.phase(b)),
            )
            .map_err(|cause| OfflineDropError::Fatigue {
                time_s: state.time_s,
                cause,
            })?;
        if !on_sample(&sample, &events) {
            break;
        }
    }
    let mut summary = tracker.finish(&sample, run.steps);
    summary.set_fatigue(fatigue.phased_summaries().into());
    summary.energy = Some(EnergyBalance::new(
        &start_energy,
        &model.energy(&state),
        state
            .bearings
            .iter()
            .map(|b| BearingEnergy::from_terms(&b.energy_j))
            .collect(),
    ));
    Ok((summary, run))
}

/// Counts of a reduced run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ReducedRun {
    /// Steps.
    pub steps: u64,
    /// Substeps over all steps.
    pub substeps: u64,
}
