//! `touchdown emulate`: the machine in real time (or virtual time), its state on shared memory,
//! every run logged to MCAP.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;

use super::drop::positive_duration;
use super::{CliError, check_output, print_stdout};
use crate::config::overrides::Override;
use crate::config::{ConfigError, MachineConfig, Source};
use crate::emulator::verdict::Status;
use crate::log::run_log::RunMeta;
use crate::rig::controller::Fault;
use crate::runtime::run::{CanBus, RunError, RunOptions, RunReport, run_with_live};
use crate::scenario::Scenario;

/// Arguments of `touchdown emulate`.
#[derive(Debug, Args)]
pub struct EmulateArgs {
    /// Machine configuration (TOML); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Scenario (TOML timeline); default: power lost at 0.2 s, 1 s in all.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Length of the run, overriding the scenario's.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Run the scenario's timeline N times back to back (drop cycles for a soak).
    #[arg(long, value_name = "N")]
    pub cycles: Option<u32>,
    /// Solver rate, overriding rt.rate_hz.
    #[arg(long, value_name = "R")]
    pub rate_hz: Option<f64>,
    /// Log the state every N solver steps, overriding rt.log_every_steps (1: every step).
    #[arg(long, value_name = "N")]
    pub log_every_steps: Option<u32>,
    /// Run the same loop on the virtual clock, as fast as the CPU allows.
    #[arg(long)]
    pub virtual_time: bool,
    /// The MCAP log of the run.
    #[arg(long, value_name = "RUN.mcap", default_value = "emulate.mcap")]
    pub out: PathBuf,
    /// Do not publish the state over shared memory.
    #[arg(long)]
    pub no_publish: bool,
    /// Leave the solver in the default scheduler, unlocked and without spinning (for machines
    /// where a SCHED_FIFO thread would starve the rest, such as a one-CPU VM).
    #[arg(long)]
    pub no_realtime: bool,
    /// One JSON object on stdout instead of the report.
    #[arg(long)]
    pub json: bool,
    /// Write the scenario's verdict as JUnit XML.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// The controller under test is on this SocketCAN interface (e.g. vcan0), not in-process.
    #[arg(long, value_name = "IFACE")]
    pub can: Option<String>,
    /// The in-process controller: the reference supervisor on the loopback bus (the default in
    /// real time), or none (the default with --virtual-time).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerChoice>,
    /// Make the in-process reference controller misbehave: no-shutdown,
    /// late-shutdown[:MS] (default 20 ms), stopped-heartbeat[:S] (default 0.1 s).
    #[arg(long, value_name = "FAULT", default_value = "none", value_parser = parse_fault)]
    pub fault: FaultArg,
    /// The protocol on the bus: the controller's own DBC and signal map.
    #[command(flatten)]
    pub protocol: super::can_check::ProtocolArgs,
    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (host:port, port 0 for a
    /// free one) [default ADDR: 127.0.0.1:8765]. Open it in Foxglove with the layout
    /// configs/foxglove/touchdown.json.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
    pub live: Option<String>,
    #[command(flatten)]
    pub live_options: LiveArgs,
}

/// Options of the live view (`--live`), shared by `emulate` and `replay`.
#[derive(Debug, Clone, Args)]
pub struct LiveArgs {
    /// Rate of the live view's state channels (rotor, contacts, damper, thermal, timing, CAN);
    /// events and commands all go.
    #[arg(long, value_name = "R", default_value_t = 1000.0)]
    pub live_rate_hz: f64,
    /// Rate of the live view's 3-D scenes.
    #[arg(long, value_name = "R", default_value_t = 30.0)]
    pub live_scene_hz: f64,
    /// Wait up to S for a client to subscribe before the run (or the replay) starts.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub live_wait_s: f64,
    /// Messages each client's outbox holds; past it the oldest are dropped.
    #[arg(long, value_name = "N", default_value_t = 4096)]
    pub live_backlog: usize,
}

impl LiveArgs {
    /// The view's options at `addr`.
    pub fn options(&self, addr: &str) -> Result<crate::live::LiveOptions, CliError> {
        if !(self.live_wait_s.is_finite() && self.live_wait_s >= 0.0) {
            return Err(CliError::Usage {
                option: "--live-wait-s",
                reason: format!(
                    "{} is not a non-negative number of seconds",
                    self.live_wait_s
                ),
            });
        }
        Ok(crate::live::LiveOptions {
            addr: addr.to_string(),
            state_rate_hz: self.live_rate_hz,
            scene_rate_hz: self.live_scene_hz,
            backlog: self.live_backlog,
            ..Default::default()
        })
    }
}

/// How long `emulate --live` keeps serving after the run, so clients get its last messages.
const LIVE_LINGER: std::time::Duration = std::time::Duration::from_millis(500);

/// Which controller `emulate` runs in-process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerChoice {
    /// The reference supervisor of rig/ on the in-process bus.
    Reference,
    /// No controller: no bus.
    None,
}

/// A `--fault` value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultArg(pub Fault);

/// Parses `--fault`.
pub fn parse_fault(text: &str) -> Result<FaultArg, String> {
    let (name, value) = match text.split_once(':') {
        Some((n, v)) => (n, Some(v)),
        None => (text, None),
    };
    let number = |default: f64| -> Result<f64, String> {
        match value {
            None => Ok(default),
            Some(v) => v
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("{v:?} is not a non-negative number")),
        }
    };
    let fault = match name {
        "none" => Fault::None,
        "no-shutdown" => Fault::NoShutdown,
        "late-shutdown" => Fault::LateShutdown {
            delay_ms: number(20.0)?,
        },
        "stopped-heartbeat" => Fault::StoppedHeartbeat {
            after_s: number(0.1)?,
        },
        other => {
            return Err(format!(
                "unknown fault {other:?}: none, no-shutdown, late-shutdown[:MS], stopped-heartbeat[:S]"
            ));
        }
    };
    if value.is_some() && matches!(fault, Fault::None | Fault::NoShutdown) {
        return Err(format!("{name} takes no value"));
    }
    Ok(FaultArg(fault))
}

fn read_attachment(path: &std::path::Path) -> Result<(String, Vec<u8>), CliError> {
    let bytes = std::fs::read(path).map_err(|cause| {
        CliError::Config(ConfigError::Read {
            source_name: Source::File(path.to_path_buf()),
            cause,
        })
    })?;
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    Ok((name, bytes))
}

/// Runs `touchdown emulate`.
pub fn run_emulate(args: &EmulateArgs) -> Result<(), CliError> {
    check_output("--out", &args.out)?;
    if let Some(path) = &args.junit {
        check_output("--junit", path)?;
    }
    let base = MachineConfig::load_or_paper(args.config.as_deref())?;
    let mut overrides = Vec::new();
    if let Some(r) = args.rate_hz {
        overrides.push(Override::new("--rate-hz", "rt.rate_hz", &r)?);
    }
    if let Some(n) = args.log_every_steps {
        overrides.push(Override::new(
            "--log-every-steps",
            "rt.log_every_steps",
            &n,
        )?);
    }
    let mut config = if overrides.is_empty() {
        base
    } else {
        base.overridden(&overrides)?
    };
    // Leaving the real-time class, locking and spinning out is valid in any configuration.
    if args.no_realtime {
        config.rt.fifo_priority = None;
        config.rt.lock_memory = false;
        config.rt.spin_wait_us = 0.0;
    }
    let mut scenario = Scenario::load_or_default(args.scenario.as_deref())?;
    if let Some(t) = args.duration_s {
        scenario.duration_s = positive_duration(t)?;
    }
    if let Some(n) = args.cycles {
        if n == 0 {
            return Err(CliError::Usage {
                option: "--cycles",
                reason: "must be at least 1".into(),
            });
        }
        scenario = scenario.repeated(n);
    }
    let mut attachments = Vec::new();
    for path in [&args.config, &args.scenario].into_iter().flatten() {
        attachments.push(read_attachment(path)?);
    }
    if args.config.is_none() {
        attachments.push((
            "paper.toml".into(),
            crate::config::PAPER_TOML.as_bytes().to_vec(),
        ));
    }
    if args.scenario.is_none() {
        attachments.push((
            "power-loss.toml".into(),
            crate::scenario::POWER_LOSS_TOML.as_bytes().to_vec(),
        ));
    }
    let can = match (&args.can, args.controller, args.virtual_time) {
        (Some(_), Some(ControllerChoice::Reference), _) => {
            return Err(CliError::Usage {
                option: "--controller",
                reason: "with --can the controller is on the interface: leave out --controller"
                    .into(),
            });
        }
        (Some(_), _, true) | (None, Some(ControllerChoice::Reference), true) => {
            return Err(CliError::Usage {
                option: "--virtual-time",
                reason: "a controller on a CAN bus runs in real time: leave out --virtual-time"
                    .into(),
            });
        }
        (Some(iface), _, false) => {
            super::can::can_interface(iface)?;
            Some(CanBus::Interface(iface.clone()))
        }
        (None, Some(ControllerChoice::Reference) | None, false) => Some(CanBus::Loopback {
            controller: Some(args.fault.0),
        }),
        (None, Some(ControllerChoice::None), _) | (None, None, true) => None,
    };
    if args.fault.0 != Fault::None && !matches!(can, Some(CanBus::Loopback { .. })) {
        return Err(CliError::Usage {
            option: "--fault",
            reason: "only the in-process reference controller takes a fault".into(),
        });
    }
    if can.is_none() && args.protocol.dbc.is_some() {
        return Err(CliError::Usage {
            option: "--dbc",
            reason: "this run has no CAN bus (--virtual-time without a controller)".into(),
        });
    }
    let (protocol, protocol_files) = args
        .protocol
        .load(args.config.as_deref(), config.can.as_ref())?;
    attachments.extend(protocol_files);
    // The scenario's faults on the bus name messages of this protocol.
    crate::runtime::bus_faults::BusFaults::new(&scenario.bus_faults, &protocol).map_err(|e| {
        CliError::Usage {
            option: "--scenario",
            reason: e.to_string(),
        }
    })?;
    let resolved = toml::to_string(&config).unwrap_or_default();
    let scenario_toml = toml::to_string(&scenario).unwrap_or_default();
    let options = RunOptions {
        virtual_time: args.virtual_time,
        log_path: args.out.clone(),
        meta: RunMeta {
            config_toml: resolved,
            scenario_toml,
            attachments,
            rate_hz: config.rt.rate_hz,
            virtual_time: args.virtual_time,
            command_line: std::env::args().collect::<Vec<_>>().join(" "),
            can_bus: can.as_ref().map(CanBus::name),
        },
        publish: !args.no_publish,
        can,
        protocol,
    };
    let live = match &args.live {
        Some(addr) => {
            let server = crate::live::LiveServer::start(
                &args.live_options.options(addr)?,
                &crate::live::run_log_channels(),
                None,
            )?;
            eprintln!(
                "touchdown: live view on {}: in Foxglove, Open connection > Foxglove WebSocket; layout configs/foxglove/touchdown.json",
                server.url()
            );
            let wait = args.live_options.live_wait_s;
            if wait > 0.0
                && !server.wait_for_subscriber(
                    std::time::Duration::from_secs_f64(wait),
                    std::time::Duration::from_millis(200),
                )
            {
                eprintln!("touchdown: no live client subscribed within {wait} s: running anyway");
            }
            Some(server)
        }
        None => None,
    };
    let (mut report, fault) = match run_with_live(&config, &scenario, &options, live.as_ref()) {
        Ok(r) => (r, None),
        // A fault after the start still has its report: printed, then the fault is the error.
        Err(RunError::Stopped { cause, report }) => (*report, Some(cause.to_string())),
        Err(RunError::Log(e)) => return Err(CliError::Log(e)),
        Err(other) => return Err(CliError::Failed(other.to_string())),
    };
    if let Some(mut server) = live {
        if let Some(v) = report
            .verdict
            .as_ref()
            .and_then(|v| serde_json::to_value(v).ok())
        {
            server.publish_verdict(&v, report.sim_time_s);
        }
        report.live = Some(server.finish(LIVE_LINGER));
    }
    for w in &report.realtime_warnings {
        eprintln!("touchdown: warning: {w}");
    }
    if let Some(e) = &report.shm.error {
        eprintln!("touchdown: warning: shared memory: {e}");
    }
    if args.json {
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        print_stdout(&s)?;
    } else {
        print_stdout(&text_report(&config, &report))?;
    }
    if let (Some(path), Some(v)) = (&args.junit, &report.verdict) {
        std::fs::write(path, v.junit_xml()).map_err(|cause| CliError::Write {
            path: path.clone(),
            cause,
        })?;
    }
    if let Some(e) = fault {
        return Err(CliError::Failed(e));
    }
    if let Some(e) = report.log.error {
        return Err(CliError::Failed(format!(
            "the log {} is incomplete: {e}",
            report.log.path
        )));
    }
    if let (Some(name), Some(signal)) = (&report.interrupted_by, report.interrupted_signal) {
        return Err(CliError::Interrupted {
            name: name.clone(),
            signal,
        });
    }
    let Some(v) = &report.verdict else {
        return Ok(());
    };
    match v.status {
        Status::Pass => Ok(()),
        Status::Fail => Err(CliError::Failed(format!(
            "scenario \"{}\" failed: {}",
            v.scenario,
            v.checks
                .iter()
                .filter(|c| c.exercised && !c.pass && c.untrusted.is_none())
                .map(|c| format!("{} (expected {}; got {})", c.name, c.expected, c.actual))
                .collect::<Vec<_>>()
                .join("; ")
        ))),
        Status::Inconclusive => Err(CliError::Inconclusive(format!(
            "scenario \"{}\" is inconclusive: {}",
            v.scenario,
            v.inconclusive.join("; ")
        ))),
    }
}

fn text_report(config: &MachineConfig, r: &RunReport) -> String {
    let mut t = String::new();
    let t_ = &r.timing;
    let _ = writeln!(
        t,
        "emulated {} ({}): {:.3} s simulated in {:.3} s wall ({:.1}x real time){}",
        config.name,
        r.scenario,
        r.sim_time_s,
        t_.wall_s,
        t_.real_time_factor,
        r.interrupted_by
            .as_ref()
            .map_or(String::new(), |s| format!(", stopped by {s}"))
    );
    let _ = writeln!(
        t,
        "timing: {} steps of {:.1} us; lateness p50 {:.0} / p99 {:.0} / p99.9 {:.0} / max {:.0} us; compute p50 {:.1} / max {:.1} us; {} overruns",
        t_.steps,
        t_.period_us,
        t_.lateness_us_p50,
        t_.lateness_us_p99,
        t_.lateness_us_p999,
        t_.lateness_us_max,
        t_.compute_us_p50,
        t_.compute_us_max,
        t_.overruns
    );
    let lost = &r.real_time;
    if lost.steps > 0 {
        let _ = writeln!(
            t,
            "real time: {} of {} steps after {:.3} s overran ({:.1} %); {} stretch(es) of steps woken over {:.2} ms late{}",
            lost.overruns,
            lost.steps,
            lost.startup_allowance_s,
            100.0 * lost.overrun_fraction(),
            lost.spans.len(),
            lost.max_lateness_us / 1e3,
            lost.spans
                .iter()
                .max_by(|a, b| a.max_lateness_us.total_cmp(&b.max_lateness_us))
                .map_or(String::new(), |s| format!(
                    ", the worst {:.2} ms at {:.4} s",
                    s.max_lateness_us / 1e3,
                    s.from_s
                ))
        );
    }
    let d = &r.drop;
    let _ = writeln!(
        t,
        "drop: power lost at {}, touchdown at {}, peak contact force {:.0} N, max penetration {:.1} um, backward whirl {}, ball temperature rise {:.2} C, final speed {:.0} rpm",
        d.power_loss_s
            .map_or("never".into(), |v| format!("{v:.4} s")),
        d.touchdown_time_s
            .map_or("none".into(), |v| format!("{v:.4} s")),
        d.max_contact_force_n,
        d.max_penetration_um,
        if d.backward_whirl { "yes" } else { "no" },
        d.max_ball_temp_rise_c,
        d.final_spin_speed_rpm
    );
    let f = &r.fatigue;
    let _ = writeln!(
        t,
        "inner-race fatigue: {} touchdown(s), run damage {:.3e}{}{}",
        f.touchdowns.len(),
        f.total_damage,
        f.touchdowns
            .last()
            .and_then(|l| l.drops_to_failure)
            .map_or(String::new(), |n| format!(
                ", {n:.0} drops to failure like the last"
            )),
        if f.steps_lost > 0 {
            format!(" ({} steps not counted)", f.steps_lost)
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        t,
        "log: {} ({} messages, {} dropped, {} bytes)",
        r.log.path, r.log.messages, r.log.dropped, r.log.bytes
    );
    if let Some(c) = &r.can {
        let f = &c.frames;
        let _ = writeln!(
            t,
            "can ({}): {} frames sent, {} received ({} bad, {} counter jumps), {} commands; controller heartbeat: {} received, longest gap {}, {} timeouts; link opened {} time(s), {} failure(s)",
            c.bus,
            f.tx_frames,
            f.rx_frames,
            f.bad.total(),
            f.counter_jumps,
            c.commands,
            c.heartbeat.received,
            c.heartbeat
                .max_gap_ms
                .map_or("none".into(), |g| format!("{g:.1} ms")),
            c.heartbeat.timeouts,
            c.link.opened,
            c.link.failures
        );
        for (name, rx) in &c.rx_timeouts {
            let _ = writeln!(
                t,
                "  {name}: receive timeout {} ms, {} timeout(s), longest silence {}",
                rx.timeout_ms,
                rx.timeouts,
                rx.max_gap_ms
                    .map_or("none".into(), |g| format!("{g:.1} ms"))
            );
        }
        let b = &c.bus_faults;
        if *b != Default::default() {
            let _ = writeln!(
                t,
                "  bus faults: {} dropped, {} delayed, {} duplicated, {} corrupted, {} with a frozen counter, {} not sent while bus-off; {} bad checksum(s) received",
                b.dropped,
                b.delayed,
                b.duplicated,
                b.corrupted,
                b.frozen,
                b.bus_off,
                f.bad.checksum
            );
        }
    }
    if let Some(c) = &r.controller {
        let _ = writeln!(
            t,
            "reference controller: {} drop(s) counted, state {:?}, {} frames sent, {} received",
            c.drops.len(),
            c.state,
            c.frames.tx_frames,
            c.frames.rx_frames
        );
    }
    if let Some(v) = &r.verdict {
        let _ = writeln!(t, "verdict: {} ({})", v.status.label(), v.scenario);
        for why in &v.inconclusive {
            let _ = writeln!(t, "  {why}");
        }
        if !v.skipped.is_empty() {
            let _ = writeln!(
                t,
                "  skipped (no controller in this run): {}",
                v.skipped.join(", ")
            );
        }
        for c in &v.checks {
            let _ = writeln!(
                t,
                "  {} {}: expected {}; got {}",
                match (c.exercised, c.untrusted.is_some(), c.pass) {
                    (false, _, _) => "n/a ",
                    (true, true, _) => "??  ",
                    (true, false, true) => "ok  ",
                    (true, false, false) => "FAIL",
                },
                c.name,
                c.expected,
                c.actual
            );
        }
    }
    if let Some(s) = &r.shm.service {
        let _ = writeln!(
            t,
            "shared memory: {s} ({} samples published, {} dropped)",
            r.shm.published, r.shm.dropped
        );
    }
    if let Some(l) = &r.live {
        let _ = writeln!(t, "{}", live_text(l));
    }
    t
}

/// One line on the live view.
pub fn live_text(l: &crate::live::LiveReport) -> String {
    format!(
        "live view: {}: {} client(s), {} subscription(s); {} of {} messages published ({} decimated), {} scene updates; {} full-outbox report(s) (outbox {} messages)",
        l.url,
        l.clients,
        l.subscriptions,
        l.published,
        l.offered,
        l.decimated,
        l.scenes,
        l.outbox_full_reports,
        l.backlog
    )
}
