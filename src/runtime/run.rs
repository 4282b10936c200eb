//! A whole emulator run: the solver thread on the fixed-step loop, the publisher thread that
//! puts the state on shared memory, and the logger thread that writes the MCAP file, wired with
//! bounded queues that the solver never waits on.
//!
//! The solver thread owns the [`Emulator`] and does no I/O: each step it takes commands
//! (`try_recv`), steps the model, and `try_send`s records; a full queue is counted. The iceoryx2
//! port lives on its own thread because iceoryx2 0.10 allocates once per sample sent, which the
//! solver's step must not do. With a CAN bus, a fourth thread runs the bridge (and, on the
//! in-process bus, the reference controller) on a tokio runtime: it gets state samples at the
//! feedback rate through a bounded queue and hands commands back through another.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError, TrySendError, bounded};
use serde::Serialize;

use super::fatigue::{FatigueOutputs, FatigueReport, FatigueUpdate, count_fatigue};
use crate::can::transport::{Loopback, SocketCan};
use crate::can::wire::Wire;
use crate::config::{MachineConfig, RealTimeBudget, SlowStepHook};
use crate::emulator::record::{
    CommandRecord, Event, EventKind, LogRecord, StateSample, ThermalSample, flags,
};
use crate::emulator::verdict::Verdict;
use crate::emulator::{Command, DropReport, Emulator, EmulatorError, FatigueStep, Outbox};
use crate::live::LiveServer;
use crate::live::scene::SceneGeometry;
use crate::log::LogError;
use crate::log::run_log::{LoggerReport, POLL_INTERVAL, RunLog, RunMeta, spawn_logger};
use crate::rig::controller::{Fault, Periods, Supervisor};
use crate::rig::run::{ControllerReport, run_controller};
use crate::rt::clock::{Clock, JumpingClock, MonotonicClock, VirtualClock};
use crate::rt::fixed_step::{FixedStepLoop, LoopError, StepInfo, StepOutcome};
use crate::rt::signal::StopFlag;
use crate::rt::thread::{RealtimeRequest, apply as apply_realtime, run_in_background};
use crate::rt::timing::{Histogram, LostTime, StepTiming};
use crate::runtime::bridge::{BridgeChannels, BridgeReport, BridgeSettings, run_bridge};
use crate::runtime::bus_faults::{BusFaultError, BusFaults};
use crate::runtime::shm::{ShmError, StatePublisher};
use crate::scenario::{Expectations, Scenario};
use crate::sim::reduced_fatigue::{ReducedFatigue, ReducedFatigueError};

/// Capacity of the queue to the publisher thread, in samples.
const PUBLISH_QUEUE: usize = 4096;
/// Capacity of the queue to the CAN bridge, in samples (4 s of 1 kHz feedback).
const FEEDBACK_QUEUE: usize = 4096;
/// Capacity of the command queue from the CAN bridge.
const COMMAND_QUEUE: usize = 1024;
/// Steps the fatigue count may fall behind the solver (0.4 s at 10 kHz).
const FATIGUE_QUEUE: usize = 4096;
/// Damage updates the bridge may fall behind.
const FATIGUE_UPDATE_QUEUE: usize = 64;

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The model could not be built or failed while running (the log is finalized first).
    #[error("emulator: {0}")]
    Model(#[from] EmulatorError),
    /// The inner-race fatigue count could not be set up.
    #[error("emulator: inner-race fatigue count: {0}")]
    Fatigue(#[from] ReducedFatigueError),
    /// The log could not be created, written or closed.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The loop aborted (abort-after-N overrun policy).
    #[error("solver loop: {0}")]
    Loop(#[from] LoopError),
    /// Signals could not be hooked, or a thread could not start.
    #[error("{what}: {cause}")]
    Os {
        /// What failed.
        what: &'static str,
        /// The OS error.
        cause: std::io::Error,
    },
    /// A thread panicked (a bug).
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    /// A fault on the bus of the scenario names no message of the protocol, or one it cannot
    /// act on.
    #[error(transparent)]
    BusFault(#[from] BusFaultError),
    /// The run started and stopped on a fault (`cause`: a [`RunError::Model`] or
    /// [`RunError::Loop`]): the fault went to the log and the bus, the log is finalized, and
    /// `report` covers the run up to the fault.
    #[error("{cause}")]
    Stopped {
        /// The fault.
        cause: Box<RunError>,
        /// The run up to it.
        report: Box<RunReport>,
    },
}

/// The CAN bus of a run.
#[derive(Debug, Clone, PartialEq)]
pub enum CanBus {
    /// The in-process loopback bus, with the reference controller on it when given.
    Loopback {
        /// The reference controller's misbehaviour, or `None` for no controller.
        controller: Option<Fault>,
    },
    /// A SocketCAN interface (the controller is elsewhere on it).
    Interface(String),
}

impl CanBus {
    /// The bus's name in logs and reports.
    pub fn name(&self) -> String {
        match self {
            CanBus::Loopback { .. } => "loopback".to_string(),
            CanBus::Interface(name) => name.clone(),
        }
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The virtual clock (as fast as possible) instead of the wall clock.
    pub virtual_time: bool,
    /// The MCAP file.
    pub log_path: PathBuf,
    /// What the log records about the run.
    pub meta: RunMeta,
    /// Publish the state over iceoryx2.
    pub publish: bool,
    /// The CAN bus to the controller, if any.
    pub can: Option<CanBus>,
    /// The protocol on it: the built-in one, or a user's DBC and signal map.
    pub protocol: Wire,
}

/// Timing figures of a run, in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TimingFigures {
    /// Nominal period.
    pub period_us: f64,
    /// Wake-up lateness.
    pub lateness_us_p50: f64,
    /// 99th percentile.
    pub lateness_us_p99: f64,
    /// 99.9th percentile.
    pub lateness_us_p999: f64,
    /// Largest.
    pub lateness_us_max: f64,
    /// Compute time of a step (wall clock, also in virtual time).
    pub compute_us_p50: f64,
    /// 99th percentile.
    pub compute_us_p99: f64,
    /// Largest.
    pub compute_us_max: f64,
    /// Measured period, median.
    pub measured_period_us_p50: f64,
    /// Steps that ended after the next deadline.
    pub overruns: u64,
    /// Ticks the skip policy dropped.
    pub skipped_ticks: u64,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the loop.
    pub wall_s: f64,
    /// Simulated time over wall time.
    pub real_time_factor: f64,
}

/// Log figures of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LogFigures {
    /// The file.
    pub path: String,
    /// Messages written.
    pub messages: u64,
    /// Records lost to a full queue.
    pub dropped: u64,
    /// Records the logger received but did not write because of its error.
    pub records_lost: u64,
    /// File size.
    pub bytes: u64,
    /// The logger's error, if it stopped writing (e.g. a full disk), with the records it lost.
    pub error: Option<String>,
}

/// Shared-memory figures of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ShmFigures {
    /// The service, when publishing.
    pub service: Option<String>,
    /// Samples published.
    pub published: u64,
    /// Samples lost to a full queue to the publisher thread.
    pub dropped: u64,
    /// Stale resources of dead emulators cleaned at start.
    pub stale_nodes_cleaned: usize,
    /// Why publishing was off or stopped, if it was.
    pub error: Option<String>,
}

/// The report of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time reached.
    pub sim_time_s: f64,
    /// Whether a signal (SIGINT/SIGTERM) ended it early.
    pub interrupted_by: Option<String>,
    /// That signal's number.
    #[serde(skip)]
    pub interrupted_signal: Option<i32>,
    /// Real-time set-up warnings (the run continued without what they name).
    pub realtime_warnings: Vec<String>,
    /// Loop timing.
    pub timing: TimingFigures,
    /// Where the run lost real time, and its budget's figures.
    pub real_time: LostTime,
    /// The log.
    pub log: LogFigures,
    /// Shared memory.
    pub shm: ShmFigures,
    /// The drop.
    pub drop: DropReport,
    /// The CAN bridge, when there was a bus.
    pub can: Option<BridgeReport>,
    /// The in-process reference controller, when there was one.
    pub controller: Option<ControllerReport>,
    /// The scenario's verdict, when it has expectations.
    pub verdict: Option<Verdict>,
    /// Inner-race fatigue of each touchdown (eq. 52-58).
    pub fatigue: FatigueReport,
    /// The model's error, if it stopped the run.
    pub error: Option<String>,
    /// The live view, when the run was served on one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<crate::live::LiveReport>,
}

/// Fills a new queue to capacity and empties it, so that every slot's pages are mapped before
/// the run: otherwise the first lap through the ring maps them as it goes, a page fault in the
/// solver now and then and resident memory that grows until the queue has gone round once
/// (which takes several drop cycles at the emulated guest's speed).
fn prefault<T: Copy>(tx: &Sender<T>, rx: &Receiver<T>, filler: T) {
    while tx.try_send(filler).is_ok() {}
    while rx.try_recv().is_ok() {}
}

/// The solver's side of the log queue.
struct QueueOutbox {
    tx: Sender<LogRecord>,
    dropped: u64,
}

impl QueueOutbox {
    fn send(&mut self, record: LogRecord) {
        match self.tx.try_send(record) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => self.dropped += 1,
        }
    }
}

impl Outbox for QueueOutbox {
    fn event(&mut self, event: Event) {
        self.send(LogRecord::Event(event));
    }

    fn thermal(&mut self, sample: &ThermalSample) {
        self.send(LogRecord::Thermal(*sample));
    }
}

/// What the solver thread hands back.
struct SolverEnd {
    emulator: Emulator,
    timing: TimingFigures,
    log_dropped: u64,
    publish_dropped: u64,
    feedback_dropped: u64,
    fatigue_dropped: u64,
    error: Option<EmulatorError>,
    loop_error: Option<LoopError>,
    interrupted_by: Option<i32>,
    realtime_warnings: Vec<String>,
    lost_time: LostTime,
}

/// Runs `scenario` on `config`, with the controller on the CAN bus of `options` if any,
/// logging to the file of `options`. The log is finalized whatever ends the run: its end, a
/// signal, a model error.
pub fn run(
    config: &MachineConfig,
    scenario: &Scenario,
    options: &RunOptions,
) -> Result<RunReport, RunError> {
    run_with_live(config, scenario, options, None)
}

/// [`run`], with every message the log writes also served on `live` (from the logger's
/// thread: the solver never waits for the view).
pub fn run_with_live(
    config: &MachineConfig,
    scenario: &Scenario,
    options: &RunOptions,
    live: Option<&LiveServer>,
) -> Result<RunReport, RunError> {
    crate::rt::thread::fix_malloc_thresholds();
    crate::rt::thread::disable_transparent_huge_pages();
    let bus_faults = BusFaults::new(&scenario.bus_faults, &options.protocol)?;
    let (commands_tx, commands) = bounded::<Command>(COMMAND_QUEUE);
    let emulator = Emulator::new(config, scenario)?;
    let stop = StopFlag::register().map_err(|cause| RunError::Os {
        what: "installing the SIGINT/SIGTERM handlers",
        cause,
    })?;
    let mut log = RunLog::create(&options.log_path, &options.meta)?;
    if let Some(server) = live {
        log.set_tap(Box::new(server.feed(SceneGeometry::of(config))));
    }
    let (log_tx, log_rx) = bounded(config.rt.log_queue_capacity);
    prefault(&log_tx, &log_rx, LogRecord::State(StateSample::default()));
    let logger = spawn_logger(log_rx, log)?;
    // Without publishing there is no queue: nothing is sent, so nothing is dropped.
    let (pub_tx, publisher) = if options.publish {
        let (tx, rx) = bounded::<StateSample>(PUBLISH_QUEUE);
        prefault(&tx, &rx, StateSample::default());
        (
            Some(tx),
            Some(spawn_publisher(config.rt.instance.clone(), rx)?),
        )
    } else {
        (None, None)
    };
    let (feedback_tx, feedback_rx) = bounded::<StateSample>(FEEDBACK_QUEUE);
    prefault(&feedback_tx, &feedback_rx, StateSample::default());
    let (fatigue_tx, fatigue_rx) = bounded::<FatigueStep>(FATIGUE_QUEUE);
    prefault(&fatigue_tx, &fatigue_rx, emulator.fatigue_step());
    let (updates_tx, updates_rx) = bounded::<FatigueUpdate>(FATIGUE_UPDATE_QUEUE);
    let fatigue = spawn_fatigue(
        ReducedFatigue::new(config)?,
        fatigue_rx,
        FatigueOutputs {
            updates: options.can.is_some().then_some(updates_tx),
            log: log_tx.clone(),
        },
    )?;
    let overruns = Arc::new(AtomicU64::new(0));
    let bridge = match &options.can {
        Some(bus) => {
            let protocol = options.protocol.clone();
            let settings = BridgeSettings {
                heartbeat_timeout_s: config.rt.controller_heartbeat_timeout_ms * 1e-3,
                ambient_c: emulator.ambient_c(),
                bus_faults,
                ..BridgeSettings::default()
            };
            let channels = BridgeChannels {
                feedback: feedback_rx,
                commands: commands_tx.clone(),
                log: Some(log_tx.clone()),
                overruns: Arc::clone(&overruns),
                fatigue: Some(updates_rx),
            };
            let speed_rpm = scenario
                .initial_speed_rpm
                .unwrap_or(config.rotor.drop_speed_rpm);
            let bridge = BridgeSetup {
                bus: bus.clone(),
                protocol,
                settings,
                channels,
                speed_rpm,
            };
            Some(spawn_bridge(bridge, config.rt.fifo_priority)?)
        }
        None => {
            drop(feedback_rx);
            None
        }
    };
    let feedback = bridge.is_some().then_some(feedback_tx);
    drop(commands_tx);
    let solver_overruns = Arc::clone(&overruns);
    let rt = config.rt.clone();
    let slow_step = config.test_hooks.slow_step;
    let clock_jump = config.test_hooks.clock_jump.map(|h| {
        (
            (h.at_s * 1e9).round() as u64,
            (h.jump_ms * 1e6).round() as u64,
        )
    });
    let virtual_time = options.virtual_time;
    let solver = thread::Builder::new()
        .name("touchdown-solver".into())
        .spawn(move || {
            let realtime_warnings = if virtual_time {
                Vec::new()
            } else {
                apply_realtime(&RealtimeRequest {
                    fifo_priority: rt.fifo_priority,
                    lock_memory: rt.lock_memory,
                    cpu: rt.cpu,
                })
                .warnings()
            };
            let queues = SolverQueues {
                log: log_tx,
                publish: pub_tx,
                feedback,
                fatigue: fatigue_tx,
                // In virtual time the solver may wait for the fatigue count; in real time never.
                fatigue_waits: virtual_time,
                commands,
                overruns: solver_overruns,
            };
            let spin_ns = (rt.spin_wait_us * 1e3).round() as u64;
            let mut end = match (virtual_time, clock_jump) {
                (true, None) => solve(
                    emulator,
                    &mut VirtualClock::new(),
                    &rt,
                    slow_step,
                    queues,
                    &stop,
                ),
                (true, Some((at, jump))) => solve(
                    emulator,
                    &mut JumpingClock::new(VirtualClock::new(), at, jump),
                    &rt,
                    slow_step,
                    queues,
                    &stop,
                ),
                (false, None) => solve(
                    emulator,
                    &mut MonotonicClock::new(spin_ns),
                    &rt,
                    slow_step,
                    queues,
                    &stop,
                ),
                (false, Some((at, jump))) => solve(
                    emulator,
                    &mut JumpingClock::new(MonotonicClock::new(spin_ns), at, jump),
                    &rt,
                    slow_step,
                    queues,
                    &stop,
                ),
            };
            end.realtime_warnings = realtime_warnings;
            end
        })
        .map_err(|cause| RunError::Os {
            what: "starting the solver thread",
            cause,
        })?;
    let end = solver.join().map_err(|_| RunError::Panicked("solver"))?;
    let mut fatigue = fatigue
        .join()
        .map_err(|_| RunError::Panicked("fatigue count"))?;
    fatigue.steps_lost = end.fatigue_dropped;
    let (can, controller) = match bridge {
        Some(h) => {
            let (mut b, c) = h.join().map_err(|_| RunError::Panicked("CAN bridge"))?;
            b.feedback_samples_dropped = end.feedback_dropped;
            (Some(b), c)
        }
        None => (None, None),
    };
    let shm = match publisher {
        Some(h) => h.join().map_err(|_| RunError::Panicked("publisher"))?,
        None => ShmFigures::default(),
    };
    let logged = logger.join().map_err(|_| RunError::Panicked("logger"))?;
    let mut report = assemble_report(
        scenario,
        options,
        &config.rt.budget,
        &end,
        &logged,
        Threads {
            shm,
            can,
            controller,
            fatigue,
        },
    );
    let summary = serde_json::to_value(&report).unwrap_or(serde_json::Value::Null);
    let stats = logged.log.finish(&summary);
    match stats {
        Ok(s) => {
            report.log.messages = s.messages;
            report.log.bytes = s.bytes;
        }
        Err(e) => {
            // What did reach the file, for `touchdown log recover`.
            report.log.bytes = std::fs::metadata(&options.log_path).map_or(0, |m| m.len());
            report.log.error.get_or_insert_with(|| e.to_string());
        }
    }
    let cause = match (end.loop_error, end.error) {
        (Some(e), _) => RunError::Loop(e),
        (None, Some(e)) => RunError::Model(e),
        (None, None) => return Ok(report),
    };
    Err(RunError::Stopped {
        cause: Box::new(cause),
        report: Box::new(report),
    })
}

/// What the run's other threads reported.
struct Threads {
    shm: ShmFigures,
    can: Option<BridgeReport>,
    controller: Option<ControllerReport>,
    fatigue: FatigueReport,
}

/// The run's report from what its threads returned: each touchdown's damage matched to its
/// drop, the bridge's heartbeat figures on the drop report, the scenario's verdict.
fn assemble_report(
    scenario: &Scenario,
    options: &RunOptions,
    budget: &RealTimeBudget,
    end: &SolverEnd,
    logged: &LoggerReport,
    threads: Threads,
) -> RunReport {
    let mut report = RunReport {
        scenario: scenario.name.clone(),
        sim_time_s: end.emulator.state().time_s,
        interrupted_by: end.interrupted_by.map(signal_name),
        interrupted_signal: end.interrupted_by,
        realtime_warnings: end.realtime_warnings.clone(),
        timing: end.timing,
        real_time: end.lost_time.clone(),
        log: LogFigures {
            path: options.log_path.display().to_string(),
            messages: logged.messages,
            dropped: end.log_dropped,
            records_lost: logged.records_lost,
            bytes: 0,
            error: logged.error.as_ref().map(|e| {
                format!(
                    "{e}; the logger stopped writing there: {} of {} records lost",
                    logged.records_lost, logged.records
                )
            }),
        },
        shm: ShmFigures {
            dropped: end.publish_dropped,
            ..threads.shm
        },
        drop: end.emulator.report(),
        can: threads.can,
        controller: threads.controller,
        verdict: None,
        live: None,
        fatigue: threads.fatigue,
        error: end
            .loop_error
            .as_ref()
            .map(ToString::to_string)
            .or_else(|| end.error.as_ref().map(ToString::to_string)),
    };
    for d in &mut report.drop.drops {
        let end_s = d.relevitated_s.unwrap_or(f64::INFINITY);
        d.damage = report
            .fatigue
            .touchdowns
            .iter()
            .find(|t| t.start_s >= d.power_good_lost_s && t.start_s <= end_s)
            .map(|t| t.damage);
    }
    if let Some(b) = &report.can {
        // The emulator's side gone bus-off is a silence of its feedback, as an injected one.
        if report.drop.can_silence_s.is_none() && b.bus_faults.bus_off > 0 {
            report.drop.can_silence_s = scenario
                .bus_faults
                .iter()
                .filter(|f| f.fault == crate::scenario::BusFaultKind::BusOff)
                .map(|f| f.at_s)
                .reduce(f64::min);
        }
        report.drop.controller_heartbeat_max_gap_ms = b.heartbeat.max_gap_ms;
        report.drop.controller_heartbeat_timeouts = b.heartbeat.timeouts;
        report.drop.controller_rx_timeouts = b.rx_timeouts.values().map(|f| f.timeouts).sum();
    }
    if scenario.expect != Expectations::default() {
        let mut verdict = Verdict::evaluate(
            scenario,
            &report.drop,
            report.sim_time_s,
            options.can.is_some(),
        );
        verdict.judge_real_time(
            &report.drop,
            &report.real_time,
            budget.max_overrun_fraction,
            report.sim_time_s,
        );
        if let Some(signal) = &report.interrupted_by {
            verdict.cannot_vouch(format!(
                "the run was stopped by {signal} at {:.3} s of its {:.3} s",
                report.sim_time_s, scenario.duration_s
            ));
        }
        report.verdict = Some(verdict);
    }
    report
}

/// Starts the thread that puts the state on shared memory.
fn spawn_publisher(
    instance: String,
    samples: Receiver<StateSample>,
) -> Result<thread::JoinHandle<ShmFigures>, RunError> {
    thread::Builder::new()
        .name("touchdown-publisher".into())
        .spawn(move || publish_loop(&instance, &samples))
        .map_err(|cause| RunError::Os {
            what: "starting the publisher thread",
            cause,
        })
}

/// Starts the inner-race fatigue count, in the background: its queue holds 0.4 s of steps, so
/// it may lag; the bridge may not.
fn spawn_fatigue(
    counter: ReducedFatigue,
    steps: Receiver<FatigueStep>,
    outputs: FatigueOutputs,
) -> Result<thread::JoinHandle<FatigueReport>, RunError> {
    thread::Builder::new()
        .name("touchdown-fatigue".into())
        .spawn(move || {
            run_in_background();
            count_fatigue(counter, &steps, &outputs)
        })
        .map_err(|cause| RunError::Os {
            what: "starting the fatigue thread",
            cause,
        })
}

/// What the CAN bridge's thread is started with.
struct BridgeSetup {
    bus: CanBus,
    protocol: Wire,
    settings: BridgeSettings,
    channels: BridgeChannels,
    speed_rpm: f64,
}

/// Starts the CAN bridge's thread (with the reference controller on the in-process bus) below
/// the solver's priority and above everything else: feedback and heartbeats keep their timing
/// when the machine is busy (refused without privileges, like the solver's).
fn spawn_bridge(
    b: BridgeSetup,
    solver_priority: Option<i32>,
) -> Result<thread::JoinHandle<(BridgeReport, Option<ControllerReport>)>, RunError> {
    let priority = solver_priority.map(|p| (p - 10).max(1));
    thread::Builder::new()
        .name("touchdown-can".into())
        .spawn(move || {
            apply_realtime(&RealtimeRequest {
                fifo_priority: priority,
                lock_memory: false,
                cpu: None,
            });
            bridge_thread(&b.bus, &b.protocol, &b.settings, &b.channels, b.speed_rpm)
        })
        .map_err(|cause| RunError::Os {
            what: "starting the CAN bridge thread",
            cause,
        })
}

/// The solver thread's ends of the queues.
struct SolverQueues {
    log: Sender<LogRecord>,
    /// To the publisher, when publishing.
    publish: Option<Sender<StateSample>>,
    /// To the CAN bridge, when there is one.
    feedback: Option<Sender<StateSample>>,
    /// Every step, to the fatigue count.
    fatigue: Sender<FatigueStep>,
    /// Wait for room in the fatigue queue (virtual time: no deadline to keep, and the count
    /// stays complete and deterministic) instead of counting the step lost.
    fatigue_waits: bool,
    commands: Receiver<Command>,
    overruns: Arc<AtomicU64>,
}

/// The solver thread's loop.
fn solve<C: Clock>(
    mut emulator: Emulator,
    clock: &mut C,
    rt: &crate::config::RtConfig,
    slow_step: Option<SlowStepHook>,
    queues: SolverQueues,
    stop: &StopFlag,
) -> SolverEnd {
    let SolverQueues {
        log: log_tx,
        publish: pub_tx,
        feedback,
        fatigue,
        fatigue_waits,
        commands,
        overruns,
    } = queues;
    let period_ns = rt.step_period_ns();
    let mut lp = FixedStepLoop::new(period_ns, rt.overrun);
    let mut compute = Histogram::new((100 * period_ns).max(10_000_000));
    let mut lost_time = LostTime::new(
        (rt.budget.max_lateness_ms * 1e6).round() as u64,
        rt.budget.startup_allowance_s,
        rt.step_s(),
    );
    let mut outbox = QueueOutbox {
        tx: log_tx,
        dropped: 0,
    };
    let mut publish_dropped = 0u64;
    let mut feedback_dropped = 0u64;
    let mut fatigue_dropped = 0u64;
    let feedback_every = u64::from(rt.can_feedback_every_steps);
    let mut power_good = true;
    let mut touchdown = None;
    let mut error = None;
    let mut interrupted_by = None;
    let steps = emulator.steps();
    let publish_every = u64::from(rt.publish_every_steps);
    let log_every = u64::from(rt.log_every_steps);
    outbox.send(LogRecord::State(*emulator.sample()));
    let started = Instant::now();
    let result = lp.run(clock, steps, |_, info: &StepInfo| {
        let work = Instant::now();
        if let Some(h) = &slow_step
            && (info.index + 1).is_multiple_of(h.every_steps)
        {
            // The `slow_step` test hook: this step takes `sleep_ms` longer.
            thread::sleep(Duration::from_secs_f64(h.sleep_ms * 1e-3));
        }
        while let Ok(c) = commands.try_recv() {
            let s = emulator.sample();
            outbox.send(LogRecord::Command(CommandRecord {
                step: s.step,
                sim_time_s: s.sim_time_s,
                command: c,
            }));
            emulator.command(c, &mut outbox);
        }
        if let Err(e) = emulator.step(&mut outbox) {
            error = Some(e);
            return StepOutcome::Stop;
        }
        let step = emulator.fatigue_step();
        let touchdown_opened = step.touchdown.is_some() && touchdown.is_none();
        touchdown = step.touchdown;
        let handed = if fatigue_waits {
            fatigue.send(step).is_ok()
        } else {
            fatigue.try_send(step).is_ok()
        };
        if !handed {
            fatigue_dropped += 1;
        }
        let sample = emulator.sample();
        if let Some(tx) = &pub_tx
            && sample.step.is_multiple_of(publish_every)
            && tx.try_send(*sample).is_err()
        {
            publish_dropped += 1;
        }
        if sample.step.is_multiple_of(log_every) {
            outbox.send(LogRecord::State(*sample));
        }
        if let Some(tx) = &feedback {
            // Every feedback period; at once when power-good changes and when a touchdown
            // opens (a drop's first contact): a scenario times the controller's reaction to
            // either from the step it happened.
            let pg = sample.flags & flags::POWER_GOOD != 0;
            if (sample.step.is_multiple_of(feedback_every) || pg != power_good || touchdown_opened)
                && tx.try_send(*sample).is_err()
            {
                feedback_dropped += 1;
            }
            power_good = pg;
            overruns.store(info.overruns, Ordering::Relaxed);
        }
        let compute_ns = u64::try_from(work.elapsed().as_nanos()).unwrap_or(u64::MAX);
        compute.record(compute_ns);
        lost_time.record(sample.sim_time_s, info.lateness_ns, info.overruns);
        outbox.send(LogRecord::Timing(StepTiming {
            step: sample.step,
            deadline_ns: info.deadline_ns,
            lateness_ns: info.lateness_ns,
            compute_ns,
            period_ns: info.period_ns,
            overruns: info.overruns,
        }));
        // A signal ends the run after a whole step, so the log's last records are complete.
        if stop.is_set() {
            interrupted_by = Some(stop.signal().unwrap_or(0));
            return StepOutcome::Stop;
        }
        StepOutcome::Continue
    });
    let wall_s = started.elapsed().as_secs_f64();
    let loop_error = result.err();
    // A fault ends the run: its sample (flagged, at the fault's time) is the last one out, so
    // the log ends on it and the bridge puts the fault state on the bus before it stops.
    if let Some(e) = &loop_error {
        let crate::rt::fixed_step::LoopError::TooManyOverruns { overruns, .. } = e;
        emulator.halt(
            EventKind::OverrunLimit,
            None,
            Some(*overruns as f64),
            &mut outbox,
        );
    }
    if error.is_some() || loop_error.is_some() {
        let sample = *emulator.sample();
        // A sample the loop already logged is not logged twice (the failed model step never
        // logged its own).
        if error.is_some() || !sample.step.is_multiple_of(log_every) {
            outbox.send(LogRecord::State(sample));
        }
        if let Some(tx) = &pub_tx
            && tx.try_send(sample).is_err()
        {
            publish_dropped += 1;
        }
        if let Some(tx) = &feedback
            && tx.try_send(sample).is_err()
        {
            feedback_dropped += 1;
        }
    }
    let r = lp.report();
    let c = compute.percentiles();
    let sim_s = emulator.state().time_s;
    SolverEnd {
        timing: TimingFigures {
            period_us: r.period_us,
            lateness_us_p50: r.lateness.p50_us,
            lateness_us_p99: r.lateness.p99_us,
            lateness_us_p999: r.lateness.p999_us,
            lateness_us_max: r.lateness.max_us,
            compute_us_p50: c.p50_us,
            compute_us_p99: c.p99_us,
            compute_us_max: c.max_us,
            measured_period_us_p50: r.measured_period.p50_us,
            overruns: r.overruns,
            skipped_ticks: r.skipped_ticks,
            steps: r.steps,
            wall_s,
            real_time_factor: if wall_s > 0.0 { sim_s / wall_s } else { 0.0 },
        },
        emulator,
        log_dropped: outbox.dropped,
        publish_dropped,
        feedback_dropped,
        fatigue_dropped,
        error,
        loop_error,
        interrupted_by,
        realtime_warnings: Vec::new(),
        lost_time,
    }
}

/// The CAN thread: the bridge on its bus, and on the in-process bus the reference controller
/// too, until the solver closes the feedback queue.
fn bridge_thread(
    bus: &CanBus,
    protocol: &Wire,
    settings: &BridgeSettings,
    channels: &BridgeChannels,
    speed_rpm: f64,
) -> (BridgeReport, Option<ControllerReport>) {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            // Without a runtime there is no bridge: the run goes on, the report says why.
            let mut report = BridgeReport {
                bus: bus.name(),
                ..BridgeReport::default()
            };
            report.link.last_error = Some(format!("starting the tokio runtime: {e}"));
            while channels.feedback.recv().is_ok() {}
            return (report, None);
        }
    };
    runtime.block_on(async {
        match bus {
            CanBus::Interface(name) => {
                let report = run_bridge(&SocketCan::new(name), protocol, settings, channels).await;
                (report, None)
            }
            CanBus::Loopback { controller } => {
                let bus = Loopback::new();
                let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
                let bridge = async {
                    let report = run_bridge(&bus, protocol, settings, channels).await;
                    // The controller stops with the bridge.
                    let _ = done_tx.send(());
                    report
                };
                let controller = async {
                    match controller {
                        Some(fault) => {
                            let supervisor = Supervisor::new(speed_rpm, Periods::default(), *fault);
                            let stop = async {
                                let _ = done_rx.await;
                            };
                            Some(run_controller(&bus, protocol, supervisor, stop).await)
                        }
                        None => None,
                    }
                };
                tokio::join!(bridge, controller)
            }
        }
    })
}

/// The publisher thread: samples from the solver onto the iceoryx2 service until the solver
/// ends.
fn publish_loop(instance: &str, rx: &Receiver<StateSample>) -> ShmFigures {
    let mut figures = ShmFigures::default();
    let publisher = match StatePublisher::new(instance) {
        Ok(p) => {
            figures.service = Some(p.service_name().to_string());
            figures.stale_nodes_cleaned = p.stale_nodes_cleaned();
            Some(p)
        }
        Err(e) => {
            figures.error = Some(e.to_string());
            None
        }
    };
    // Polled like the logger's queue, so the solver never has a sleeping thread to wake; without
    // a publisher the queue is still drained so that it never fills on our account.
    loop {
        match rx.try_recv() {
            Ok(sample) => {
                if let Some(p) = &publisher {
                    match p.publish(&sample) {
                        Ok(()) => figures.published += 1,
                        Err(e) => {
                            let e: ShmError = e;
                            figures.error.get_or_insert_with(|| e.to_string());
                        }
                    }
                }
            }
            Err(TryRecvError::Empty) => thread::sleep(POLL_INTERVAL),
            Err(TryRecvError::Disconnected) => break,
        }
    }
    figures
}

fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        other => format!("signal {other}"),
    }
}
