//! `touchdown replay RUN.mcap`: `--can IFACE` sends the log's CAN feedback onto a bus again
//! with its logged timing ([`crate::replay::send`]); `--verify` re-runs the model from the log
//! and compares its state channels with the logged ones ([`crate::replay::verify`]).

use std::path::PathBuf;

use clap::{ArgGroup, Args};

use super::{CliError, print_stdout};
use crate::live::playback::{self, PlaybackOptions};
use crate::replay::send::{Schedule, SendReport, Settings, send};
use crate::replay::verify::{VerifyReport, verify};
use crate::rt::signal::StopFlag;

/// Arguments of `touchdown replay`.
#[derive(Debug, Args)]
#[command(group(ArgGroup::new("mode").required(true).args(["can", "verify", "live"])))]
pub struct ReplayArgs {
    /// The run log.
    #[arg(value_name = "RUN.mcap")]
    pub log: PathBuf,
    /// Send the log's `/can/tx` frames (the emulator's feedback) onto this SocketCAN interface
    /// with their logged wall-clock timing.
    #[arg(long, value_name = "IFACE", conflicts_with = "verify")]
    pub can: Option<String>,
    /// Speed-up of the replay: the logged intervals are divided by it [default: 1.0].
    #[arg(long, value_name = "R", conflicts_with = "verify")]
    pub rate: Option<f64>,
    /// Start over after the last frame, until SIGINT or SIGTERM.
    #[arg(long = "loop", conflicts_with = "verify")]
    pub repeat: bool,
    /// Run the model again from the log's configuration, scenario and commands, and compare
    /// its state channels with the logged ones byte for byte; exit 1 at a difference.
    #[arg(long)]
    pub verify: bool,
    /// Serve the log over the Foxglove WebSocket protocol at ADDR (host:port) [default ADDR:
    /// 127.0.0.1:8765], at its logged pace, with Foxglove's playback control (play, pause,
    /// speed, seek), until SIGINT or SIGTERM.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR, conflicts_with_all = ["can", "verify"])]
    pub live: Option<String>,
    #[command(flatten)]
    pub live_options: super::emulate::LiveArgs,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `touchdown replay`.
pub fn run(args: &ReplayArgs) -> Result<(), CliError> {
    match (&args.can, &args.live) {
        (Some(iface), _) => run_send(args, iface),
        (None, Some(addr)) => run_live(args, addr),
        (None, None) => run_verify(args),
    }
}

fn rate_of(args: &ReplayArgs) -> Result<f64, CliError> {
    let rate = args.rate.unwrap_or(1.0);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(CliError::Usage {
            option: "--rate",
            reason: format!("{rate} is not a positive number"),
        });
    }
    Ok(rate)
}

fn run_live(args: &ReplayArgs, addr: &str) -> Result<(), CliError> {
    let options = PlaybackOptions {
        rate: rate_of(args)?,
        repeat: args.repeat,
        wait_s: args.live_options.live_wait_s,
    };
    let live = args.live_options.options(addr)?;
    let stop = StopFlag::register()
        .map_err(|e| CliError::Failed(format!("installing the signal handlers: {e}")))?;
    let report = playback::serve(
        &args.log,
        &live,
        &options,
        || stop.is_set(),
        |url| {
            eprintln!(
                "touchdown: replaying {} live on {url}: in Foxglove, Open connection > Foxglove WebSocket; layout configs/foxglove/touchdown.json; stop with Ctrl-C",
                args.log.display()
            )
        },
    )?;
    print_stdout(&if args.json {
        serde_json::to_string(&report).unwrap_or_default() + "\n"
    } else {
        format!(
            "replayed {} live: {} messages over {:.3} s of log time, {} pass(es), {} seek(s)\n{}\n",
            report.path,
            report.messages,
            (report.end_ns - report.start_ns) as f64 * 1e-9,
            report.passes,
            report.seeks,
            super::emulate::live_text(&report.live)
        )
    })
}

fn run_send(args: &ReplayArgs, iface: &str) -> Result<(), CliError> {
    let rate = rate_of(args)?;
    let schedule = Schedule::from_log(&args.log)?;
    let transport = super::can::can_interface(iface)?;
    let stop = StopFlag::register()
        .map_err(|e| CliError::Failed(format!("installing the signal handlers: {e}")))?;
    let settings = Settings {
        rate,
        repeat: args.repeat,
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Failed(format!("starting the tokio runtime: {e}")))?;
    let report = runtime.block_on(send(&transport, &schedule, &settings, || stop.is_set()))?;
    print_stdout(&if args.json {
        serde_json::to_string(&report).unwrap_or_default() + "\n"
    } else {
        send_text(args, &report)
    })?;
    match report.send_errors {
        0 => Ok(()),
        n => Err(CliError::Failed(format!(
            "{n} of {} frames failed to send; the first: {}",
            report.frames_sent + n,
            report.first_send_error.as_deref().unwrap_or("?")
        ))),
    }
}

fn send_text(args: &ReplayArgs, r: &SendReport) -> String {
    format!(
        "replayed {} frames of {} onto {} at rate {} ({} pass(es) of {} frames{}) in {:.3} s; lateness worst {:.3} ms, mean {:.3} ms; {} send error(s)\n",
        r.frames_sent,
        args.log.display(),
        r.bus,
        r.rate,
        r.passes,
        r.frames_per_pass,
        if r.stopped {
            ", stopped by a signal"
        } else {
            ""
        },
        r.wall_time_s,
        r.worst_lateness_ms,
        r.mean_lateness_ms,
        r.send_errors,
    )
}

fn verify_text(r: &VerifyReport) -> String {
    let mut t = format!(
        "verify {}: {} steps replayed, {} commands applied, {} state messages compared: ",
        r.path, r.steps, r.commands, r.messages_compared
    );
    match &r.divergence {
        None => t += "identical to the log\n",
        Some(d) => {
            t += &format!(
                "DIVERGED at {:.6} s on {} (message {}), field {}: logged {}, replayed {}\n",
                d.time_s, d.channel, d.sequence, d.field, d.logged, d.replayed
            )
        }
    }
    t
}

fn run_verify(args: &ReplayArgs) -> Result<(), CliError> {
    let report = verify(&args.log)?;
    print_stdout(&if args.json {
        serde_json::to_string(&report).unwrap_or_default() + "\n"
    } else {
        verify_text(&report)
    })?;
    match &report.divergence {
        None => Ok(()),
        Some(d) => Err(CliError::Failed(format!(
            "{}: the replay diverges from the log at {:.6} s on {}, field {}: logged {}, replayed {}",
            report.path, d.time_s, d.channel, d.field, d.logged, d.replayed
        ))),
    }
}
