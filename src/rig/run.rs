//! The reference supervisor on a CAN bus: decodes the emulator's feedback into [`Feedback`],
//! runs the [`Supervisor`] on it and on a 1 ms tick, and sends what it returns. Same
//! [`Transport`]s as the bridge: a SocketCAN interface, or the in-process loopback bus.

use std::future::Future;
use std::time::Duration;

use serde::Serialize;

use super::controller::{DropRecord, Feedback, Outgoing, Supervisor, SupervisorState};
use crate::can::counters::{FrameCounters, LinkFigures};
use crate::can::transport::{Link, Transport};
use crate::can::transport::{POLL_PERIOD, drain};
use crate::can::{
    CounterTracker, CtrlCmd, CtrlHeartbeat, CtrlShutdown, CtrlState, EmuState, Frame, Message,
    MessageKind, Protocol,
};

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
    protocol: &'a Protocol,
    supervisor: Supervisor,
    frames: FrameCounters,
    tracker: CounterTracker,
    counters: [u8; MessageKind::ALL.len()],
    feedback: Feedback,
    feedback_count: u64,
    pending: Vec<(MessageKind, Frame)>,
    started: tokio::time::Instant,
    emulator_state: Option<EmuState>,
}

impl Endpoint<'_> {
    fn now_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn on_rx(&mut self, frame: &Frame) {
        let Ok((decoded, _)) = self
            .frames
            .received(self.protocol, frame, &mut self.tracker)
        else {
            return;
        };
        let now_s = self.now_s();
        let fb = &mut self.feedback;
        match decoded.message {
            Message::EmuPower(p) => fb.power_good = p.power_good,
            Message::EmuTouchdown(t) => fb.contact = t.contact_a || t.contact_b,
            Message::EmuSpeed(s) => fb.speed_rpm = s.speed_rpm,
            Message::EmuAbDamage(d) => fb.drop_damage = Some(d.drop_damage_fraction),
            Message::EmuHeartbeat(h) => {
                self.emulator_state = Some(h.state);
                return;
            }
            Message::EmuPos(_) | Message::EmuAbHealth(_) => return,
            Message::CtrlCmd(_) | Message::CtrlShutdown(_) | Message::CtrlHeartbeat(_) => {
                self.frames.bad.wrong_direction += 1;
                return;
            }
        }
        fb.time_s = now_s;
        self.feedback_count += 1;
        let out = self.supervisor.on_feedback(&self.feedback);
        self.feedback.drop_damage = None;
        self.queue(&out);
    }

    fn queue(&mut self, out: &Outgoing) {
        let mut push = |message: Message| {
            let kind = message.kind();
            let counter = &mut self.counters[kind as usize];
            let frame = message.encode(*counter, self.protocol).frame;
            *counter = counter.wrapping_add(1) & 0xF;
            self.pending.push((kind, frame));
        };
        if let Some(reason) = out.shutdown {
            push(Message::CtrlShutdown(CtrlShutdown {
                request: true,
                reason,
            }));
        }
        if let Some(c) = out.command {
            push(Message::CtrlCmd(CtrlCmd {
                levitation_enable: c.levitation_enable,
                amplifier_enable: c.amplifier_enable,
                brake: c.brake,
                relevitate_request: false,
                speed_setpoint_rpm: c.speed_setpoint_rpm,
            }));
        }
        if let Some((alive, state)) = out.heartbeat {
            push(Message::CtrlHeartbeat(CtrlHeartbeat {
                alive,
                state: ctrl_state(state),
            }));
        }
    }

    async fn flush<L: Link>(&mut self, link: &L) -> std::io::Result<()> {
        let mut pending = std::mem::take(&mut self.pending);
        let mut result = Ok(());
        for (kind, frame) in pending.drain(..) {
            if result.is_err() {
                self.frames.tx_errors += 1;
                continue;
            }
            match link.send(&frame).await {
                Ok(()) => self.frames.sent(kind),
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
    protocol: &Protocol,
    supervisor: Supervisor,
    stop: impl Future<Output = ()>,
) -> ControllerReport {
    let mut e = Endpoint {
        protocol,
        supervisor,
        frames: FrameCounters::default(),
        tracker: CounterTracker::new(),
        counters: [0; MessageKind::ALL.len()],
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
