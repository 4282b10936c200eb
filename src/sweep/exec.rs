//! Running one case: its drop on the plan's model, the summary, the result file.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::SweepError;
use super::plan::{Case, Sweep};
use super::result::{CaseRecord, Provenance, mcap_file, temporary_path};
use crate::log::LogError;
use crate::log::drop_log::DropLog;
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

/// Runs the drop of `case` in `model`; with `mcap`, logs it there (written under a temporary
/// name and renamed when finished). `on_progress` gets the simulated time as the drop
/// advances.
pub fn run_case_drop(
    model: DropModel,
    case: &Case,
    mcap: Option<&Path>,
    mut on_progress: impl FnMut(f64),
) -> Result<DropSummary, CaseDropError> {
    let config = &case.config;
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
        run_case_drop(sweep.model, case, mcap.as_deref(), on_progress).map_err(|e| e.to_string())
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
