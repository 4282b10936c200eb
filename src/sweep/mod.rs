//! Design sweeps: many drops of one machine over parameter axes, run on this machine or as
//! Slurm job arrays, resumable, merged into one table.
//!
//! - [`plan`]: the sweep plan (`configs/sweeps/*.toml`), validated against the base machine
//!   before anything runs, and expanded into its cases (a pure function of the plan).
//! - [`result`]: one JSON result file per case, written atomically, and whether a case is
//!   complete; the manifest of a sweep's output directory.
//! - [`merge`]: the merged table (CSV and JSON) in case order, and the list of missing or
//!   failed cases.
//! - [`exec`]: running one case (the high-fidelity drop or the reduced model).
//! - [`slurm`]: the sbatch job-array script.
//! - [`plots`]: each output against each swept parameter.
//!
//! A case's result depends only on its definition (the resolved machine configuration and the
//! model): every drop is single-threaded and deterministic, and the per-run details (host,
//! times, Slurm job) sit in a `provenance` field the merge leaves out. So the merged files are
//! the same bytes whether the cases ran in one `sweep run`, in Slurm array tasks, or one by one
//! with `sweep case` (with the same binary on the same system libraries).

pub mod exec;
pub mod merge;
pub mod plan;
pub mod plots;
pub mod result;
pub mod slurm;

use std::path::PathBuf;

pub use merge::Collected;
pub use plan::{Case, SlurmOptions, Sweep};
pub use result::Manifest;

/// Everything a sweep can fail with.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The plan file could not be read.
    #[error("{}: cannot read the plan: {cause}", plan.display())]
    Read {
        /// The plan file.
        plan: PathBuf,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The plan is not TOML, has an unknown key or a value of the wrong type.
    #[error(transparent)]
    Parse(crate::config::ConfigError),
    /// The plan's base machine configuration is missing or invalid.
    #[error("{}: base: {cause}", plan.display())]
    Base {
        /// The plan file.
        plan: PathBuf,
        /// What is wrong with the base configuration.
        cause: crate::config::ConfigError,
    },
    /// A plan value is out of range or inconsistent with another.
    #[error("{}: {key}: {reason}", plan.display())]
    Invalid {
        /// The plan file.
        plan: PathBuf,
        /// Key path in the plan, e.g. `axes[1].range.count`.
        key: String,
        /// Why it is rejected.
        reason: String,
    },
    /// An axis has no values.
    #[error("{}: {axis} ({path}): the axis is empty: it needs at least one value", plan.display())]
    EmptyAxis {
        /// The plan file.
        plan: PathBuf,
        /// Which axis, e.g. `axes[1]`.
        axis: String,
        /// Its parameter path.
        path: String,
    },
    /// A parameter path does not name a key of the machine configuration.
    #[error("{}: {axis}: unknown parameter path `{path}`: {reason}", plan.display())]
    UnknownPath {
        /// The plan file.
        plan: PathBuf,
        /// Which axis (`axes[1]`) or fixed setting (`set`).
        axis: String,
        /// The path.
        path: String,
        /// What is missing.
        reason: String,
    },
    /// A parameter value makes the machine configuration invalid.
    #[error("{}: {axis}: {path} = {value}: {reason}", plan.display())]
    BadValue {
        /// The plan file.
        plan: PathBuf,
        /// Which axis or `set`.
        axis: String,
        /// The path.
        path: String,
        /// The value, as TOML.
        value: String,
        /// Why the configuration rejects it.
        reason: String,
    },
    /// One combination of parameter values makes the machine configuration invalid.
    #[error("{}: case {index} ({parameters}): {reason}", plan.display())]
    BadCase {
        /// The plan file.
        plan: PathBuf,
        /// The case index.
        index: usize,
        /// The case's parameters, `path = value, ...`.
        parameters: String,
        /// Why the configuration rejects it.
        reason: String,
    },
    /// `--index` names no case of the plan.
    #[error("{}: case {index} does not exist: the plan has {cases} cases (0 to {})", plan.display(), cases.saturating_sub(1))]
    NoSuchCase {
        /// The plan file.
        plan: PathBuf,
        /// The index asked for.
        index: usize,
        /// How many cases there are.
        cases: usize,
    },
    /// A directory is not a sweep's output directory.
    #[error(
        "{}: not a sweep directory (no {}); `touchdown sweep run` or `sweep slurm` makes one",
        dir.display(),
        result::MANIFEST_FILE
    )]
    NotASweep {
        /// The directory.
        dir: PathBuf,
    },
    /// The output directory belongs to another sweep.
    #[error("{}: holds the results of sweep \"{found}\", not \"{expected}\": use another --out", dir.display())]
    OtherSweep {
        /// The directory.
        dir: PathBuf,
        /// The sweep the directory holds.
        found: String,
        /// The plan's sweep.
        expected: String,
    },
    /// A file could not be read or written.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A file of the sweep directory is not what it should be.
    #[error("{}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Slurm (sbatch, squeue) failed.
    #[error("slurm: {0}")]
    Slurm(String),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

impl SweepError {
    /// Whether the error is bad input (the plan, an option or a directory), as opposed to a run
    /// that failed.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            SweepError::Read { .. }
                | SweepError::Parse(_)
                | SweepError::Base { .. }
                | SweepError::Invalid { .. }
                | SweepError::EmptyAxis { .. }
                | SweepError::UnknownPath { .. }
                | SweepError::BadValue { .. }
                | SweepError::BadCase { .. }
                | SweepError::NoSuchCase { .. }
                | SweepError::NotASweep { .. }
                | SweepError::OtherSweep { .. }
        )
    }
}

/// FNV-1a, 64 bits: the identity of a case definition (not a cryptographic hash; it tells a
/// result file written for another definition from the right one).
pub(crate) fn fnv1a_64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    /// FNV-1a's published test vectors.
    #[test]
    fn fnv1a_vectors() {
        assert_eq!(super::fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(super::fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(super::fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
