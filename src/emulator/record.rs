//! The fixed-size records the emulator emits: the state sample (published over shared memory
//! and logged), thermal samples, events, and the log's records (with the loop's step timing,
//! CAN frames and applied commands). All are `Copy` and free of pointers, so pushing them into a
//! bounded queue or a shared-memory slot never allocates.

use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use super::Command;
use crate::can::record::CanRecord;
use crate::rt::timing::StepTiming;
use crate::sim::reduced::BEARINGS;

/// Emulator state flags (bits of [`StateSample::flags`]).
pub mod flags {
    /// Mains power present.
    pub const POWERED: u32 = 1 << 0;
    /// The DC bus is above its undervoltage threshold.
    pub const POWER_GOOD: u32 = 1 << 1;
    /// The amplifiers are enabled by the controller.
    pub const AMPLIFIERS_ENABLED: u32 = 1 << 2;
    /// Journal A in contact with its inner race.
    pub const CONTACT_A: u32 = 1 << 3;
    /// Journal B in contact with its inner race.
    pub const CONTACT_B: u32 = 1 << 4;
    /// The whirl detector sees backward whirl at either bearing.
    pub const BACKWARD_WHIRL: u32 = 1 << 5;
    /// The levitation loop is enabled.
    pub const LEVITATION_ENABLED: u32 = 1 << 6;
    /// Injected CAN silence: the bridge sends no feedback.
    pub const CAN_SILENT: u32 = 1 << 7;
    /// Injected heartbeat loss: the bridge discards the controller's heartbeats.
    pub const HEARTBEAT_DROPPED: u32 = 1 << 8;
    /// Injected sensor fault: [`super::StateSample::sensor_xy_m`] is stuck or noisy.
    pub const SENSOR_FAULT: u32 = 1 << 9;
    /// The run stopped on a fault (the model's or the loop's): the last sample of the run.
    pub const FAULT: u32 = 1 << 10;
}

/// One instant of the emulated machine, as the solver publishes it. `repr(C)`, fixed size.
/// Its iceoryx2 type name carries a layout version: bump it when a field changes, so an old
/// monitor refuses a new emulator's service instead of misreading it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, ZeroCopySend)]
#[type_name("touchdown::StateSample/2")]
pub struct StateSample {
    /// Solver step index.
    pub step: u64,
    /// Simulated time since the start of the run.
    pub sim_time_s: f64,
    /// Rotor spin speed.
    pub spin_speed_rad_s: f64,
    /// Rotor spin angle (wrapped to [0, 2π)).
    pub spin_angle_rad: f64,
    /// Journal centre at each auxiliary bearing, housing frame.
    pub journal_xy_m: [[f64; 2]; BEARINGS],
    /// Journal displacement at each magnetic bearing (what its position sensor reads).
    pub amb_xy_m: [[f64; 2]; BEARINGS],
    /// What the controller is told the position sensors read (`EMU_POS_A/B`): `amb_xy_m`, or
    /// the scenario's stuck or noisy reading.
    pub sensor_xy_m: [[f64; 2]; BEARINGS],
    /// Coil control current of each magnetic bearing axis.
    pub amb_current_a: [[f64; 2]; BEARINGS],
    /// Force of each magnetic bearing on the rotor.
    pub amb_force_n: [[f64; 2]; BEARINGS],
    /// Journal orbit radius |r| at each auxiliary bearing.
    pub orbit_radius_m: [f64; BEARINGS],
    /// The journal's orbit angle unwrapped since the run began (the whirl tracker's,
    /// [`crate::sim::trace::WhirlTracker::orbit_angle_rad`]): its slope is the whirl speed.
    pub orbit_angle_rad: [f64; BEARINGS],
    /// |r| − clearance (positive in contact).
    pub penetration_m: [f64; BEARINGS],
    /// Rotor–inner-race normal force.
    pub contact_force_n: [f64; BEARINGS],
    /// Friction force at that contact.
    pub friction_force_n: [f64; BEARINGS],
    /// Slip velocity of the journal surface over the inner race.
    pub slip_m_s: [f64; BEARINGS],
    /// Inner-race spin speed.
    pub inner_speed_rad_s: [f64; BEARINGS],
    /// Outer-race centre.
    pub outer_xy_m: [[f64; 2]; BEARINGS],
    /// Damper film force on the outer race (zero without a damper).
    pub sfd_force_n: [[f64; 2]; BEARINGS],
    /// Ball temperature over ambient.
    pub ball_temperature_rise_c: [f64; BEARINGS],
    /// DC bus voltage.
    pub bus_voltage_v: f64,
    /// Bits of [`flags`].
    pub flags: u32,
    /// Internal substeps taken in this step.
    pub substeps: u32,
}

/// The thermal network of both bearings, sampled at its own (slower) rate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ThermalSample {
    /// Simulated time.
    pub sim_time_s: f64,
    /// Lump temperatures per bearing: inner race, balls, outer race, housing, shaft journal.
    pub temperatures_c: [[f64; 5]; BEARINGS],
}

/// What an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Mains power lost.
    PowerLoss,
    /// Mains power restored.
    PowerRestore,
    /// The bus fell below its undervoltage threshold.
    PowerGoodLost,
    /// The controller (or a scenario) disabled the amplifiers.
    AmplifiersDisabled,
    /// The amplifiers were enabled.
    AmplifiersEnabled,
    /// A journal touched its inner race for the first time in this drop.
    FirstContact,
    /// A journal completed a full backward turn around its clearance.
    WhirlOnset,
    /// The rotor left the bearings and is levitated again.
    Relevitated,
    /// A step ended after the next deadline.
    Overrun,
    /// The logger's queue was full and a record was dropped.
    LogQueueFull,
    /// A command arrived.
    Command,
    /// The bus rose above its undervoltage threshold again.
    PowerGoodRestored,
    /// The controller requested a shutdown (`value`: the reason's code in `CTRL_SHUTDOWN`).
    ShutdownRequested,
    /// Injected: the position sensors report a frozen reading.
    SensorStuck,
    /// Injected: the position sensors report noise (`value`: amplitude in µm).
    SensorNoise,
    /// Injected: the bridge sends no feedback.
    CanSilence,
    /// Injected: the bridge discards the controller's heartbeats.
    HeartbeatLoss,
    /// An injected fault's window ended.
    InjectedFaultEnd,
    /// The CAN interface failed (down, gone): the bridge retries with backoff.
    CanLinkDown,
    /// The CAN interface is open (again).
    CanLinkUp,
    /// A frame the bridge could not use (`value`: its id).
    CanBadFrame,
    /// A received frame whose rolling counter jumped, repeated or came late, not acted on
    /// (`value`: the id).
    CanCounterJump,
    /// No controller heartbeat for longer than the timeout.
    ControllerHeartbeatLost,
    /// Controller heartbeats again after a loss.
    ControllerHeartbeatRestored,
    /// A received message of the signal map was silent past its `timeout_ms` (`value`: its
    /// id).
    CanRxTimeout,
    /// A timed-out message arrives again (`value`: its id).
    CanRxRestored,
    /// A scenario's fault on the bus starts (`value`: its message's id; none for bus-off).
    BusFault,
    /// A fault on the bus ends (`value` as at its start).
    BusFaultEnd,
    /// A touchdown's inner-race fatigue count closed (`value`: its Miner damage, eq. 57;
    /// `bearing`: the weaker race).
    TouchdownDamage,
    /// The real-time model stopped the run: a quantity became non-finite or a penetration ran
    /// away (`bearing`: of the body named, if it has one; the error's text is in the log's
    /// summary).
    ModelFault,
    /// The abort-after-N overrun policy stopped the run (`value`: the overruns counted).
    OverrunLimit,
}

/// An event of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Event {
    /// Simulated time.
    pub sim_time_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// The bearing concerned, if any.
    pub bearing: Option<u8>,
    /// A figure that goes with it (e.g. a contact force), if any.
    pub value: Option<f64>,
}

/// A record for the logger thread. Records are copied into the queue's preallocated slots, so the
/// size difference of the variants costs memory, never an allocation (boxing would allocate).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LogRecord {
    /// A state sample.
    State(StateSample),
    /// One step's timing.
    Timing(StepTiming),
    /// A thermal sample.
    Thermal(ThermalSample),
    /// An event.
    Event(Event),
    /// A raw CAN frame the bridge sent or received.
    Can(CanRecord),
    /// A controller command as the solver applied it.
    Command(CommandRecord),
}

/// A command and the step it was applied before.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CommandRecord {
    /// Index of the step it was applied before (the state's step count at that moment).
    pub step: u64,
    /// Simulated time then.
    pub sim_time_s: f64,
    /// The command.
    pub command: Command,
}
