//! The reference AMB supervisor's logic, free of transport and clock: what it does on each
//! feedback it receives and when its periodic messages are due. The CAN side (frames, the
//! bridge) feeds it decoded feedback and sends what it returns.
//!
//! Power-loss logic: when power-good falls it requests a shutdown for power loss, disables the
//! amplifiers and the levitation loop and applies the brake (all in the reply to that very
//! feedback, so its latency is the feedback period plus the transport); it counts each drop (a
//! contact after a power loss) with the damage the emulator reports for it. It fails safe the
//! same way, with a shutdown for a fault, when the rotor touches down while it should be
//! levitated (once it has been seen levitated: lifting off the bearings takes a while), or when
//! the feedback stops for longer than its timeout. When power-good returns
//! it levitates and spins up again. A [`Fault`] makes it misbehave on purpose so that scenario
//! tests are seen to fail when they should.

use serde::Serialize;

use crate::can::ShutdownReason;

/// A deliberate misbehaviour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Fault {
    /// Behave.
    None,
    /// Never request a shutdown.
    NoShutdown,
    /// Request it this much after power-good falls.
    LateShutdown {
        /// The delay.
        delay_ms: f64,
    },
    /// Stop sending heartbeats from this time on.
    StoppedHeartbeat {
        /// When.
        after_s: f64,
    },
}

/// The supervisor's state, as its heartbeat reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SupervisorState {
    /// Waiting for the first feedback.
    Init,
    /// Levitating and driving.
    Levitating,
    /// Power lost: shutdown requested, waiting for the rotor to stop.
    ShuttingDown,
    /// The rotor is at rest.
    Stopped,
}

/// What the emulator last said (decoded feedback).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Feedback {
    /// Supervisor's own clock at reception.
    pub time_s: f64,
    /// Power-good of the bus.
    pub power_good: bool,
    /// Contact at either auxiliary bearing.
    pub contact: bool,
    /// Rotor speed.
    pub speed_rpm: f64,
    /// Damage of the current drop (Miner fraction), if the emulator reported one.
    pub drop_damage: Option<f64>,
}

/// A command message to send.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CommandOut {
    /// Levitation loop enabled.
    pub levitation_enable: bool,
    /// Amplifiers enabled.
    pub amplifier_enable: bool,
    /// Brake applied.
    pub brake: bool,
    /// Speed setpoint.
    pub speed_setpoint_rpm: f64,
}

/// How long the rotor must be seen off its bearings, after levitation is commanded, before a
/// touchdown counts as unexpected: a rotor lifting off still bounces for a few tens of ms.
pub const ARM_AFTER_S: f64 = 0.05;

/// What to send now.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outgoing {
    /// A command message (periodic, and at once on a change).
    pub command: Option<CommandOut>,
    /// A shutdown request, with its reason.
    pub shutdown: Option<ShutdownReason>,
    /// A heartbeat with its alive counter and state.
    pub heartbeat: Option<(u8, SupervisorState)>,
}

/// What made the supervisor shut the machine down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropCause {
    /// Power-good fell.
    PowerLoss,
    /// The rotor touched down while levitated and powered.
    Touchdown,
    /// No feedback for longer than the timeout.
    FeedbackLost,
}

/// One drop the supervisor counted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DropRecord {
    /// Why.
    pub cause: DropCause,
    /// When it saw the cause (its own clock).
    pub detected_s: f64,
    /// When it requested the shutdown.
    pub shutdown_s: Option<f64>,
    /// First contact it saw after the power loss.
    pub touchdown_s: Option<f64>,
    /// The damage the emulator reported for this drop (largest seen).
    pub damage: Option<f64>,
}

/// Timing of the periodic messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periods {
    /// CTRL_CMD period.
    pub command_s: f64,
    /// CTRL_HEARTBEAT period.
    pub heartbeat_s: f64,
    /// Feedback silence after which it shuts down for a fault.
    pub feedback_timeout_s: f64,
    /// Period of [`Supervisor::poll`], its own tick.
    pub poll_s: f64,
}

impl Default for Periods {
    /// The protocol's default rates (commands at 100 Hz, heartbeats at 10 Hz) and a feedback
    /// timeout of 20 ms (twenty 1 kHz feedback periods).
    fn default() -> Self {
        Self {
            command_s: 0.01,
            heartbeat_s: 0.1,
            feedback_timeout_s: 0.02,
            poll_s: 0.001,
        }
    }
}

/// The reference supervisor.
#[derive(Debug, Clone)]
pub struct Supervisor {
    fault: Fault,
    periods: Periods,
    speed_setpoint_rpm: f64,
    state: SupervisorState,
    command: CommandOut,
    next_command_s: f64,
    next_heartbeat_s: f64,
    alive: u8,
    pending_shutdown: Option<(f64, ShutdownReason)>,
    was_power_good: bool,
    last_feedback_s: Option<f64>,
    /// Its own ticks since the last feedback: the silence counts only while it runs, so a
    /// stall of the whole process (a VM descheduled) is not taken for a silent bus.
    polls_since_feedback: u32,
    /// The rotor has been seen levitated (no contact for [`ARM_AFTER_S`]) since levitation was
    /// last commanded: only then is a touchdown unexpected.
    armed: bool,
    /// Since when the feedback shows no contact while levitating.
    clear_since_s: Option<f64>,
    drops: Vec<DropRecord>,
}

impl Supervisor {
    /// A supervisor that levitates and drives at `speed_setpoint_rpm`.
    pub fn new(speed_setpoint_rpm: f64, periods: Periods, fault: Fault) -> Self {
        Self {
            fault,
            periods,
            speed_setpoint_rpm,
            state: SupervisorState::Init,
            command: CommandOut {
                levitation_enable: true,
                amplifier_enable: true,
                brake: false,
                speed_setpoint_rpm,
            },
            next_command_s: 0.0,
            next_heartbeat_s: 0.0,
            alive: 0,
            pending_shutdown: None,
            was_power_good: true,
            last_feedback_s: None,
            polls_since_feedback: 0,
            armed: false,
            clear_since_s: None,
            drops: Vec::new(),
        }
    }

    /// The state.
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// Whether its heartbeat has stopped by `now_s` (a [`Fault::StoppedHeartbeat`]).
    pub fn heartbeat_stopped(&self, now_s: f64) -> bool {
        matches!(self.fault, Fault::StoppedHeartbeat { after_s } if now_s >= after_s)
    }

    /// The drops counted so far.
    pub fn drops(&self) -> &[DropRecord] {
        &self.drops
    }

    /// Takes a feedback; returns what to send in reply (the power-loss reaction goes out here).
    pub fn on_feedback(&mut self, fb: &Feedback) -> Outgoing {
        if self.state == SupervisorState::Init {
            self.state = SupervisorState::Levitating;
        }
        self.last_feedback_s = Some(fb.time_s);
        self.polls_since_feedback = 0;
        let mut out = Outgoing::default();
        if self.was_power_good && !fb.power_good {
            out.command = Some(self.shut_down(fb.time_s, DropCause::PowerLoss));
        } else if self.state == SupervisorState::Levitating && fb.power_good && fb.contact {
            if self.armed {
                out.command = Some(self.shut_down(fb.time_s, DropCause::Touchdown));
            }
        } else if self.state == SupervisorState::Levitating && !fb.contact {
            let since = *self.clear_since_s.get_or_insert(fb.time_s);
            self.armed |= fb.time_s - since >= ARM_AFTER_S;
        }
        if fb.contact {
            self.clear_since_s = None;
        }
        if !self.was_power_good && fb.power_good && self.state != SupervisorState::Levitating {
            // Power back: levitate and spin up again.
            self.state = SupervisorState::Levitating;
            self.command = CommandOut {
                levitation_enable: true,
                amplifier_enable: true,
                brake: false,
                speed_setpoint_rpm: self.speed_setpoint_rpm,
            };
            out.command = Some(self.command);
        }
        self.was_power_good = fb.power_good;
        if let Some(d) = self
            .drops
            .last_mut()
            .filter(|_| self.state != SupervisorState::Levitating)
            && fb.contact
            && d.touchdown_s.is_none()
        {
            d.touchdown_s = Some(fb.time_s);
        }
        // The emulator's damage is its latest touchdown's, which closes as the rotor is
        // levitated again: the last drop's, whatever the state by then.
        if let (Some(d), Some(damage)) = (self.drops.last_mut(), fb.drop_damage) {
            d.damage = Some(d.damage.map_or(damage, |v: f64| v.max(damage)));
        }
        if self.state == SupervisorState::ShuttingDown && fb.speed_rpm < 1.0 {
            self.state = SupervisorState::Stopped;
        }
        let due = self.due(fb.time_s);
        Outgoing {
            command: out.command.or(due.command),
            shutdown: due.shutdown,
            heartbeat: due.heartbeat,
        }
    }

    /// Fails safe: counts a drop, disables levitation and amplifiers, brakes, and schedules
    /// the shutdown request as the fault allows. Returns the command to send at once.
    fn shut_down(&mut self, now_s: f64, cause: DropCause) -> CommandOut {
        self.drops.push(DropRecord {
            cause,
            detected_s: now_s,
            shutdown_s: None,
            touchdown_s: None,
            damage: None,
        });
        self.state = SupervisorState::ShuttingDown;
        self.armed = false;
        self.command = CommandOut {
            levitation_enable: false,
            amplifier_enable: false,
            brake: true,
            speed_setpoint_rpm: 0.0,
        };
        let reason = match cause {
            DropCause::PowerLoss => ShutdownReason::PowerLoss,
            DropCause::Touchdown | DropCause::FeedbackLost => ShutdownReason::Fault,
        };
        self.pending_shutdown = match self.fault {
            Fault::NoShutdown => None,
            Fault::LateShutdown { delay_ms } => Some((now_s + delay_ms * 1e-3, reason)),
            Fault::None | Fault::StoppedHeartbeat { .. } => Some((now_s, reason)),
        };
        self.command
    }

    /// Its tick, every [`Periods::poll_s`]: the feedback watchdog, then what is due at `now_s`
    /// (periodic messages, a delayed shutdown). The feedback counts as lost after
    /// `feedback_timeout_s` without any, of which it ran at least half.
    pub fn poll(&mut self, now_s: f64) -> Outgoing {
        self.polls_since_feedback = self.polls_since_feedback.saturating_add(1);
        let timeout_s = self.periods.feedback_timeout_s;
        let silent = self.last_feedback_s.is_some_and(|t| now_s - t > timeout_s)
            && f64::from(self.polls_since_feedback) * self.periods.poll_s >= 0.5 * timeout_s;
        let lost = (self.state == SupervisorState::Levitating && silent)
            .then(|| self.shut_down(now_s, DropCause::FeedbackLost));
        let due = self.due(now_s);
        Outgoing {
            command: lost.or(due.command),
            ..due
        }
    }

    /// What is due at `now_s`: periodic messages, a delayed shutdown.
    fn due(&mut self, now_s: f64) -> Outgoing {
        let mut out = Outgoing::default();
        if let Some((at, reason)) = self.pending_shutdown
            && now_s >= at
        {
            self.pending_shutdown = None;
            out.shutdown = Some(reason);
            if let Some(d) = self.drops.last_mut() {
                d.shutdown_s = Some(now_s);
            }
        }
        if out.command.is_some() || now_s >= self.next_command_s {
            self.next_command_s = now_s + self.periods.command_s;
            out.command = Some(self.command);
        }
        let heartbeat_alive = match self.fault {
            Fault::StoppedHeartbeat { after_s } => now_s < after_s,
            _ => true,
        };
        if heartbeat_alive && now_s >= self.next_heartbeat_s {
            self.next_heartbeat_s = now_s + self.periods.heartbeat_s;
            self.alive = self.alive.wrapping_add(1);
            out.heartbeat = Some((self.alive, self.state));
        }
        out
    }
}
