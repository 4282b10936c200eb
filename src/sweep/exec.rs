//! Running one case: its drops on the plan's model at the plan's rotor angles, their ensemble
//! as the case's summary, the result file.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::SweepError;
use super::plan::{Case, Sweep};
use super::result::{CaseRecord, Provenance, mcap_file, temporary_path};
use crate::log::LogError;
use crate::log::drop_log::DropLog;
use serde::Serialize;

use crate::config::MachineConfig;
use crate::sim::ensemble::{Ensemble, Figures};
use crate::sim::offline::{DropModel, OfflineDropError, run_drop};
use crate::sim::trace::DropSummary;

/// Why a case's drop did not run to its summary (kept as text in its failed result file).
#[derive(Debug, thiserror::Error)]
pub enum CaseDropError {
    /// The case's configuration has no `[drop]` section.
    #[error("the configuration has no [drop] section")]
    NoDrop,
    /// The drop failed.
    #[error(transparent)]
    Drop(#[from] OfflineDropError),
    /// Its log could not be written.
    #[error(transparent)]
    Log(#[from] LogError),
    /// Its log's folder could not be made, or the finished log not renamed into place.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
}

/// One drop of a case, at one rotor angle at power loss.
#[derive(Debug, Clone, Serialize)]
pub struct AngleFigures {
    /// The rotor's angle at power loss: every unbalance turned by it.
    pub angle_deg: f64,
    /// The drop's figures.
    #[serde(flatten)]
    pub figures: Figures,
}

/// A case's summary: the ensemble of its drops over the angles (the medians under the drop
/// summary's names, the ranges and the whirl's fraction), with each drop's figures.
#[derive(Debug, Clone, Serialize)]
pub struct CaseSummary {
    /// The ensemble.
    #[serde(flatten)]
    pub ensemble: Ensemble,
    /// Simulated time of each drop.
    pub sim_time_s: f64,
    /// Steps over all the drops.
    pub steps: u64,
    /// Each drop, in angle order.
    pub by_angle: Vec<AngleFigures>,
}

/// Runs the drops of `case` in `model` at `angles_deg`; with `mcap`, logs the first angle's
/// there (written under a temporary name and renamed when finished). `on_progress` gets the
/// simulated time over the case's drops as they advance.
pub fn run_case_drops(
    model: DropModel,
    case: &Case,
    angles_deg: &[f64],
    mcap: Option<&Path>,
    mut on_progress: impl FnMut(f64),
) -> Result<CaseSummary, CaseDropError> {
    let duration_s = case
        .config
        .drop
        .as_ref()
        .ok_or(CaseDropError::NoDrop)?
        .duration_s;
    let mut by_angle = Vec::with_capacity(angles_deg.len());
    let mut steps = 0;
    for (k, &angle_deg) in angles_deg.iter().enumerate() {
        let mut config = case.config.clone();
        config.rotor.turn_unbalances(angle_deg);
        let before_s = k as f64 * duration_s;
        let summary = run_one(model, &config, mcap.filter(|_| k == 0), |t| {
            on_progress(before_s + t)
        })?;
        steps += summary.steps;
        by_angle.push(AngleFigures {
            angle_deg,
            figures: Figures::from(&summary),
        });
    }
    Ok(CaseSummary {
        ensemble: Ensemble::of(by_angle.iter().map(|d| &d.figures)),
        sim_time_s: duration_s,
        steps,
        by_angle,
    })
}

/// One drop of `config` in `model`, logged to `mcap` if given.
fn run_one(
    model: DropModel,
    config: &MachineConfig,
    mcap: Option<&Path>,
    mut on_progress: impl FnMut(f64),
) -> Result<DropSummary, CaseDropError> {
    let drop = config.drop.as_ref().ok_or(CaseDropError::NoDrop)?;
    let Some(path) = mcap else {
        return Ok(run_drop(config, drop, model, |sample, _| {
            on_progress(sample.time_s);
            true
        })?);
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|cause| CaseDropError::Io {
            path: dir.to_path_buf(),
            cause,
        })?;
    }
    let tmp = temporary_path(path);
    let fluid_inertia = config.sfd.as_ref().is_some_and(|s| s.fluid_inertia);
    let mut log = DropLog::create(&tmp, config, drop, fluid_inertia, model)?;
    let logged = run_drop(config, drop, model, |sample, events| {
        on_progress(sample.time_s);
        log.record(sample, events)
    })
    .map_err(CaseDropError::from)
    .and_then(|summary| {
        log.finish(&summary)?;
        std::fs::rename(&tmp, path).map_err(|cause| CaseDropError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Ok(summary)
    });
    if logged.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    logged
}

/// Runs case `case` of `sweep` and stores its result file in `dir` (complete or failed); a
/// panic in the drop counts as a failure. Returns the record; fails only when the record
/// cannot be written.
pub fn run_case(
    sweep: &Sweep,
    case: &Case,
    dir: &Path,
    runner: &str,
    on_progress: impl FnMut(f64),
) -> Result<CaseRecord, SweepError> {
    let mut provenance = Provenance::here(runner);
    let started = Instant::now();
    let mcap = sweep.keep_mcap.then(|| mcap_file(dir, case.index));
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_case_drops(
            sweep.model,
            case,
            &sweep.angles_deg,
            mcap.as_deref(),
            on_progress,
        )
        .map_err(|e| e.to_string())
    }))
    .unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Err(format!("the drop panicked: {what}"))
    });
    provenance.wall_time_s = started.elapsed().as_secs_f64();
    let result = outcome.and_then(|summary| {
        serde_json::to_value(&summary).map_err(|e| format!("summary as JSON: {e}"))
    });
    let record = CaseRecord::new(&sweep.name, case, result, provenance);
    record.store(dir)?;
    Ok(record)
}
