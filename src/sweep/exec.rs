//! Running one case: its drop on the plan's model, the summary, the result file.

use std::path::Path;
use std::time::Instant;

use super::SweepError;
use super::plan::{Case, Sweep};
use super::result::{CaseRecord, Provenance, mcap_file, temporary_path};
use crate::log::drop_log::DropLog;
use crate::sim::offline::{DropModel, run_drop};
use crate::sim::trace::DropSummary;

/// Runs the drop of `case` in `model`; with `mcap`, logs it there (written under a temporary
/// name and renamed when finished). `on_progress` gets the simulated time as the drop
/// advances.
pub fn run_case_drop(
    model: DropModel,
    case: &Case,
    mcap: Option<&Path>,
    mut on_progress: impl FnMut(f64),
) -> Result<DropSummary, String> {
    let config = &case.config;
    let drop = config
        .drop
        .as_ref()
        .ok_or("the configuration has no [drop] section")?;
    let Some(path) = mcap else {
        return run_drop(config, drop, model, |sample, _| {
            on_progress(sample.time_s);
            true
        })
        .map_err(|e| e.to_string());
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let tmp = temporary_path(path);
    let fluid_inertia = config.sfd.as_ref().is_some_and(|s| s.fluid_inertia);
    let mut log =
        DropLog::create(&tmp, config, drop, fluid_inertia, model).map_err(|e| e.to_string())?;
    let logged = run_drop(config, drop, model, |sample, events| {
        on_progress(sample.time_s);
        log.record(sample, events)
    })
    .map_err(|e| e.to_string())
    .and_then(|summary| {
        log.finish(&summary).map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))?;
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
        run_case_drop(sweep.model, case, mcap.as_deref(), on_progress)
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
