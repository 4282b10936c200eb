//! The reference supervisor on a CAN bus: decodes the emulator's feedback into [`Feedback`],
//! runs the [`Supervisor`] on it and on a 1 ms tick, and sends what it returns. Same
//! [`Transport`]s as the bridge: a SocketCAN interface, or the in-process loopback bus.

use std::future::Future;
use std::time::Duration;

use serde::Serialize;

use super::controller::{DropRecord, Feedback, Outgoing, Supervisor, SupervisorState};
use crate::can::counters::{FrameCounters, LinkFigures};
use crate::can::map::Direction;
use crate::can::transport::{Link, Transport};
use crate::can::transport::{POLL_PERIOD, drain};
use crate::can::wire::{SLOTS, Schedule, Sequences, Values, Wire, slot};
use crate::can::{CtrlState, EmuState, Frame};

/// What the controller did in a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerReport {
    /// The bus.
    pub bus: String,
    /// Frame counts.
    pub frames: FrameCounters,
    /// The link.
    pub link: LinkFigures,
    /// The drops it counted.
    pub drops: Vec<DropRecord>,
    /// Its state at the end.
    pub state: SupervisorState,
    /// Feedback messages it ran its logic on.
    pub feedback: u64,
    /// The emulator's state in the last `EMU_HEARTBEAT` received.
    pub emulator_state: Option<EmuState>,
}

fn ctrl_state(s: SupervisorState) -> CtrlState {
    match s {
        SupervisorState::Init => CtrlState::Init,
        SupervisorState::Levitating => CtrlState::Levitating,
        SupervisorState::ShuttingDown => CtrlState::ShuttingDown,
        SupervisorState::Stopped => CtrlState::Stopped,
    }
}

/// How long the controller listens for frames still in flight when it is stopped.
const DRAIN_WAIT: Duration = Duration::from_millis(20);

struct Endpoint<'a> {
    wire: &'a Wire,
    supervisor: Supervisor,
    frames: FrameCounters,
    sequences: Sequences,
    schedule: Schedule,
    /// The emulator's values as last received.
    rx: Values,
    /// What the controller sends.
    tx: Values,
    feedback: Feedback,
    feedback_count: u64,
    pending: Vec<(usize, Frame)>,
    started: tokio::time::Instant,
    emulator_state: Option<EmuState>,
}

fn flag(on: bool) -> Option<f64> {
    Some(if on { 1.0 } else { 0.0 })
}

impl Endpoint<'_> {
    fn now_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn on_rx(&mut self, frame: &Frame) {
        let Ok((received, _)) = self.frames.received(
            self.wire,
            Direction::Receive,
            frame,
            &mut self.rx,
            &mut self.sequences,
        ) else {
            return;
        };
        let m = &self.wire.messages()[received.message];
        let carried = |s: usize| m.slots().any(|x| x == s);
        let on = |v: Option<f64>| v.is_some_and(|x| x != 0.0);
        if carried(slot::EMULATOR_STATE) {
            self.emulator_state =
                self.rx[slot::EMULATOR_STATE].and_then(|v| EmuState::from_raw(v as i64));
        }
        let feedback = [
            slot::POWER_GOOD,
            slot::CONTACT_A,
            slot::CONTACT_B,
            slot::SPEED,
            slot::DROP_DAMAGE,
        ];
        if !feedback.into_iter().any(carried) {
            return;
        }
        let now_s = self.now_s();
        let fb = &mut self.feedback;
        fb.time_s = now_s;
        if let Some(pg) = self.rx[slot::POWER_GOOD] {
            fb.power_good = pg != 0.0;
        }
        fb.contact = on(self.rx[slot::CONTACT_A]) || on(self.rx[slot::CONTACT_B]);
        fb.speed_rpm = self.rx[slot::SPEED].unwrap_or(fb.speed_rpm);
        fb.drop_damage = self.rx[slot::DROP_DAMAGE].filter(|_| carried(slot::DROP_DAMAGE));
        self.feedback_count += 1;
        let out = self.supervisor.on_feedback(&self.feedback);
        self.queue(&out);
    }

    /// Sets what the supervisor says to send and queues the messages due.
    fn queue(&mut self, out: &Outgoing) {
        let now_s = self.now_s();
        let tx = &mut self.tx;
        if let Some(reason) = out.shutdown {
            tx[slot::SHUTDOWN_REQUEST] = flag(true);
            tx[slot::SHUTDOWN_REASON] = Some(f64::from(reason as u8));
        } else if self.supervisor.state() == SupervisorState::Levitating {
            tx[slot::SHUTDOWN_REQUEST] = None;
            tx[slot::SHUTDOWN_REASON] = None;
        }
        if let Some(c) = out.command {
            tx[slot::LEVITATION_ENABLE] = flag(c.levitation_enable);
            tx[slot::AMPLIFIER_ENABLE] = flag(c.amplifier_enable);
            tx[slot::BRAKE] = flag(c.brake);
            tx[slot::RELEVITATE] = flag(false);
            tx[slot::SPEED_SETPOINT] = Some(c.speed_setpoint_rpm);
        }
        if let Some((alive, state)) = out.heartbeat {
            tx[slot::CONTROLLER_ALIVE] = Some(f64::from(alive));
            tx[slot::CONTROLLER_STATE] = Some(f64::from(ctrl_state(state) as u8));
        }
        if self.supervisor.heartbeat_stopped(now_s) {
            tx[slot::CONTROLLER_ALIVE] = None;
            tx[slot::CONTROLLER_STATE] = None;
        }
        // A new setpoint and a new heartbeat go out as the supervisor gives them.
        let both = [slot::SPEED_SETPOINT, slot::CONTROLLER_ALIVE];
        let urgent: &[usize] = match (out.command.is_some(), out.heartbeat.is_some()) {
            (true, true) => &both,
            (true, false) => &both[..1],
            (false, true) => &both[1..],
            (false, false) => &[],
        };
        let pending = &mut self.pending;
        self.schedule
            .due(self.wire, now_s, &self.tx, urgent, |i, frame| {
                pending.push((i, frame))
            });
    }

    async fn flush<L: Link>(&mut self, link: &L) -> std::io::Result<()> {
        let mut pending = std::mem::take(&mut self.pending);
        let mut result = Ok(());
        for (message, frame) in pending.drain(..) {
            if result.is_err() {
                self.frames.tx_errors += 1;
                continue;
            }
            match link.send(&frame).await {
                Ok(()) => self.frames.sent(&self.wire.messages()[message].layout.name),
                Err(e) => {
                    self.frames.tx_errors += 1;
                    result = Err(e);
                }
            }
        }
        self.pending = pending;
        result
    }
}

/// Runs `supervisor` on `transport` until `stop` completes. A failed link is opened again
/// with exponential backoff (50 ms doubling to 2 s).
pub async fn run_controller<T: Transport>(
    transport: &T,
    wire: &Wire,
    supervisor: Supervisor,
    stop: impl Future<Output = ()>,
) -> ControllerReport {
    let mut e = Endpoint {
        wire,
        supervisor,
        frames: FrameCounters::default(),
        sequences: Sequences::new(wire),
        schedule: Schedule::new(wire, Direction::Receive),
        rx: [None; SLOTS],
        tx: [None; SLOTS],
        feedback: Feedback {
            power_good: true,
            ..Feedback::default()
        },
        feedback_count: 0,
        pending: Vec::with_capacity(16),
        started: tokio::time::Instant::now(),
        emulator_state: None,
    };
    let mut link_figures = LinkFigures::default();
    let mut backoff = Duration::from_millis(50);
    tokio::pin!(stop);
    'open: loop {
        let link = match transport.open() {
            Ok(l) => l,
            Err(err) => {
                link_figures.failures += 1;
                link_figures.last_error = Some(err.to_string());
                tokio::select! {
                    _ = &mut stop => break 'open,
                    _ = tokio::time::sleep(backoff) => {}
                }
                backoff = (backoff * 2).min(Duration::from_secs(2));
                continue;
            }
        };
        link_figures.opened += 1;
        link_figures.up_at_end = true;
        backoff = Duration::from_millis(50);
        let mut tick = tokio::time::interval(POLL_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let failure = loop {
            tokio::select! {
                biased;
                _ = &mut stop => {
                    // Take in what is already on the bus, so the counts of both ends agree.
                    while let Ok(Ok(frame)) =
                        tokio::time::timeout(DRAIN_WAIT, link.recv()).await
                    {
                        e.on_rx(&frame);
                    }
                    break None;
                }
                r = link.recv() => match r {
                    Ok(frame) => {
                        e.on_rx(&frame);
                        if let Err(err) = drain(&link, |f| e.on_rx(f)) {
                            break Some(err);
                        }
                        if let Err(err) = e.flush(&link).await {
                            break Some(err);
                        }
                    }
                    Err(err) => break Some(err),
                },
                _ = tick.tick() => {
                    let out = e.supervisor.poll(e.now_s());
                    e.queue(&out);
                    if let Err(err) = e.flush(&link).await {
                        break Some(err);
                    }
                }
            }
        };
        let Some(err) = failure else {
            break 'open;
        };
        link_figures.up_at_end = false;
        link_figures.failures += 1;
        link_figures.last_error = Some(err.to_string());
        drop(link);
        tokio::select! {
            _ = &mut stop => break 'open,
            _ = tokio::time::sleep(backoff) => {}
        }
    }
    ControllerReport {
        bus: transport.name().to_string(),
        frames: e.frames,
        link: link_figures,
        drops: e.supervisor.drops().to_vec(),
        state: e.supervisor.state(),
        feedback: e.feedback_count,
        emulator_state: e.emulator_state,
    }
}
