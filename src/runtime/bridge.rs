//! The CAN bridge between the solver thread and the controller under test: a tokio task on a
//! [`Transport`].
//!
//! - Out: the solver hands it state samples through a bounded queue (`try_send`, never waited
//!   on); the bridge polls that queue every millisecond and sends the feedback messages that are
//!   due by simulated time ([`Schedule`]): at their cycle time, and at once when a flag or state
//!   they carry changes.
//! - Frames are made and read through a [`Wire`]: the built-in protocol or the user's DBC and
//!   signal map, one code path.
//! - In: controller frames are decoded, checked (id, format, length, checksum, range,
//!   direction, rolling counter) and turned into solver [`Command`]s; bad frames are counted
//!   and logged as events, never fatal. The controller's heartbeat is timed in simulated time.
//! - Every frame in and out goes to the run log (`/can/rx`, `/can/tx`) with both clocks.
//! - A link that fails is reported and opened again with exponential backoff; the solver keeps
//!   running meanwhile, and feedback that falls due while the link is down is not sent.

use std::collections::BTreeMap;
use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crossbeam_channel::{Receiver, Sender, TryRecvError};
use serde::Serialize;

use crate::can::counters::{FrameCounters, LinkFigures};
use crate::can::map::Direction;
use crate::can::record::{CanDirection, CanRecord};
use crate::can::transport::{Link, POLL_PERIOD, Transport, drain};
use crate::can::wire::{SLOTS, Schedule, Sequence, Sequences, Values, Wire, slot};
use crate::can::{EmuState, Frame, ShutdownReason};
use crate::emulator::Command;
use crate::emulator::record::{Event, EventKind, LogRecord, StateSample, flags};
use crate::runtime::bus_faults::{BusFaultFigures, BusFaults, Fate};
use crate::runtime::fatigue::FatigueUpdate;

/// Tuning of the bridge.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeSettings {
    /// The controller's heartbeat counts as lost after this much simulated time without one.
    pub heartbeat_timeout_s: f64,
    /// First wait before reopening a failed link.
    pub backoff_initial: Duration,
    /// Longest wait between attempts.
    pub backoff_max: Duration,
    /// Ambient temperature, to send absolute ball temperatures.
    pub ambient_c: f64,
    /// The scenario's faults on the bus.
    pub bus_faults: BusFaults,
}

impl Default for BridgeSettings {
    fn default() -> Self {
        BridgeSettings {
            heartbeat_timeout_s: 0.3,
            backoff_initial: Duration::from_millis(50),
            backoff_max: Duration::from_secs(2),
            ambient_c: 20.0,
            bus_faults: BusFaults::default(),
        }
    }
}

/// The bridge's queues to and from the rest of the emulator.
pub struct BridgeChannels {
    /// State samples from the solver; closed when the run ends.
    pub feedback: Receiver<StateSample>,
    /// Commands to the solver.
    pub commands: Sender<Command>,
    /// Records for the run log, if there is one.
    pub log: Option<Sender<LogRecord>>,
    /// The solver's overrun count so far, for `EMU_HEARTBEAT`.
    pub overruns: Arc<AtomicU64>,
    /// The fatigue count's damage updates, for `EMU_AB_DAMAGE` and `EMU_AB_HEALTH`.
    pub fatigue: Option<Receiver<FatigueUpdate>>,
}

/// The controller's heartbeat as the bridge saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct HeartbeatFigures {
    /// Heartbeats received and used.
    pub received: u64,
    /// Heartbeats discarded by an injected heartbeat loss.
    pub discarded: u64,
    /// Longest gap between heartbeats outside injected losses, simulated time.
    pub max_gap_ms: Option<f64>,
    /// Times the heartbeat timed out.
    pub timeouts: u32,
}

/// A received message with a receive timeout in the map, as the bridge saw it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RxTimeoutFigures {
    /// Its timeout.
    pub timeout_ms: f64,
    /// Times it was silent past it.
    pub timeouts: u32,
    /// Longest silence, simulated time (up to the end of the run).
    pub max_gap_ms: Option<f64>,
}

/// What the bridge did in a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BridgeReport {
    /// The bus.
    pub bus: String,
    /// Frame counts.
    pub frames: FrameCounters,
    /// The controller's heartbeat.
    pub heartbeat: HeartbeatFigures,
    /// Each received message with a receive timeout, by name.
    pub rx_timeouts: BTreeMap<String, RxTimeoutFigures>,
    /// The link.
    pub link: LinkFigures,
    /// State samples taken from the solver.
    pub feedback_samples: u64,
    /// Samples whose feedback was not sent: link down, or an injected CAN silence.
    pub feedback_samples_unsent: u64,
    /// Samples the solver could not queue (the bridge fell behind; filled in by the run).
    pub feedback_samples_dropped: u64,
    /// Commands handed to the solver.
    pub commands: u64,
    /// Commands lost to a full queue.
    pub commands_dropped: u64,
    /// Log records lost to a full queue.
    pub log_dropped: u64,
    /// What the scenario's faults on the bus did.
    pub bus_faults: BusFaultFigures,
}

/// A flag of the controller's and the command it becomes.
type Toggle = (usize, fn(bool) -> Command);

/// The bridge's state between frames.
struct Bridge<'a> {
    wire: &'a Wire,
    settings: &'a BridgeSettings,
    channels: &'a BridgeChannels,
    report: BridgeReport,
    sequences: Sequences,
    schedule: Schedule,
    /// The controller's values as last received.
    rx: Values,
    latest: Option<StateSample>,
    /// The open touchdown's latest damage update, or a closed one's final damage until it is
    /// sent (with the next feedback); `None` between touchdowns.
    damage: Option<FatigueUpdate>,
    /// Drops like the latest touchdown left to the bearing (`EMU_AB_HEALTH`).
    drops_left: Option<f64>,
    /// When the last heartbeat arrived (for the timeout; injected losses included).
    last_heartbeat_s: Option<f64>,
    /// Where the next heartbeat gap is measured from (`None` during an injected loss).
    gap_from_s: Option<f64>,
    heartbeat_lost: bool,
    /// Per message: when it last arrived (simulated time), and whether it has timed out.
    rx_seen: Vec<(Option<f64>, bool)>,
    pending: Vec<(usize, Frame)>,
    faults: BusFaults,
}

fn wall_time_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// The emulator's state as `EMU_HEARTBEAT` reports it.
fn emu_state(s: &StateSample, heartbeat_lost: bool) -> EmuState {
    let contact = s.flags & (flags::CONTACT_A | flags::CONTACT_B) != 0;
    let supported = s.flags & flags::POWER_GOOD != 0
        && s.flags & flags::AMPLIFIERS_ENABLED != 0
        && s.flags & flags::LEVITATION_ENABLED != 0;
    match (heartbeat_lost, contact, supported) {
        _ if s.flags & flags::FAULT != 0 => EmuState::Fault,
        (true, _, _) => EmuState::Fault,
        _ if s.step == 0 => EmuState::Init,
        (false, true, _) => EmuState::OnBearings,
        (false, false, true) => EmuState::Levitated,
        (false, false, false) => EmuState::Falling,
    }
}

impl<'a> Bridge<'a> {
    fn new(wire: &'a Wire, settings: &'a BridgeSettings, channels: &'a BridgeChannels) -> Self {
        Bridge {
            wire,
            settings,
            channels,
            sequences: Sequences::new(wire),
            schedule: Schedule::new(wire, Direction::Send),
            rx: [None; SLOTS],
            latest: None,
            damage: None,
            drops_left: None,
            last_heartbeat_s: None,
            gap_from_s: None,
            heartbeat_lost: false,
            rx_seen: vec![(None, false); wire.messages().len()],
            pending: Vec::with_capacity(64),
            faults: settings.bus_faults.clone(),
            report: BridgeReport {
                rx_timeouts: wire
                    .messages()
                    .iter()
                    .filter(|m| m.direction == Direction::Receive)
                    .filter_map(|m| {
                        let figures = RxTimeoutFigures {
                            timeout_ms: m.timeout_s? * 1e3,
                            ..RxTimeoutFigures::default()
                        };
                        Some((m.layout.name.clone(), figures))
                    })
                    .collect(),
                ..BridgeReport::default()
            },
        }
    }

    fn now_s(&self) -> f64 {
        self.latest.map_or(0.0, |s| s.sim_time_s)
    }

    fn log(&mut self, record: LogRecord) {
        if let Some(tx) = &self.channels.log
            && tx.try_send(record).is_err()
        {
            self.report.log_dropped += 1;
        }
    }

    fn event(&mut self, kind: EventKind, value: Option<f64>) {
        let e = Event {
            sim_time_s: self.now_s(),
            kind,
            bearing: None,
            value,
        };
        self.log(LogRecord::Event(e));
    }

    fn log_frame(&mut self, direction: CanDirection, frame: &Frame) {
        let r = CanRecord {
            direction,
            wall_time_ns: wall_time_ns(),
            sim_time_s: self.now_s(),
            frame: *frame,
        };
        self.log(LogRecord::Can(r));
    }

    fn command(&mut self, c: Command) {
        if self.channels.commands.try_send(c).is_ok() {
            self.report.commands += 1;
        } else {
            self.report.commands_dropped += 1;
        }
    }

    /// A frame from the bus, through the scenario's faults.
    fn on_rx(&mut self, frame: &Frame) {
        if self.faults.is_empty() {
            return self.take_rx(frame);
        }
        let now = self.now_s();
        let mut f = *frame;
        let message = self.wire.message_of(&f);
        match self.faults.apply(self.wire, false, message, &mut f, now) {
            Fate::Lost => {}
            Fate::Pass { copies, delay_s } if delay_s > 0.0 => {
                for _ in 0..copies {
                    self.faults.hold(now + delay_s, false, message, f);
                }
            }
            Fate::Pass { copies, .. } => {
                for _ in 0..copies {
                    self.take_rx(&f);
                }
            }
        }
    }

    /// A frame as it reached the emulator.
    fn take_rx(&mut self, frame: &Frame) {
        self.log_frame(CanDirection::Rx, frame);
        let before = self.rx;
        let received = self.report.frames.received(
            self.wire,
            Direction::Send,
            frame,
            &mut self.rx,
            &mut self.sequences,
        );
        match received {
            Ok((r, sequence)) => {
                self.on_arrival(r.message, frame.id);
                match sequence {
                    Sequence::First | Sequence::InSequence => self.on_values(&before, r.message),
                    // A jump, a repeat or a late frame: counted and logged, not acted on (the
                    // values it brought are taken back), as an E2E receiver does.
                    Sequence::Gap { .. } | Sequence::Repeated | Sequence::Reordered => {
                        self.rx = before;
                        self.event(EventKind::CanCounterJump, Some(f64::from(frame.id)));
                    }
                }
            }
            Err(_) => self.event(EventKind::CanBadFrame, Some(f64::from(frame.id))),
        }
    }

    /// The controller's values of a message, against those before it: what changed becomes
    /// solver commands. A shutdown request acts on its rising edge, or on every frame of a
    /// message sent on event; a heartbeat is a new alive count (or, in a map without one, any
    /// frame that carries the controller's state).
    fn on_values(&mut self, before: &Values, message: usize) {
        let m = &self.wire.messages()[message];
        let carried = |s: usize| m.slots().any(|x| x == s);
        let on_event = m.period_s.is_none();
        let now = self.rx;
        let flag = |v: &Values, s: usize| v[s].map(|x| x != 0.0);
        let toggles: [Toggle; 3] = [
            (slot::LEVITATION_ENABLE, Command::Levitation),
            (slot::AMPLIFIER_ENABLE, Command::Amplifiers),
            (slot::BRAKE, Command::Brake),
        ];
        for (s, command) in toggles {
            if let Some(on) =
                flag(&now, s).filter(|_| carried(s) && flag(before, s) != flag(&now, s))
            {
                self.command(command(on));
            }
        }
        if let Some(rpm) = now[slot::SPEED_SETPOINT].filter(|_| {
            carried(slot::SPEED_SETPOINT)
                && before[slot::SPEED_SETPOINT] != now[slot::SPEED_SETPOINT]
        }) {
            let target = (rpm > 0.0).then(|| crate::model::rpm_to_rad_s(rpm));
            self.command(Command::Drive(target));
        }
        let rising =
            |s: usize| carried(s) && flag(&now, s) == Some(true) && flag(before, s) != Some(true);
        if rising(slot::RELEVITATE) {
            self.command(Command::Amplifiers(true));
            self.command(Command::Levitation(true));
        }
        let requested =
            carried(slot::SHUTDOWN_REQUEST) && flag(&now, slot::SHUTDOWN_REQUEST) == Some(true);
        if requested && (on_event || rising(slot::SHUTDOWN_REQUEST)) {
            let reason = now[slot::SHUTDOWN_REASON]
                .and_then(|r| ShutdownReason::from_raw(r as i64))
                .unwrap_or(ShutdownReason::None);
            self.command(Command::Shutdown(reason));
        }
        let heartbeat = if carried(slot::CONTROLLER_ALIVE) {
            before[slot::CONTROLLER_ALIVE] != now[slot::CONTROLLER_ALIVE]
        } else {
            carried(slot::CONTROLLER_STATE)
        };
        if heartbeat {
            self.on_heartbeat();
        }
    }

    fn on_heartbeat(&mut self) {
        let now = self.now_s();
        if self
            .latest
            .is_some_and(|s| s.flags & flags::HEARTBEAT_DROPPED != 0)
        {
            self.report.heartbeat.discarded += 1;
            return;
        }
        self.report.heartbeat.received += 1;
        if let Some(from) = self.gap_from_s {
            let gap_ms = (now - from) * 1e3;
            let max = &mut self.report.heartbeat.max_gap_ms;
            *max = Some(max.map_or(gap_ms, |m: f64| m.max(gap_ms)));
        }
        self.gap_from_s = Some(now);
        self.last_heartbeat_s = Some(now);
        if self.heartbeat_lost {
            self.heartbeat_lost = false;
            self.event(EventKind::ControllerHeartbeatRestored, None);
        }
    }

    /// Takes the solver's samples; queues the feedback that is due. `false` once the solver
    /// has ended and the queue is empty.
    fn take_feedback(&mut self, link_up: bool) -> bool {
        if let Some(rx) = &self.channels.fatigue {
            while let Ok(update) = rx.try_recv() {
                self.drops_left = update.drops_left.or(self.drops_left);
                self.damage = Some(update);
            }
        }
        loop {
            match self.channels.feedback.try_recv() {
                Ok(sample) => self.on_sample(&sample, link_up),
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    fn on_sample(&mut self, s: &StateSample, link_up: bool) {
        let was_dropping = self
            .latest
            .is_some_and(|l| l.flags & flags::HEARTBEAT_DROPPED != 0);
        let first = self.latest.is_none();
        self.latest = Some(*s);
        self.report.feedback_samples += 1;
        let dropping = s.flags & flags::HEARTBEAT_DROPPED != 0;
        if first {
            self.last_heartbeat_s = Some(s.sim_time_s);
        }
        if dropping {
            self.gap_from_s = None;
        } else if was_dropping {
            self.gap_from_s = Some(s.sim_time_s);
        }
        self.check_heartbeat();
        self.check_rx_timeouts();
        if !self.faults.is_empty() {
            self.run_faults(s.sim_time_s);
        }
        if !link_up || s.flags & flags::CAN_SILENT != 0 {
            self.report.feedback_samples_unsent += 1;
            return;
        }
        self.queue_feedback(s);
    }

    /// A frame of message `message` arrived: its silence ends.
    fn on_arrival(&mut self, message: usize, id: u32) {
        let now = self.now_s();
        let (last, timed_out) = self.rx_seen[message];
        self.rx_seen[message] = (Some(now), false);
        let name = &self.wire.messages()[message].layout.name;
        if let (Some(figures), Some(last)) = (self.report.rx_timeouts.get_mut(name), last) {
            let gap_ms = (now - last) * 1e3;
            figures.max_gap_ms = Some(figures.max_gap_ms.map_or(gap_ms, |g| g.max(gap_ms)));
        }
        if timed_out {
            self.event(EventKind::CanRxRestored, Some(f64::from(id)));
        }
    }

    /// Each received message silent past its timeout (from the first sample on) is an event.
    fn check_rx_timeouts(&mut self) {
        let now = self.now_s();
        for (i, m) in self.wire.messages().iter().enumerate() {
            let Some(timeout_s) = m.timeout_s.filter(|_| m.direction == Direction::Receive) else {
                continue;
            };
            let (last, timed_out) = &mut self.rx_seen[i];
            let since = *last.get_or_insert(now);
            if *timed_out || now - since <= timeout_s {
                continue;
            }
            *timed_out = true;
            if let Some(f) = self.report.rx_timeouts.get_mut(&m.layout.name) {
                f.timeouts += 1;
            }
            let id = m.layout.id;
            self.event(EventKind::CanRxTimeout, Some(f64::from(id)));
        }
    }

    fn check_heartbeat(&mut self) {
        let now = self.now_s();
        if !self.heartbeat_lost
            && self
                .last_heartbeat_s
                .is_some_and(|t| now - t > self.settings.heartbeat_timeout_s)
        {
            self.heartbeat_lost = true;
            self.report.heartbeat.timeouts += 1;
            self.event(EventKind::ControllerHeartbeatLost, None);
        }
    }

    /// The values the emulator sends for a sample.
    fn feedback_values(&self, s: &StateSample) -> Values {
        let um = |m: f64| Some(m * 1e6);
        let has = |bit: u32| Some(if s.flags & bit != 0 { 1.0 } else { 0.0 });
        let mut v = [None; SLOTS];
        v[slot::JOURNAL_X_A] = um(s.sensor_xy_m[0][0]);
        v[slot::JOURNAL_Y_A] = um(s.sensor_xy_m[0][1]);
        v[slot::JOURNAL_X_B] = um(s.sensor_xy_m[1][0]);
        v[slot::JOURNAL_Y_B] = um(s.sensor_xy_m[1][1]);
        v[slot::SPEED] = Some(crate::model::rad_s_to_rpm(s.spin_speed_rad_s));
        v[slot::BUS_VOLTAGE] = Some(s.bus_voltage_v);
        v[slot::POWER_GOOD] = has(flags::POWER_GOOD);
        v[slot::MAINS_PRESENT] = has(flags::POWERED);
        v[slot::CONTACT_A] = has(flags::CONTACT_A);
        v[slot::CONTACT_B] = has(flags::CONTACT_B);
        v[slot::BACKWARD_WHIRL] = has(flags::BACKWARD_WHIRL);
        v[slot::FORCE_A] = Some(s.contact_force_n[0]);
        v[slot::FORCE_B] = Some(s.contact_force_n[1]);
        v[slot::BALL_TEMP_A] = Some(self.settings.ambient_c + s.ball_temperature_rise_c[0]);
        v[slot::BALL_TEMP_B] = Some(self.settings.ambient_c + s.ball_temperature_rise_c[1]);
        // 0 is "unknown" in the built-in protocol: before the first damage.
        v[slot::DROPS_TO_FAILURE] = Some(
            self.drops_left
                .map_or(0.0, |n| n.floor().clamp(0.0, 65535.0)),
        );
        // Only while a touchdown is open (and once as it closes): then silent, so that the
        // next drop's damage starts afresh.
        v[slot::DROP_DAMAGE] = self.damage.map(|d| d.damage);
        v[slot::EMULATOR_STATE] = Some(f64::from(emu_state(s, self.heartbeat_lost) as u8));
        v[slot::SIM_TIME] = Some(s.sim_time_s);
        v[slot::OVERRUNS] = Some(self.channels.overruns.load(Ordering::Relaxed) as f64);
        v
    }

    /// The faults' windows opening and closing (events), and the frames their delays release.
    fn run_faults(&mut self, now_s: f64) {
        // Out of `self` while they call back into it (an empty set allocates nothing).
        let mut faults = std::mem::take(&mut self.faults);
        faults.windows(self.wire, now_s, |open, id| {
            let kind = if open {
                EventKind::BusFault
            } else {
                EventKind::BusFaultEnd
            };
            self.event(kind, id.map(f64::from));
        });
        faults.release(now_s, |sends, message, frame| match (sends, message) {
            (true, Some(i)) => self.pending.push((i, frame)),
            _ => self.take_rx(&frame),
        });
        self.faults = faults;
    }

    fn queue_feedback(&mut self, s: &StateSample) {
        let values = self.feedback_values(s);
        // A touchdown's final damage goes out at once.
        let closed = self.damage.is_some_and(|d| d.closed);
        let urgent: &[usize] = if closed { &[slot::DROP_DAMAGE] } else { &[] };
        let (pending, faults, wire) = (&mut self.pending, &mut self.faults, self.wire);
        let now = s.sim_time_s;
        self.schedule
            .due(wire, now, &values, urgent, |i, mut frame| {
                match faults.apply(wire, true, Some(i), &mut frame, now) {
                    Fate::Lost => {}
                    Fate::Pass { copies, delay_s } => {
                        for _ in 0..copies {
                            if delay_s > 0.0 {
                                faults.hold(now + delay_s, true, Some(i), frame);
                            } else {
                                pending.push((i, frame));
                            }
                        }
                    }
                }
            });
        if closed {
            self.damage = None;
        }
    }

    fn link_failed(&mut self, e: &io::Error) {
        self.report.link.failures += 1;
        self.report.link.last_error = Some(e.to_string());
        self.event(EventKind::CanLinkDown, None);
    }

    /// Sends the queued frames; `Err` if the link failed.
    async fn flush<L: Link>(&mut self, link: &L) -> io::Result<()> {
        let mut pending = std::mem::take(&mut self.pending);
        let mut result = Ok(());
        for (message, frame) in pending.drain(..) {
            if result.is_err() {
                self.report.frames.tx_errors += 1;
                continue;
            }
            match link.send(&frame).await {
                Ok(()) => {
                    let name = &self.wire.messages()[message].layout.name;
                    self.report.frames.sent(name);
                    self.log_frame(CanDirection::Tx, &frame);
                }
                Err(e) => {
                    self.report.frames.tx_errors += 1;
                    result = Err(e);
                }
            }
        }
        self.pending = pending;
        result
    }

    /// Waits `wait` with the link down, still taking samples; `false` if the solver ended.
    async fn wait_down(&mut self, wait: Duration) -> bool {
        let until = tokio::time::Instant::now() + wait;
        loop {
            if !self.take_feedback(false) {
                return false;
            }
            if tokio::time::Instant::now() >= until {
                return true;
            }
            tokio::time::sleep(POLL_PERIOD).await;
        }
    }
}

/// Most frames the bridge still takes from its socket when it ends: more than the 8 MiB
/// receive buffer holds.
const FINAL_DRAIN_MAX_FRAMES: usize = 1 << 16;

/// Runs the bridge on `transport` until the solver closes its feedback queue.
pub async fn run_bridge<T: Transport>(
    transport: &T,
    wire: &Wire,
    settings: &BridgeSettings,
    channels: &BridgeChannels,
) -> BridgeReport {
    let mut b = Bridge::new(wire, settings, channels);
    b.report.bus = transport.name().to_string();
    let mut backoff = settings.backoff_initial;
    'open: loop {
        let link = match transport.open() {
            Ok(link) => link,
            Err(e) => {
                b.link_failed(&e);
                if !b.wait_down(backoff).await {
                    break 'open;
                }
                backoff = (backoff * 2).min(settings.backoff_max);
                continue;
            }
        };
        b.report.link.opened += 1;
        b.report.link.up_at_end = true;
        b.event(EventKind::CanLinkUp, None);
        // The backoff starts over once the link has carried a frame: an interface that is
        // down still opens, then fails at once, and must not be retried in a tight loop.
        let mut carried = false;
        let mut tick = tokio::time::interval(POLL_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let failure = loop {
            tokio::select! {
                biased;
                r = link.recv() => match r {
                    Ok(frame) => {
                        carried = true;
                        b.on_rx(&frame);
                        if let Err(e) = drain(&link, |f| b.on_rx(f)) {
                            break Some(e);
                        }
                    }
                    Err(e) => break Some(e),
                },
                _ = tick.tick() => {
                    let running = b.take_feedback(true);
                    let sent = b.report.frames.tx_frames;
                    if let Err(e) = b.flush(&link).await {
                        break Some(e);
                    }
                    carried |= b.report.frames.tx_frames > sent;
                    if !running {
                        // The frames already in the socket came before the end: count them (a
                        // bounded number, so that a peer flooding the bus cannot keep the
                        // bridge from ending).
                        for _ in 0..FINAL_DRAIN_MAX_FRAMES {
                            match link.try_recv() {
                                Ok(Some(f)) => b.on_rx(&f),
                                Ok(None) | Err(_) => break,
                            }
                        }
                        break None;
                    }
                }
            }
        };
        let Some(e) = failure else {
            break 'open;
        };
        b.report.link.up_at_end = false;
        b.link_failed(&e);
        drop(link);
        backoff = if carried {
            settings.backoff_initial
        } else {
            (backoff * 2).min(settings.backoff_max)
        };
        if !b.wait_down(backoff).await {
            break 'open;
        }
    }
    b.report.bus_faults = b.faults.figures;
    // A message's silence still open at the end counts.
    let now = b.now_s();
    for (i, m) in wire.messages().iter().enumerate() {
        if let (Some(f), (Some(last), _)) =
            (b.report.rx_timeouts.get_mut(&m.layout.name), b.rx_seen[i])
        {
            let open_ms = (now - last) * 1e3;
            f.max_gap_ms = Some(f.max_gap_ms.map_or(open_ms, |g| g.max(open_ms)));
        }
    }
    // A gap still open at the end counts: heartbeats that stopped for good are the longest gap.
    if let Some(from) = b.gap_from_s {
        let open_ms = (b.now_s() - from) * 1e3;
        let max = &mut b.report.heartbeat.max_gap_ms;
        *max = Some(max.map_or(open_ms, |m: f64| m.max(open_ms)));
    }
    b.report
}
