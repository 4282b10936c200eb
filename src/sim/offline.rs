//! A drop run offline in either model from the same start: the high-fidelity drop with the FE
//! damper film, or the reduced real-time model at `rt.rate_hz`. `touchdown drop`, `study`, `sweep`
//! and the high-fidelity half of `validate-reduced` run their drops through [`run_drop`].

use serde::{Deserialize, Serialize};

use crate::config::{DropConfig, MachineConfig, SupportKind};
use crate::sim::drop::{DropError, DropEvent, DropSample, DropSummary, DropSystem, simulate};
use crate::sim::reduced::{ReducedError, drop_summary_with};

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
    Film(String),
    /// The high-fidelity drop failed.
    #[error(transparent)]
    HighFidelity(#[from] DropError),
    /// The reduced model failed.
    #[error("reduced drop: {0}")]
    Reduced(#[from] ReducedError),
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
        DropModel::Reduced => Ok(drop_summary_with(config, drop, on_sample)?.0),
    }
}
