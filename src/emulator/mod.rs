//! The emulated machine as the solver thread runs it: the reduced model, the scenario's
//! timeline, controller commands, and the records that go out ([`record`]: state sample,
//! events, thermal samples). No threads, clocks or I/O here: [`Emulator::step`] is called by
//! the fixed-step loop of [`crate::runtime`], and what leaves goes through the [`Outbox`] the
//! caller provides.

pub mod record;
pub mod verdict;

use serde::Serialize;

use crate::can::ShutdownReason;
use crate::config::{HookQuantity, MachineConfig, TestHooks};
use crate::emulator::record::{Event, EventKind, StateSample, ThermalSample, flags};
use crate::model::thermal::BALLS;
use crate::scenario::{self, Scenario};
use crate::sim::reduced::{BEARINGS, Inputs, Options, Outputs, ReducedError, ReducedModel, State};
use crate::sim::reduced_fatigue::FatigueSample;
use crate::sim::trace::{BearingSample, DropEvent, DropSample, WhirlTracker};

/// One step as the inner-race fatigue count sees it: the touchdown it belongs to (numbered
/// from 0 in the run), if one is open, and the bearings' loads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FatigueStep {
    /// The open touchdown.
    pub touchdown: Option<u32>,
    /// Both bearings at the step's end.
    pub sample: FatigueSample,
}

/// A command from the controller side (the CAN bridge, a test), applied at the next step.
/// Logged as applied (`/ctrl/commands`), so a replay can apply it at the same step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum Command {
    /// Enable or disable the levitation loop.
    Levitation(bool),
    /// Enable or disable the amplifiers.
    Amplifiers(bool),
    /// Enable the drive toward a speed, or disable it (`None`).
    Drive(Option<f64>),
    /// Cut or restore mains power (a test's or an operator's hand on the switch).
    Mains(bool),
    /// The controller requests a shutdown (CTRL_SHUTDOWN).
    Shutdown(ShutdownReason),
    /// Apply or release the spindle brake.
    Brake(bool),
}

/// Where the emulator's records go. Implementations must not block or allocate.
pub trait Outbox {
    /// An event happened.
    fn event(&mut self, event: Event);
    /// The thermal network was updated.
    fn thermal(&mut self, sample: &ThermalSample);
}

/// One drop of a run, from power-good falling to the rotor levitated again.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DropRecord {
    /// When power-good fell.
    pub power_good_lost_s: f64,
    /// The first journal contact after it.
    pub touchdown_s: Option<f64>,
    /// The controller's first shutdown request after it.
    pub shutdown_s: Option<f64>,
    /// That request's reason.
    pub shutdown_reason: Option<ShutdownReason>,
    /// When the rotor was levitated again (power good, amplifiers on, no contact).
    pub relevitated_s: Option<f64>,
    /// Largest rotor–inner-race force of this drop.
    pub max_contact_force_n: f64,
    /// Inner-race fatigue damage of its touchdown (eq. 57), once counted (the run's
    /// [`fatigue::FatigueReport`]).
    pub damage: Option<f64>,
}

/// The figures of the drop in a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DropReport {
    /// When power was lost (first time), run time.
    pub power_loss_s: Option<f64>,
    /// First journal contact after power loss, run time.
    pub touchdown_time_s: Option<f64>,
    /// Largest rotor–inner-race normal force.
    pub max_contact_force_n: f64,
    /// Largest |journal| − clearance.
    pub max_penetration_um: f64,
    /// Backward whirl in the judged window (the last quarter of the time after power loss).
    pub backward_whirl: bool,
    /// Whirl speed over spin speed in that window.
    pub whirl_ratio: f64,
    /// Largest ball temperature rise.
    pub max_ball_temp_rise_c: f64,
    /// Spin speed at the end.
    pub final_spin_speed_rpm: f64,
    /// When the bus first fell below its undervoltage threshold.
    pub power_good_lost_s: Option<f64>,
    /// When the rotor first lost its support: mains lost or the amplifiers disabled.
    pub drop_start_s: Option<f64>,
    /// When the first injected CAN silence started.
    pub can_silence_s: Option<f64>,
    /// When the controller first requested a shutdown.
    pub shutdown_s: Option<f64>,
    /// Its reason.
    pub shutdown_reason: Option<ShutdownReason>,
    /// Shutdown request after power-good fell, in milliseconds.
    pub shutdown_latency_ms: Option<f64>,
    /// Longest gap between the controller's heartbeats (from the CAN bridge; injected losses
    /// excluded); `None` without a bridge or without a heartbeat.
    pub controller_heartbeat_max_gap_ms: Option<f64>,
    /// Times the controller's heartbeat timed out (from the CAN bridge).
    pub controller_heartbeat_timeouts: u32,
    /// Times a received message of the signal map was silent past its timeout (from the CAN
    /// bridge), over all such messages.
    pub controller_rx_timeouts: u32,
    /// Every drop of the run (one per power-good loss), in order.
    pub drops: Vec<DropRecord>,
}

/// The position sensors' reading as the controller is told it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SensorMode {
    /// The truth.
    True,
    /// Frozen at this reading.
    Stuck([[f64; 2]; BEARINGS]),
    /// The truth plus uniform noise of this amplitude.
    Noisy { amplitude_m: f64 },
}

/// Injected faults in force, each until its end time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Injections {
    sensor: SensorMode,
    sensor_until_s: f64,
    can_silent_until_s: Option<f64>,
    heartbeat_dropped_until_s: Option<f64>,
}

/// Uniform in [-1, 1) from `key`, for seeded sensor noise that is the same in every run.
fn unit_noise(key: u64) -> f64 {
    2.0 * crate::rng::SplitMix64::new(key).next_unit() - 1.0
}

/// The emulated machine.
pub struct Emulator {
    model: ReducedModel,
    state: State,
    inputs: Inputs,
    timeline: Vec<scenario::TimedEvent>,
    next_event: usize,
    out: Outputs,
    sample: StateSample,
    tracker: WhirlTracker,
    drop_sample: DropSample,
    drop_events: Vec<DropEvent>,
    whirl: bool,
    power_loss_s: Option<f64>,
    power_good: bool,
    power_good_lost_s: Option<f64>,
    shutdown: Option<(f64, ShutdownReason)>,
    drop_start_s: Option<f64>,
    can_silence_s: Option<f64>,
    injections: Injections,
    /// Preallocated for every power loss of the timeline: pushing never allocates.
    drops: Vec<DropRecord>,
    /// Touchdowns so far: each from a first contact off the bearings to re-levitation (what
    /// the fatigue count calls a drop, power lost or not).
    touchdowns: u32,
    touchdown_open: bool,
    brake: bool,
    steps: u64,
    /// The faults still to inject (a hook that fires once is cleared).
    hooks: TestHooks,
}

/// Errors of the emulator: its real-time model could not be built, or stopped the run.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The reduced model (its message names the quantity, the body and the time).
    #[error(transparent)]
    Model(#[from] ReducedError),
}

impl Emulator {
    /// The machine of `config` levitated at the scenario's initial speed (the drive holding it),
    /// its timeline loaded. Builds the damper table: call before the real-time loop.
    pub fn new(config: &MachineConfig, scenario: &Scenario) -> Result<Self, EmulatorError> {
        let options = Options::from_config(config);
        let mut model = ReducedModel::new(config, &options)?;
        let speed_rpm = scenario
            .initial_speed_rpm
            .unwrap_or(config.rotor.drop_speed_rpm);
        let speed_rad_s = crate::model::rpm_to_rad_s(speed_rpm);
        let state = model.levitated(speed_rad_s)?;
        let steps = (scenario.duration_s / options.step_s).round() as u64;
        let loss = scenario.power_loss_s().unwrap_or(0.0);
        let window_start = loss + (scenario.duration_s - loss) * 0.75;
        let drop_sample = DropSample {
            bearings: vec![BearingSample::default(); BEARINGS],
            ..DropSample::default()
        };
        let mut emulator = Self {
            model,
            state,
            inputs: Inputs::levitating(speed_rad_s),
            timeline: scenario.events.clone(),
            next_event: 0,
            out: Outputs::default(),
            sample: StateSample::default(),
            tracker: WhirlTracker::new(BEARINGS, window_start),
            drop_sample,
            drop_events: Vec::with_capacity(2 * BEARINGS),
            whirl: false,
            power_loss_s: None,
            power_good: true,
            power_good_lost_s: None,
            shutdown: None,
            drop_start_s: None,
            can_silence_s: None,
            injections: Injections {
                sensor: SensorMode::True,
                sensor_until_s: 0.0,
                can_silent_until_s: None,
                heartbeat_dropped_until_s: None,
            },
            drops: Vec::with_capacity(
                8 + scenario
                    .events
                    .iter()
                    .filter(|e| e.kind == scenario::Injection::PowerLoss)
                    .count(),
            ),
            touchdowns: 0,
            touchdown_open: false,
            brake: false,
            steps,
            hooks: config.test_hooks,
        };
        emulator.fill_sample();
        Ok(emulator)
    }

    /// Steps the scenario lasts.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The model's step.
    pub fn step_s(&self) -> f64 {
        self.model.step_s()
    }

    /// The latest state sample.
    pub fn sample(&self) -> &StateSample {
        &self.sample
    }

    /// Ambient temperature of the thermal network.
    pub fn ambient_c(&self) -> f64 {
        self.model.ambient_c()
    }

    /// The model state (for tests and replay).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Applies a command now.
    pub fn command(&mut self, command: Command, outbox: &mut impl Outbox) {
        let t = self.state.time_s;
        let mut note = |kind| {
            outbox.event(Event {
                sim_time_s: t,
                kind,
                bearing: None,
                value: None,
            })
        };
        match command {
            Command::Levitation(on) => self.inputs.levitation_enabled = on,
            Command::Amplifiers(on) => {
                if !on {
                    self.drop_start_s.get_or_insert(t);
                }
                if on != self.inputs.amplifiers_enabled {
                    note(if on {
                        EventKind::AmplifiersEnabled
                    } else {
                        EventKind::AmplifiersDisabled
                    });
                }
                self.inputs.amplifiers_enabled = on;
            }
            Command::Drive(target) => {
                self.inputs.drive_enabled = target.is_some();
                if let Some(v) = target {
                    self.inputs.speed_setpoint_rad_s = v;
                }
            }
            Command::Mains(on) => {
                if on != self.inputs.powered {
                    note(if on {
                        EventKind::PowerRestore
                    } else {
                        EventKind::PowerLoss
                    });
                    if !on && self.power_loss_s.is_none() {
                        self.power_loss_s = Some(t);
                    }
                    if !on {
                        self.drop_start_s.get_or_insert(t);
                    }
                }
                self.inputs.powered = on;
            }
            Command::Shutdown(reason) => {
                if self.shutdown.is_none() {
                    self.shutdown = Some((t, reason));
                }
                if let Some(d) = self.drops.last_mut()
                    && d.shutdown_s.is_none()
                {
                    d.shutdown_s = Some(t);
                    d.shutdown_reason = Some(reason);
                }
                outbox.event(Event {
                    sim_time_s: t,
                    kind: EventKind::ShutdownRequested,
                    bearing: None,
                    value: Some(f64::from(reason as u8)),
                });
            }
            Command::Brake(on) => {
                if on != self.brake {
                    note(EventKind::Command);
                }
                self.brake = on;
                self.inputs.brake = on;
            }
        }
    }

    /// One step: the timeline's due events, the model, the observers. Allocation-free.
    pub fn step(&mut self, outbox: &mut impl Outbox) -> Result<(), EmulatorError> {
        let now = self.state.time_s + 0.5 * self.model.step_s();
        while let Some(e) = self.timeline.get(self.next_event).copied() {
            if e.at_s > now {
                break;
            }
            self.next_event += 1;
            let command = match e.kind {
                scenario::Injection::PowerLoss => Command::Mains(false),
                scenario::Injection::PowerRestore => Command::Mains(true),
                scenario::Injection::AmplifierTrip => Command::Amplifiers(false),
                scenario::Injection::AmplifierReset => Command::Amplifiers(true),
                scenario::Injection::SpinTo => {
                    Command::Drive(e.speed_rpm.map(crate::model::rpm_to_rad_s))
                }
                _ => {
                    self.inject(&e, outbox);
                    continue;
                }
            };
            self.command(command, outbox);
        }
        self.end_injections(now, outbox);
        self.apply_test_hooks(now);
        if let Err(e) = self
            .model
            .step(&mut self.state, &self.inputs, &mut self.out)
        {
            let bearing = e.body().and_then(|b| b.bearing());
            self.halt(EventKind::ModelFault, bearing, None, outbox);
            return Err(e.into());
        }
        if self.state.thermal_steps == 0 {
            let mut t = ThermalSample {
                sim_time_s: self.state.time_s,
                ..ThermalSample::default()
            };
            for (b, bs) in self.state.bearings.iter().enumerate() {
                t.temperatures_c[b] = bs.temperatures_c;
            }
            outbox.thermal(&t);
        }
        if self.power_good && !self.out.power_good {
            self.power_good_lost_s.get_or_insert(self.state.time_s);
            // Within the capacity reserved for the timeline's power losses; past it (losses
            // from outside the timeline), the drop is not recorded rather than allocate.
            if self.drops.len() < self.drops.capacity() {
                self.drops.push(DropRecord {
                    power_good_lost_s: self.state.time_s,
                    ..DropRecord::default()
                });
            }
            outbox.event(Event {
                sim_time_s: self.state.time_s,
                kind: EventKind::PowerGoodLost,
                bearing: None,
                value: None,
            });
        }
        if !self.power_good && self.out.power_good {
            outbox.event(Event {
                sim_time_s: self.state.time_s,
                kind: EventKind::PowerGoodRestored,
                bearing: None,
                value: None,
            });
        }
        self.power_good = self.out.power_good;
        self.observe(outbox);
        self.fill_sample();
        let relevitated = self.relevitated();
        self.track_drop(relevitated);
        self.track_touchdown(relevitated);
        Ok(())
    }

    /// What the inner-race fatigue count needs of the step just taken.
    pub fn fatigue_step(&self) -> FatigueStep {
        FatigueStep {
            touchdown: self.touchdown_open.then(|| self.touchdowns - 1),
            sample: FatigueSample::of(&self.state, &self.out),
        }
    }

    /// Levitated again after a touchdown: power good, amplifiers and levitation on, both
    /// journals off their bearings and within half the clearance of the centre.
    fn relevitated(&self) -> bool {
        let s = &self.sample;
        s.contact_force_n.iter().all(|&f| f == 0.0)
            && self.out.power_good
            && self.inputs.amplifiers_enabled
            && self.inputs.levitation_enabled
            && s.orbit_radius_m
                .iter()
                .all(|&r| r < 0.5 * self.model.clearance_m())
    }

    /// Opens a touchdown at the first contact off the bearings, closes it at re-levitation.
    fn track_touchdown(&mut self, relevitated: bool) {
        if self.touchdown_open {
            self.touchdown_open = !relevitated;
        } else if self.sample.contact_force_n.iter().any(|&f| f > 0.0) {
            self.touchdown_open = true;
            self.touchdowns += 1;
        }
    }

    /// Ends the run on a fault: the sample becomes the state as the fault left it, flagged
    /// [`flags::FAULT`] (the last one the run sends), and the fault is logged as an event.
    pub fn halt(
        &mut self,
        kind: EventKind,
        bearing: Option<usize>,
        value: Option<f64>,
        outbox: &mut impl Outbox,
    ) {
        self.fill_sample();
        self.sample.flags |= flags::FAULT;
        outbox.event(Event {
            sim_time_s: self.state.time_s,
            kind,
            bearing: bearing.and_then(|b| u8::try_from(b).ok()),
            value,
        });
    }

    /// The `[test_hooks]` faults due at the step whose middle is `now_s`.
    fn apply_test_hooks(&mut self, now_s: f64) {
        if let Some(h) = self.hooks.non_finite.filter(|h| h.at_s <= now_s) {
            self.hooks.non_finite = None;
            let v = h.value.value();
            let b = h.bearing.index();
            let st = &mut self.state;
            match h.quantity {
                HookQuantity::JournalDisplacement => self.model.displace_journal(st, b, [v, 0.0]),
                HookQuantity::RotorSpinSpeed => st.spin_speed_rad_s = v,
                HookQuantity::InnerRaceSpeed => st.bearings[b].inner_speed_rad_s = v,
                HookQuantity::OuterRacePosition => st.bearings[b].outer_xy_m[0] = v,
                HookQuantity::BallTemperature => st.bearings[b].temperatures_c[BALLS] = v,
                HookQuantity::AmbCurrent => st.amb[b][0].current_a = v,
                HookQuantity::BusVoltage => st.bus.voltage_v = v,
            }
        }
        if let Some(h) = self.hooks.penetration_push.filter(|h| h.at_s <= now_s) {
            let b = h.bearing.index();
            self.model
                .displace_journal(&mut self.state, b, [0.0, -h.push_m]);
        }
    }

    /// The current drop's touchdown, peak force and re-levitation, from the step's sample.
    fn track_drop(&mut self, relevitated: bool) {
        let s = &self.sample;
        let Some(d) = self.drops.last_mut().filter(|d| d.relevitated_s.is_none()) else {
            return;
        };
        let t = s.sim_time_s;
        let force = s.contact_force_n.iter().copied().fold(0.0, f64::max);
        d.max_contact_force_n = d.max_contact_force_n.max(force);
        if force > 0.0 && d.touchdown_s.is_none() {
            d.touchdown_s = Some(t);
        }
        if d.touchdown_s.is_some() && relevitated {
            d.relevitated_s = Some(t);
        }
    }

    /// Starts an injected fault of the timeline.
    fn inject(&mut self, e: &scenario::TimedEvent, outbox: &mut impl Outbox) {
        let t = self.state.time_s;
        let until_s = e.at_s + e.duration_s.unwrap_or(0.0);
        let inj = &mut self.injections;
        let (kind, value) = match e.kind {
            scenario::Injection::SensorStuck => {
                inj.sensor = SensorMode::Stuck(self.sample.sensor_xy_m);
                inj.sensor_until_s = until_s;
                (EventKind::SensorStuck, None)
            }
            scenario::Injection::SensorNoise => {
                let amplitude_um = e.amplitude_um.unwrap_or(0.0);
                inj.sensor = SensorMode::Noisy {
                    amplitude_m: amplitude_um * 1e-6,
                };
                inj.sensor_until_s = until_s;
                (EventKind::SensorNoise, Some(amplitude_um))
            }
            scenario::Injection::CanSilence => {
                inj.can_silent_until_s = Some(until_s);
                self.can_silence_s.get_or_insert(t);
                (EventKind::CanSilence, None)
            }
            scenario::Injection::HeartbeatLoss => {
                inj.heartbeat_dropped_until_s = Some(until_s);
                (EventKind::HeartbeatLoss, None)
            }
            // Commands, handled by the caller.
            _ => return,
        };
        outbox.event(Event {
            sim_time_s: t,
            kind,
            bearing: None,
            value,
        });
    }

    /// Ends the injected faults whose time is up (at the step whose middle passes it).
    fn end_injections(&mut self, now_s: f64, outbox: &mut impl Outbox) {
        let inj = &mut self.injections;
        let mut ended = 0;
        if inj.sensor != SensorMode::True && inj.sensor_until_s <= now_s {
            inj.sensor = SensorMode::True;
            ended += 1;
        }
        for until in [
            &mut inj.can_silent_until_s,
            &mut inj.heartbeat_dropped_until_s,
        ] {
            if until.is_some_and(|u| u <= now_s) {
                *until = None;
                ended += 1;
            }
        }
        for _ in 0..ended {
            outbox.event(Event {
                sim_time_s: self.state.time_s,
                kind: EventKind::InjectedFaultEnd,
                bearing: None,
                value: None,
            });
        }
    }

    /// The whirl tracker and its events.
    fn observe(&mut self, outbox: &mut impl Outbox) {
        // Contact before power loss (a levitated rotor brushing) counts as well.
        self.model
            .observe(&self.state, &self.out, &mut self.drop_sample);
        self.drop_events.clear();
        self.tracker.push(&self.drop_sample, &mut self.drop_events);
        for e in &self.drop_events {
            let (kind, bearing, force) = match *e {
                DropEvent::FirstContact { bearing, .. } => (
                    EventKind::FirstContact,
                    bearing,
                    Some(self.out.bearings[bearing].peak_contact_force_n),
                ),
                DropEvent::WhirlOnset { bearing, .. } => {
                    self.whirl = true;
                    (EventKind::WhirlOnset, bearing, None)
                }
            };
            outbox.event(Event {
                sim_time_s: self.state.time_s,
                kind,
                bearing: u8::try_from(bearing).ok(),
                value: force,
            });
        }
    }

    fn fill_sample(&mut self) {
        let s = &mut self.sample;
        let st = &self.state;
        let o = &self.out;
        s.step = st.step;
        s.sim_time_s = st.time_s;
        s.spin_speed_rad_s = st.spin_speed_rad_s;
        s.spin_angle_rad = st.spin_angle_rad;
        s.amb_xy_m = o.amb_xy_m;
        s.sensor_xy_m = match self.injections.sensor {
            SensorMode::True => o.amb_xy_m,
            SensorMode::Stuck(xy) => xy,
            SensorMode::Noisy { amplitude_m } => std::array::from_fn(|b| {
                std::array::from_fn(|axis| {
                    let key = (st.step << 2) | ((b as u64) << 1) | axis as u64;
                    o.amb_xy_m[b][axis] + amplitude_m * unit_noise(key)
                })
            }),
        };
        s.amb_force_n = o.amb_force_n;
        s.bus_voltage_v = st.bus.voltage_v;
        s.substeps = o.substeps;
        let mut f = 0;
        for b in 0..BEARINGS {
            let ob = &o.bearings[b];
            let j = self.model.journal_xy_m(st, b);
            s.journal_xy_m[b] = j;
            s.orbit_radius_m[b] = j[0].hypot(j[1]);
            s.orbit_angle_rad[b] = self.tracker.orbit_angle_rad(b);
            s.penetration_m[b] = s.orbit_radius_m[b] - self.model.clearance_m();
            s.contact_force_n[b] = ob.contact_force_n;
            s.friction_force_n[b] = ob.friction_force_n;
            s.slip_m_s[b] = ob.slip_m_s;
            s.inner_speed_rad_s[b] = st.bearings[b].inner_speed_rad_s;
            s.outer_xy_m[b] = st.bearings[b].outer_xy_m;
            s.sfd_force_n[b] = ob.sfd_force_n;
            s.ball_temperature_rise_c[b] = self.model.ball_temperature_rise_c(st, b);
            s.amb_current_a[b] = [st.amb[b][0].current_a, st.amb[b][1].current_a];
            if ob.contact_force_n > 0.0 {
                f |= if b == 0 {
                    flags::CONTACT_A
                } else {
                    flags::CONTACT_B
                };
            }
        }
        if self.inputs.powered {
            f |= flags::POWERED;
        }
        if o.power_good || st.step == 0 {
            f |= flags::POWER_GOOD;
        }
        if self.inputs.amplifiers_enabled {
            f |= flags::AMPLIFIERS_ENABLED;
        }
        if self.inputs.levitation_enabled {
            f |= flags::LEVITATION_ENABLED;
        }
        if self.whirl {
            f |= flags::BACKWARD_WHIRL;
        }
        if self.injections.sensor != SensorMode::True {
            f |= flags::SENSOR_FAULT;
        }
        if self.injections.can_silent_until_s.is_some() {
            f |= flags::CAN_SILENT;
        }
        if self.injections.heartbeat_dropped_until_s.is_some() {
            f |= flags::HEARTBEAT_DROPPED;
        }
        s.flags = f;
    }

    /// The drop's figures so far.
    pub fn report(&self) -> DropReport {
        let summary = self.tracker.finish(&self.drop_sample, self.state.step);
        let start = self.drop_start_s;
        DropReport {
            power_loss_s: self.power_loss_s,
            touchdown_time_s: summary
                .first_contact_s
                .iter()
                .flatten()
                .copied()
                .filter(|&t| start.is_some_and(|s| t >= s))
                .reduce(f64::min),
            max_contact_force_n: summary.max_contact_force_n,
            max_penetration_um: summary.max_penetration_um,
            backward_whirl: summary.backward_whirl,
            whirl_ratio: summary.whirl_ratio,
            max_ball_temp_rise_c: summary.max_ball_temp_rise_c,
            final_spin_speed_rpm: summary.final_spin_speed_rpm,
            power_good_lost_s: self.power_good_lost_s,
            drop_start_s: start,
            can_silence_s: self.can_silence_s,
            shutdown_s: self.shutdown.map(|s| s.0),
            shutdown_reason: self.shutdown.map(|s| s.1),
            shutdown_latency_ms: match (self.power_good_lost_s, self.shutdown) {
                (Some(lost), Some((at, _))) if at >= lost => Some((at - lost) * 1e3),
                _ => None,
            },
            controller_heartbeat_max_gap_ms: None,
            controller_heartbeat_timeouts: 0,
            controller_rx_timeouts: 0,
            drops: self.drops.clone(),
        }
    }
}
