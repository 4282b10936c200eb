//! Running one case: its drop on the plan's model, the summary, the result file.

use std::path::Path;
use std::time::Instant;

use super::SweepError;
use super::plan::{Case, Model, Sweep};
use super::result::{CaseRecord, Provenance, mcap_file, temporary_path};
use crate::config::SupportKind;
use crate::log::drop_log::{DropLog, LoggedModel};
use crate::sim::drop::{DropSummary, DropSystem, simulate};

/// Runs the drop of `case` with `model`; with `mcap`, logs it there (written under a temporary
/// name and renamed when finished). `on_progress` gets the simulated time as the high-fidelity
/// drop advances.
pub fn run_drop(
    model: Model,
    case: &Case,
    mcap: Option<&Path>,
    mut on_progress: impl FnMut(f64),
) -> Result<DropSummary, String> {
    let config = &case.config;
    let drop = config
        .drop
        .as_ref()
        .ok_or("the configuration has no [drop] section")?;
    match model {
        Model::Reduced => crate::sim::reduced::drop_summary(config, drop)
            .map(|(summary, _)| summary)
            .map_err(|e| e.to_string()),
        Model::HighFidelity => {
            let film = match (&config.sfd, drop.support) {
                (Some(sfd), SupportKind::Sfd) => {
                    Some(crate::sim::drop_film::fe_film(sfd, sfd.fluid_inertia)?)
                }
                _ => None,
            };
            let mut system = DropSystem::new(config, drop, film).map_err(|e| e.to_string())?;
            let fluid_inertia = config.sfd.as_ref().is_some_and(|s| s.fluid_inertia);
            let Some(path) = mcap else {
                let (summary, _) = simulate(&mut system, drop, |sample, _| {
                    on_progress(sample.time_s);
                    true
                })
                .map_err(|e| e.to_string())?;
                return Ok(summary);
            };
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            }
            let tmp = temporary_path(path);
            let mut log =
                DropLog::create(&tmp, config, drop, fluid_inertia, LoggedModel::HighFidelity)
                    .map_err(|e| e.to_string())?;
            let mut log_error = None;
            let run = simulate(&mut system, drop, |sample, events| {
                on_progress(sample.time_s);
                match log.write(sample, events) {
                    Ok(()) => true,
                    Err(e) => {
                        log_error = Some(e);
                        false
                    }
                }
            });
            let finished = match (run, log_error) {
                (Ok((summary, _)), None) => log
                    .finish(&summary)
                    .map(|()| summary)
                    .map_err(|e| e.to_string()),
                (Err(e), _) => Err(e.to_string()),
                (Ok(_), Some(e)) => Err(e.to_string()),
            };
            let renamed = finished.and_then(|summary| {
                std::fs::rename(&tmp, path)
                    .map(|()| summary)
                    .map_err(|e| format!("{}: {e}", path.display()))
            });
            if renamed.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            renamed
        }
    }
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
        run_drop(sweep.model, case, mcap.as_deref(), on_progress)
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
