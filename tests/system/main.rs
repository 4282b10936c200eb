//! The command line and the offline runs as a user starts them: exit codes and messages, drops,
//! scenarios and their verdicts, killed and cut runs and their logs, sweeps (locally and on a
//! one-node Slurm cluster).

#[path = "../common/mod.rs"]
mod common;

mod can_check;
mod cli;
mod drop_cli;
mod faults_process;
mod layering;
mod live;
mod protocol;
mod scenario;
mod sweep;
mod validate_cli;
