//! A sweep's output directory: the manifest (the expanded plan), one JSON result file per case,
//! written atomically (a temporary file renamed into place), and whether a case is complete.
//!
//! ```text
//! DIR/sweep-cases.json        the manifest: sweep, model, axes, every case's index, hash, parameters
//! DIR/cases/case-000042.json  case 42's result (CaseRecord)
//! DIR/mcap/case-000042.mcap   its MCAP log, when the plan keeps them
//! DIR/sweep.csv, sweep.json   the merged table (merge)
//! DIR/plots/*.png             each output against each swept parameter (plots)
//! DIR/sweep.sbatch, slurm/    the Slurm job-array script and its task logs (slurm)
//! ```
//!
//! A case is complete when its result file parses, is for this sweep, this index and this case
//! definition (the hash), holds a summary, and (when the plan keeps logs) its MCAP log exists.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use super::SweepError;
use super::plan::{AxisKind, Case, Sweep};
use crate::sim::offline::DropModel;

/// The manifest's file name in a sweep directory.
pub const MANIFEST_FILE: &str = "sweep-cases.json";
/// Format tag of the manifest.
pub const MANIFEST_FORMAT: &str = "touchdown-sweep-manifest/1";
/// Format tag of a case result file.
pub const RECORD_FORMAT: &str = "touchdown-sweep-result/1";

/// One axis as the manifest keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestAxis {
    /// The parameter path.
    pub path: String,
    /// List, range or random.
    pub kind: AxisKind,
    /// The values of a list or range axis, in order (empty for a random axis).
    pub values: Vec<serde_json::Value>,
}

/// One case as the manifest keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestCase {
    /// The case index.
    pub index: usize,
    /// The case definition's hash.
    pub hash: String,
    /// The swept parameters' values, in axis order, as `[path, value]` pairs.
    pub parameters: Vec<(String, serde_json::Value)>,
}

/// The expanded plan as stored in its output directory: what `sweep collect` needs without the
/// plan file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub sweep: String,
    /// The drop model.
    pub model: DropModel,
    /// Whether each case keeps its MCAP log.
    pub keep_mcap: bool,
    /// The axes in plan order.
    pub axes: Vec<ManifestAxis>,
    /// Every case, by index.
    pub cases: Vec<ManifestCase>,
}

impl Manifest {
    /// The manifest of a sweep.
    pub fn of(sweep: &Sweep) -> Self {
        Self {
            format: MANIFEST_FORMAT.into(),
            sweep: sweep.name.clone(),
            model: sweep.model,
            keep_mcap: sweep.keep_mcap,
            axes: sweep
                .axes
                .iter()
                .map(|a| ManifestAxis {
                    path: a.path.clone(),
                    kind: a.kind,
                    values: if a.kind == AxisKind::Random {
                        Vec::new()
                    } else {
                        a.values
                            .iter()
                            .map(|v| serde_json::to_value(v).unwrap_or_default())
                            .collect()
                    },
                })
                .collect(),
            cases: sweep
                .cases
                .iter()
                .map(|c| ManifestCase {
                    index: c.index,
                    hash: c.hash.clone(),
                    parameters: c.parameters.clone(),
                })
                .collect(),
        }
    }

    /// Reads `DIR/sweep-cases.json`.
    pub fn read(dir: &Path) -> Result<Self, SweepError> {
        let path = dir.join(MANIFEST_FILE);
        if !path.is_file() {
            return Err(SweepError::NotASweep {
                dir: dir.to_path_buf(),
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|cause| SweepError::Io {
            path: path.clone(),
            cause,
        })?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| SweepError::Corrupt {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        if m.format != MANIFEST_FORMAT {
            return Err(SweepError::Corrupt {
                path,
                reason: format!("format \"{}\", expected \"{MANIFEST_FORMAT}\"", m.format),
            });
        }
        Ok(m)
    }

    /// Writes the manifest into `dir` (made if missing), unless it is there already with the
    /// same content. A manifest of another sweep is an error.
    pub fn store(&self, dir: &Path) -> Result<(), SweepError> {
        create_dir(dir)?;
        let path = dir.join(MANIFEST_FILE);
        if path.is_file() {
            match Self::read(dir) {
                Ok(old) if old == *self => return Ok(()),
                Ok(old) if old.sweep != self.sweep => {
                    return Err(SweepError::OtherSweep {
                        dir: dir.to_path_buf(),
                        found: old.sweep,
                        expected: self.sweep.clone(),
                    });
                }
                _ => {}
            }
        }
        let mut text = serde_json::to_string_pretty(self).map_err(|e| SweepError::Corrupt {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        text.push('\n');
        write_atomic(&path, text.as_bytes())
    }
}

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The drop ran to its end; the summary is in the record.
    Complete,
    /// The drop failed; the error is in the record.
    Failed,
}

/// Where and when a case ran: kept in its result file, left out of the merged table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `sweep run` or `sweep case`.
    pub runner: String,
    /// The host's name.
    pub host: String,
    /// The process.
    pub pid: u32,
    /// Start, seconds since the Unix epoch.
    pub started_unix_s: f64,
    /// Wall time of the case.
    pub wall_time_s: f64,
    /// `SLURM_JOB_ID`, in an array task.
    pub slurm_job_id: Option<String>,
    /// `SLURM_ARRAY_JOB_ID`, in an array task.
    pub slurm_array_job_id: Option<String>,
    /// `SLURM_ARRAY_TASK_ID`, in an array task.
    pub slurm_array_task_id: Option<String>,
    /// The touchdown version.
    pub touchdown_version: String,
}

impl Provenance {
    /// The provenance of a case starting now in this process.
    pub fn here(runner: &str) -> Self {
        let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        Self {
            runner: runner.into(),
            host: host_name(),
            pid: std::process::id(),
            started_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
            wall_time_s: 0.0,
            slurm_job_id: env("SLURM_JOB_ID"),
            slurm_array_job_id: env("SLURM_ARRAY_JOB_ID"),
            slurm_array_task_id: env("SLURM_ARRAY_TASK_ID"),
            touchdown_version: env!("CARGO_PKG_VERSION").into(),
        }
    }
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// One case's result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// [`RECORD_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub sweep: String,
    /// The case index.
    pub index: usize,
    /// The case definition's hash.
    pub hash: String,
    /// The swept parameters' values, as `[path, value]` pairs.
    pub parameters: Vec<(String, serde_json::Value)>,
    /// Whether the drop ran to its end.
    pub outcome: Outcome,
    /// The drop summary (`touchdown drop --json`'s figures), when complete.
    pub summary: Option<serde_json::Value>,
    /// What failed, when failed.
    pub error: Option<String>,
    /// Where and when it ran (not merged).
    pub provenance: Provenance,
}

impl CaseRecord {
    /// A record of `case` of `sweep`.
    pub fn new(
        sweep: &str,
        case: &Case,
        result: Result<serde_json::Value, String>,
        provenance: Provenance,
    ) -> Self {
        let (outcome, summary, error) = match result {
            Ok(s) => (Outcome::Complete, Some(s), None),
            Err(e) => (Outcome::Failed, None, Some(e)),
        };
        Self {
            format: RECORD_FORMAT.into(),
            sweep: sweep.into(),
            index: case.index,
            hash: case.hash.clone(),
            parameters: case.parameters.clone(),
            outcome,
            summary,
            error,
            provenance,
        }
    }

    /// Writes the record to its file in `dir`, atomically.
    pub fn store(&self, dir: &Path) -> Result<PathBuf, SweepError> {
        let path = case_file(dir, self.index);
        create_dir(path.parent().unwrap_or(dir))?;
        let mut text = serde_json::to_string_pretty(self).map_err(|e| SweepError::Corrupt {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        text.push('\n');
        write_atomic(&path, text.as_bytes())?;
        Ok(path)
    }
}

/// Where a case's result file goes.
pub fn case_file(dir: &Path, index: usize) -> PathBuf {
    dir.join("cases").join(format!("case-{index:06}.json"))
}

/// Where a case's MCAP log goes.
pub fn mcap_file(dir: &Path, index: usize) -> PathBuf {
    dir.join("mcap").join(format!("case-{index:06}.mcap"))
}

/// What a sweep directory holds for one case.
#[derive(Debug, Clone, PartialEq)]
pub enum CaseStatus {
    /// A complete result: its summary.
    Complete(serde_json::Value),
    /// The case ran and failed: the error.
    Failed(String),
    /// No result file.
    Missing,
    /// A result file that does not count: unreadable, or for another case definition.
    Stale(String),
}

impl CaseStatus {
    /// Whether the case needs no further run.
    pub fn is_complete(&self) -> bool {
        matches!(self, CaseStatus::Complete(_))
    }
}

/// The state of case `case` of the sweep `sweep` in `dir`.
pub fn case_status(dir: &Path, sweep: &str, keep_mcap: bool, case: &ManifestCase) -> CaseStatus {
    let path = case_file(dir, case.index);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return CaseStatus::Missing,
        Err(e) => return CaseStatus::Stale(format!("unreadable: {e}")),
    };
    let record: CaseRecord = match serde_json::from_str(&text) {
        Ok(r) => r,
        Err(e) => return CaseStatus::Stale(format!("not a result file: {e}")),
    };
    if record.format != RECORD_FORMAT || record.sweep != sweep || record.index != case.index {
        return CaseStatus::Stale(format!(
            "a result of {} case {} ({}), not of {sweep} case {}",
            record.sweep, record.index, record.format, case.index
        ));
    }
    if record.hash != case.hash {
        return CaseStatus::Stale(format!(
            "written for another case definition (hash {}, the plan's is {}): the plan or its base changed",
            record.hash, case.hash
        ));
    }
    match (record.outcome, record.summary, record.error) {
        (Outcome::Complete, Some(summary), _) if summary.get("max_contact_force_n").is_some() => {
            if keep_mcap && !mcap_file(dir, case.index).is_file() {
                CaseStatus::Stale("its MCAP log is missing".into())
            } else {
                CaseStatus::Complete(summary)
            }
        }
        (Outcome::Complete, ..) => CaseStatus::Stale("complete but without a summary".into()),
        (Outcome::Failed, _, error) => CaseStatus::Failed(error.unwrap_or_default()),
    }
}

pub(crate) fn create_dir(dir: &Path) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|cause| SweepError::Io {
        path: dir.to_path_buf(),
        cause,
    })
}

/// A temporary name next to `path`, unique to this process and call: `.NAME.tmp-PID-N`.
pub(crate) fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// Writes `bytes` to `path` so that readers see the old file or the whole new one, never a part:
/// a temporary file in the same directory, flushed to disk, renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    use std::io::Write;
    let tmp = temporary_path(path);
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |cause| SweepError::Io { path: p, cause }
    };
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
