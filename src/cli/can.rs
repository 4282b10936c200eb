//! The CAN-side commands: `touchdown rig-controller` (the reference supervisor on an
//! interface), `touchdown can-traffic` (malformed traffic, as a hostile or broken peer sends it)
//! and `touchdown bench-can` (the bridge's throughput on an interface).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::{Duration, Instant};

use clap::Args;
use serde::Serialize;

use super::emulate::{FaultArg, parse_fault};
use super::{CliError, print_stdout};
use crate::can::bench_peer;
use crate::can::counters::FrameCounters;
use crate::can::hostile::{TrafficCounts, malformed};
use crate::can::transport::{Link, SocketCan, Transport};
use crate::can::wire::Wire;
use crate::emulator::record::{StateSample, flags};
use crate::log::run_log::{RunLog, RunMeta, spawn_logger};
use crate::rig::controller::{Periods, Supervisor};
use crate::rig::run::run_controller;
use crate::rng::SplitMix64;
use crate::rt::signal::StopFlag;
use crate::runtime::bridge::{BridgeChannels, BridgeReport, BridgeSettings, run_bridge};

/// Arguments of `touchdown rig-controller`.
#[derive(Debug, Args)]
pub struct RigControllerArgs {
    /// The SocketCAN interface the emulator is on.
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// Misbehave on purpose: no-shutdown, late-shutdown[:MS], stopped-heartbeat[:S].
    #[arg(long, value_name = "FAULT", default_value = "none", value_parser = parse_fault)]
    pub fault: FaultArg,
    /// Speed setpoint while levitating.
    #[arg(long, value_name = "RPM", default_value_t = 20_000.0)]
    pub speed_rpm: f64,
    /// Shut down for a fault after this long without feedback.
    #[arg(long, value_name = "MS", default_value_t = 20.0)]
    pub feedback_timeout_ms: f64,
    /// Stop after this long (default: at SIGINT or SIGTERM).
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The protocol on the bus: the controller's own DBC and signal map.
    #[command(flatten)]
    pub protocol: super::can_check::ProtocolArgs,
    /// A machine file whose `[can]` section gives the protocol (--dbc/--map win over it).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::Failed(format!("starting the tokio runtime: {e}")))
}

fn protocol() -> Result<Wire, CliError> {
    Wire::builtin().map_err(|e| CliError::Failed(e.to_string()))
}

/// Completes at a signal or after `duration_s`.
async fn until_stopped(stop: &StopFlag, duration_s: Option<f64>) {
    let started = Instant::now();
    let limit = duration_s.map(Duration::from_secs_f64);
    while !stop.is_set() && limit.is_none_or(|l| started.elapsed() < l) {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

fn positive(option: &'static str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(CliError::Usage {
            option,
            reason: format!("{v} is not a positive number"),
        })
    }
}

/// Runs `touchdown rig-controller`.
pub fn run_rig_controller(args: &RigControllerArgs) -> Result<(), CliError> {
    let timeout_s = positive("--feedback-timeout-ms", args.feedback_timeout_ms)? * 1e-3;
    if let Some(d) = args.duration_s {
        positive("--duration-s", d)?;
    }
    let machine = args
        .config
        .as_deref()
        .map(crate::config::MachineConfig::load)
        .transpose()?;
    let (protocol, _) = args.protocol.load(
        args.config.as_deref(),
        machine.as_ref().and_then(|m| m.can.as_ref()),
    )?;
    let stop = StopFlag::register()
        .map_err(|e| CliError::Failed(format!("installing the signal handlers: {e}")))?;
    let periods = Periods {
        feedback_timeout_s: timeout_s,
        ..Periods::default()
    };
    let supervisor = Supervisor::new(args.speed_rpm, periods, args.fault.0);
    let transport = can_interface(&args.can)?;
    let report = runtime()?.block_on(run_controller(
        &transport,
        &protocol,
        supervisor,
        until_stopped(&stop, args.duration_s),
    ));
    let text = if args.json {
        serde_json::to_string(&report).unwrap_or_default() + "\n"
    } else {
        let f = &report.frames;
        let mut t = format!(
            "rig-controller on {}: state {:?}; {} frames received ({} bad, {} counter jumps), {} sent; link opened {} time(s), {} failure(s)\n",
            report.bus,
            report.state,
            f.rx_frames,
            f.bad.total(),
            f.counter_jumps,
            f.tx_frames,
            report.link.opened,
            report.link.failures
        );
        for (i, d) in report.drops.iter().enumerate() {
            t += &format!(
                "drop {}: {:?} at {:.4} s, shutdown {}, touchdown {}\n",
                i + 1,
                d.cause,
                d.detected_s,
                d.shutdown_s
                    .map_or("none".into(), |s| format!("at {s:.4} s")),
                d.touchdown_s
                    .map_or("none".into(), |s| format!("at {s:.4} s"))
            );
        }
        t
    };
    print_stdout(&text)
}

/// Arguments of `touchdown can-traffic`.
#[derive(Debug, Args)]
pub struct CanTrafficArgs {
    /// The SocketCAN interface.
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// Frames to send.
    #[arg(long, default_value_t = 10_000)]
    pub frames: u64,
    /// Seed of the generator (the same seed sends the same frames).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames per burst; a 1 ms pause follows each.
    #[arg(long, default_value_t = 64)]
    pub burst: u64,
    /// Print the counts as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The SocketCAN interface `--can` names, if it exists and is a CAN interface: exit 2 at
/// start otherwise.
pub(crate) fn can_interface(name: &str) -> Result<SocketCan, CliError> {
    SocketCan::checked(name).map_err(|e| CliError::Usage {
        option: "--can",
        reason: e.to_string(),
    })
}

/// Runs `touchdown can-traffic`.
pub fn run_can_traffic(args: &CanTrafficArgs) -> Result<(), CliError> {
    let protocol = protocol()?;
    let transport = can_interface(&args.can)?;
    let burst = args.burst.max(1);
    let counts = runtime()?.block_on(async {
        let link = transport
            .open()
            .map_err(|e| CliError::Failed(e.to_string()))?;
        let mut rng = SplitMix64::new(args.seed);
        let ids: Vec<u16> = protocol
            .messages()
            .iter()
            .filter(|m| !m.layout.extended)
            .filter_map(|m| u16::try_from(m.layout.id).ok())
            .collect();
        let mut counts = TrafficCounts::default();
        for i in 0..args.frames {
            let frame = malformed(&protocol, &ids, &mut rng, &mut counts);
            if link.send(&frame).await.is_err() {
                counts.send_errors += 1;
            }
            if (i + 1) % burst == 0 {
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        }
        Ok::<_, CliError>(counts)
    })?;
    let text = if args.json {
        serde_json::to_string(&counts).unwrap_or_default() + "\n"
    } else {
        format!(
            "can-traffic on {}: {} malformed frames ({} unknown standard ids, {} extended ids, {} wrong lengths, {} remote, {} out of range), {} send errors\n",
            args.can,
            counts.sent(),
            counts.unknown_standard_id,
            counts.extended_id,
            counts.wrong_length,
            counts.remote,
            counts.out_of_range,
            counts.send_errors
        )
    };
    print_stdout(&text)
}

/// Arguments of `touchdown bench-can`.
#[derive(Debug, Args)]
pub struct BenchCanArgs {
    /// The SocketCAN interface.
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// Length of the measurement.
    #[arg(long, value_name = "T", default_value_t = 5.0)]
    pub seconds: f64,
    /// Frames per second each way.
    #[arg(long, default_value_t = 20_000.0)]
    pub frames_per_s: f64,
    /// The MCAP log of the bridge's frames.
    #[arg(long, value_name = "FILE", default_value = "bench-can.mcap")]
    pub out: PathBuf,
    /// Measure the bridge without its log (the logger thread competes for the CPUs).
    #[arg(long)]
    pub no_log: bool,
}

/// The figures of `bench-can`.
#[derive(Debug, Clone, Serialize)]
struct BenchFigures {
    seconds: f64,
    bridge_tx_frames_per_s: f64,
    bridge_rx_frames_per_s: f64,
    frames_lost_to_bridge: u64,
    frames_lost_to_peer: u64,
    bridge: BridgeReport,
    peer: FrameCounters,
    log_messages: u64,
}

/// Runs `touchdown bench-can`: the bridge on the interface, fed by a synthetic solver at the
/// rate that makes `--frames-per-s` feedback frames, against a peer on a second socket that
/// floods controller heartbeats at the same rate and counts the feedback.
pub fn run_bench_can(args: &BenchCanArgs) -> Result<(), CliError> {
    let seconds = positive("--seconds", args.seconds)?;
    let rate = positive("--frames-per-s", args.frames_per_s)?;
    super::check_output("--out", &args.out)?;
    let transport = can_interface(&args.can)?;
    let protocol = protocol()?;
    let meta = RunMeta {
        config_toml: String::new(),
        scenario_toml: String::new(),
        attachments: Vec::new(),
        rate_hz: rate,
        virtual_time: false,
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        can_bus: Some(args.can.clone()),
    };
    let (log_tx, log_rx) = crossbeam_channel::bounded(1 << 18);
    let logger = if args.no_log {
        drop(log_rx);
        None
    } else {
        Some(spawn_logger(log_rx, RunLog::create(&args.out, &meta)?)?)
    };
    let log_tx = logger.is_some().then_some(log_tx);
    // Four feedback frames per sample (positions A and B, power, touchdown) plus the slow ones.
    let samples_per_s = rate / 4.0;
    let (feedback_tx, feedback_rx) = crossbeam_channel::bounded::<StateSample>(1 << 16);
    let (commands_tx, _commands_rx) = crossbeam_channel::bounded(1 << 16);
    let channels = BridgeChannels {
        feedback: feedback_rx,
        commands: commands_tx,
        log: log_tx,
        overruns: Arc::new(AtomicU64::new(0)),
        fatigue: None,
    };
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let peer_sent = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let peer_sent_solver = Arc::clone(&peer_sent);
    let solver = std::thread::spawn(move || {
        // Both sockets open first (frames sent to a socket not yet open are not lost, just
        // never heard, which would count as lost here).
        std::thread::sleep(bench_peer::OPEN_WAIT);
        let started = Instant::now();
        let total = (samples_per_s * seconds).round() as u64;
        let mut sample = StateSample {
            flags: flags::POWERED
                | flags::POWER_GOOD
                | flags::AMPLIFIERS_ENABLED
                | flags::LEVITATION_ENABLED,
            spin_speed_rad_s: 2094.4,
            bus_voltage_v: 320.0,
            ..StateSample::default()
        };
        for k in 0..total {
            let due = Duration::from_secs_f64(k as f64 / samples_per_s);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
            sample.step = k + 1;
            sample.sim_time_s = (k + 1) as f64 / samples_per_s;
            let _ = feedback_tx.send(sample);
        }
        // The bridge ends with this queue: not before the peer has sent all it sends.
        while !peer_sent_solver.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    let settings = BridgeSettings {
        heartbeat_timeout_s: seconds + 1.0,
        ..BridgeSettings::default()
    };
    let peer = {
        let done = Arc::clone(&done);
        let peer_sent = Arc::clone(&peer_sent);
        let iface = args.can.clone();
        let protocol = protocol.clone();
        std::thread::spawn(move || {
            let r = bench_peer::flood(&iface, &protocol, rate, seconds, &done, &peer_sent);
            // Never leave the solver waiting, even when the peer failed.
            peer_sent.store(true, std::sync::atomic::Ordering::Relaxed);
            r
        })
    };
    let started = Instant::now();
    let bridge = runtime()?.block_on(run_bridge(&transport, &protocol, &settings, &channels));
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let peer = peer
        .join()
        .map_err(|_| CliError::Failed("the peer thread panicked".into()))?
        .map_err(|e| CliError::Failed(format!("the bench peer on {}: {e}", args.can)))?;
    let wall_s = started.elapsed().as_secs_f64();
    let _ = solver.join();
    drop(channels);
    let log_messages = match logger {
        Some(h) => {
            let logged = h
                .join()
                .map_err(|_| CliError::Failed("the logger thread panicked".into()))?;
            logged.log.finish(&serde_json::Value::Null)?.messages
        }
        None => 0,
    };
    let figures = BenchFigures {
        seconds: wall_s,
        bridge_tx_frames_per_s: peer.counters.rx_frames as f64 / peer.rx_window_s,
        bridge_rx_frames_per_s: peer.counters.tx_frames as f64 / peer.tx_window_s,
        frames_lost_to_bridge: peer
            .counters
            .tx_frames
            .saturating_sub(bridge.frames.rx_frames)
            + bridge.frames.frames_lost_by_counters,
        frames_lost_to_peer: bridge
            .frames
            .tx_frames
            .saturating_sub(peer.counters.rx_frames)
            + peer.counters.frames_lost_by_counters,
        bridge,
        peer: peer.counters,
        log_messages,
    };
    print_stdout(&(serde_json::to_string(&figures).unwrap_or_default() + "\n"))?;
    if figures.frames_lost_to_bridge + figures.frames_lost_to_peer > 0 {
        return Err(CliError::Failed(format!(
            "frames lost: {} to the bridge, {} to the peer",
            figures.frames_lost_to_bridge, figures.frames_lost_to_peer
        )));
    }
    Ok(())
}
