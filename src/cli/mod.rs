//! The command line: parse, validate, run, map the outcome to an exit code.
//!
//! Exit codes: 0 success, 1 a run that failed, 2 bad input (arguments or configuration), 3 a
//! run whose verdict is INCONCLUSIVE (a check it never exercised), 128 + N a run stopped by
//! signal N (130 for SIGINT, 143 for SIGTERM).

mod can;
mod can_check;
mod candump;
mod drop;
mod emulate;
mod log;
mod modal;
mod monitor;
mod plot;
mod replay;
mod sfd;
mod study;
mod sweep;
mod validate;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::config::ConfigError;

/// touchdown: drop emulator for active-magnetic-bearing machines.
#[derive(Debug, Parser)]
#[command(name = "touchdown", version, about, long_about = None)]
pub struct Cli {
    /// What to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The machine emulated in real time: levitated at speed, power lost, the drop and the coast
    /// on the auxiliary bearings; state on shared memory, every run logged to MCAP.
    #[command(allow_negative_numbers = true)]
    Emulate(emulate::EmulateArgs),
    /// Damped natural frequencies, whirl directions, critical speeds and Campbell tables of the
    /// rotor on its linear supports.
    #[command(allow_negative_numbers = true)]
    Modal(modal::ModalArgs),
    /// A drop from speed onto the auxiliary bearings, in the high-fidelity model (default) or the
    /// reduced one; logged to MCAP.
    #[command(allow_negative_numbers = true)]
    Drop(drop::DropArgs),
    /// PNG plots of a logged drop: orbits with the clearance circle, contact forces, speeds.
    Plot(plot::PlotArgs),
    /// Squeeze film damper force coefficients over a sweep of effective groove clearance
    /// ratios (paper Fig. 4) and the real-time coefficient table's error.
    #[command(allow_negative_numbers = true)]
    Sfd(sfd::SfdArgs),
    /// The paper's design studies: supports, damper clearance, fluid inertia; cases in parallel.
    #[command(allow_negative_numbers = true)]
    Study(study::StudyArgs),
    /// The reduced real-time model against the high-fidelity drop on the same cases: peak
    /// contact force, largest penetration and the backward-whirl verdict.
    #[command(allow_negative_numbers = true)]
    #[command(name = "validate-reduced")]
    ValidateReduced(validate::ValidateArgs),
    /// A running emulator's state, live, from another process over shared memory.
    #[command(allow_negative_numbers = true)]
    Monitor(monitor::MonitorArgs),
    /// The reference AMB supervisor on a SocketCAN interface: heartbeats, levitation and
    /// amplifier commands, power-loss logic; `--fault` makes it misbehave on purpose.
    #[command(allow_negative_numbers = true)]
    #[command(name = "rig-controller")]
    RigController(can::RigControllerArgs),
    /// Malformed CAN traffic (unknown ids, wrong lengths, remote frames, out-of-range values)
    /// in bursts, as a broken or hostile peer sends it.
    #[command(allow_negative_numbers = true)]
    #[command(name = "can-traffic")]
    CanTraffic(can::CanTrafficArgs),
    /// The CAN bridge's throughput on an interface: feedback out and controller frames in at a
    /// given rate each way, lost frames counted.
    #[command(allow_negative_numbers = true)]
    #[command(name = "bench-can")]
    BenchCan(can::BenchCanArgs),
    /// Design sweeps over parameter axes: on this machine (resumable) or as Slurm job arrays,
    /// merged into one table with plots.
    Sweep(sweep::SweepArgs),
    /// A run log's CAN frames as a can-utils candump log (`candump -l` format), the
    /// emulator's under IFACE and the ones it received under IFACE-rx.
    Export(candump::ExportArgs),
    /// A candump log (`candump -l` / `-L`) as a run log with `/can/tx` and `/can/rx`.
    Import(candump::ImportArgs),
    /// A logged run again: its CAN feedback onto a bus with the logged timing (`--can`), or
    /// the model re-run from the log and compared with it byte for byte (`--verify`).
    #[command(allow_negative_numbers = true)]
    Replay(replay::ReplayArgs),
    /// Run logs: `check` says what an MCAP file holds and whether it is complete, `recover`
    /// rewrites a truncated one (a killed run) as a complete file.
    #[command(subcommand)]
    Log(log::LogCommand),
    /// CAN databases and signal maps: `check` holds a map to a controller's DBC before any run.
    #[command(subcommand)]
    Can(can_check::CanCommand),
}

/// Everything a command can fail with.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The configuration file is missing, not TOML, or invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A command-line value makes the configuration invalid.
    #[error(transparent)]
    Override(#[from] crate::config::overrides::OverrideError),
    /// The live view could not start: a bad address or rate, or a port that is taken.
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    /// A live replay failed.
    #[error(transparent)]
    Playback(#[from] crate::live::playback::PlaybackError),
    /// A command-line value is out of range.
    #[error("{option}: {reason}")]
    Usage {
        /// The option, e.g. `--campbell`.
        option: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// The modal analysis failed.
    #[error(transparent)]
    Modal(#[from] crate::sim::modal::ModalError),
    /// The drop could not be set up or failed.
    #[error(transparent)]
    Drop(#[from] crate::sim::drop::DropError),
    /// A drop of either model, offline, failed.
    #[error(transparent)]
    OfflineDrop(#[from] crate::sim::offline::OfflineDropError),
    /// A log could not be written or read.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// The squeeze film damper model failed.
    #[error(transparent)]
    Sfd(#[from] crate::model::sfd::SfdError),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// A run completed but failed its checks.
    #[error("{0}")]
    Failed(String),
    /// A run completed without showing that its checks hold.
    #[error("{0}")]
    Inconclusive(String),
    /// A signal stopped the run (its log finalized, its report printed).
    #[error("stopped by {name}: the run is incomplete")]
    Interrupted {
        /// The signal's name.
        name: String,
        /// Its number.
        signal: i32,
    },
    /// A case of a study or a validation failed, or its worker did not return.
    #[error("{command}: case {case}: {reason}")]
    Case {
        /// The command (`study`, `validate-reduced`).
        command: &'static str,
        /// The case, with its drop phase where it has one.
        case: String,
        /// What went wrong.
        reason: String,
    },
    /// The shared-memory transport failed, or nothing arrived on it.
    #[error(transparent)]
    Shm(#[from] crate::runtime::shm::ShmError),
    /// A sweep's plan, directory or run failed.
    #[error(transparent)]
    Sweep(Box<crate::sweep::SweepError>),
    /// A candump file is malformed, or a frame has no candump form.
    #[error(transparent)]
    Candump(#[from] crate::log::candump::CandumpError),
    /// A replay onto a bus could not run.
    #[error(transparent)]
    Send(#[from] crate::replay::send::SendError),
    /// A log could not be verified.
    #[error(transparent)]
    Verify(#[from] crate::replay::verify::VerifyError),
    /// A log could not be checked or recovered, or is incomplete.
    #[error(transparent)]
    Recover(#[from] crate::log::recover::RecoverError),
    /// An input file could not be read.
    #[error("cannot read {path}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// Writing output failed.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// Where.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
}

impl From<crate::sweep::SweepError> for CliError {
    fn from(e: crate::sweep::SweepError) -> Self {
        CliError::Sweep(Box::new(e))
    }
}

impl CliError {
    /// 2 for bad input, 1 for a failed run, 3 for an inconclusive one, 128 + N for a run
    /// stopped by signal N.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Inconclusive(_) => 3,
            CliError::Interrupted { signal, .. } => {
                u8::try_from(128 + signal.clamp(&1, &127)).unwrap_or(1)
            }
            CliError::Config(_) | CliError::Override(_) | CliError::Usage { .. } => 2,
            CliError::Sfd(crate::model::sfd::SfdError::Config(_)) => 2,
            CliError::OfflineDrop(crate::sim::offline::OfflineDropError::Film(
                crate::model::sfd::SfdError::Config(_),
            )) => 2,
            CliError::Sweep(e) if e.is_bad_input() => 2,
            CliError::Candump(e) if e.is_bad_input() => 2,
            CliError::Send(e) if e.is_bad_input() => 2,
            CliError::Verify(crate::replay::verify::VerifyError::Incomplete { .. }) => 2,
            CliError::Verify(crate::replay::verify::VerifyError::Log(e)) if e.is_bad_input() => 2,
            CliError::Log(e) if e.is_bad_input() => 2,
            CliError::Live(_) => 2,
            CliError::Playback(crate::live::playback::PlaybackError::Log(e))
                if e.is_bad_input() =>
            {
                2
            }
            CliError::Playback(_) => 2,
            CliError::Read { .. } => 2,
            CliError::Recover(
                crate::log::recover::RecoverError::Incomplete { .. }
                | crate::log::recover::RecoverError::SameFile { .. },
            ) => 2,
            CliError::Shm(
                crate::runtime::shm::ShmError::InvalidInstance { .. }
                | crate::runtime::shm::ShmError::InvalidPrefix { .. },
            ) => 2,
            CliError::Modal(_)
            | CliError::Drop(_)
            | CliError::OfflineDrop(_)
            | CliError::Log(_)
            | CliError::Sfd(_)
            | CliError::Plot(_)
            | CliError::Failed(_)
            | CliError::Case { .. }
            | CliError::Shm(_)
            | CliError::Sweep(_)
            | CliError::Candump(_)
            | CliError::Send(_)
            | CliError::Verify(_)
            | CliError::Recover(_)
            | CliError::Write { .. } => 1,
        }
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Emulate(args) => emulate::run_emulate(&args),
        Command::Modal(args) => modal::run(&args),
        Command::Drop(args) => drop::run(&args),
        Command::Plot(args) => plot::run(&args),
        Command::Sfd(args) => sfd::run(&args),
        Command::Study(args) => study::run(&args),
        Command::ValidateReduced(args) => validate::run(&args),
        Command::Monitor(args) => monitor::run(&args),
        Command::RigController(args) => can::run_rig_controller(&args),
        Command::CanTraffic(args) => can::run_can_traffic(&args),
        Command::BenchCan(args) => can::run_bench_can(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Export(args) => candump::run_export(&args),
        Command::Import(args) => candump::run_import(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Log(command) => log::run(&command),
        Command::Can(command) => can_check::run(&command),
    }
}

/// The binary's entry point: parse arguments, run, print any error once, exit with its code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("touchdown: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Writes stdout text, treating a closed pipe (`| head`) as success.
pub(crate) fn print_stdout(text: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(cause) => Err(CliError::Write {
            path: PathBuf::from("<stdout>"),
            cause,
        }),
    }
}

/// Checks, before anything runs, that the output file `path` that `option` names can be
/// created: not a folder, in a folder that exists. Bad input (exit 2) otherwise, said at once
/// instead of after a whole run.
pub(crate) fn check_output(option: &'static str, path: &std::path::Path) -> Result<(), CliError> {
    if path.is_dir() {
        return Err(CliError::Usage {
            option,
            reason: format!("{} is a folder: give a file name", path.display()),
        });
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !folder.is_dir() {
        return Err(CliError::Usage {
            option,
            reason: format!(
                "cannot write {}: the folder {} does not exist",
                path.display(),
                folder.display()
            ),
        });
    }
    Ok(())
}

/// `--jobs`, or the CPUs there are, at most one per case.
pub(crate) fn job_count(jobs: Option<usize>, cases: usize) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, cases.max(1))
}

/// Runs `run` on every case on `jobs` worker threads, each taking the next case; the outcomes in
/// the cases' order (`None` for a case no worker reached).
pub(crate) fn in_parallel<C: Sync, R: Send, E: Send>(
    cases: &[C],
    jobs: usize,
    run: impl Fn(&C) -> Result<R, E> + Sync,
) -> Vec<Option<Result<R, E>>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R, E>>>> =
        Mutex::new((0..cases.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(case) = cases.get(i) else { break };
                    let outcome = run(case);
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(outcome);
                    }
                }
            });
        }
    });
    results.into_inner().unwrap_or_default()
}
