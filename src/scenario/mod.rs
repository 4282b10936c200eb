//! Scenarios: what happens to the emulated machine and when (a timeline of injected events).
//!
//! ```toml
//! name = "power loss at speed"
//! duration_s = 1.0
//! initial_speed_rpm = 20000.0   # default: rotor.drop_speed_rpm
//! [[events]]
//! at_s = 0.2
//! kind = "power_loss"
//! [expect]
//! shutdown_within_ms = 5.0      # CTRL_SHUTDOWN at most this long after power-good falls
//! backward_whirl = false        # the drop must not end in backward whirl
//! max_contact_force_n = 45000.0
//! max_ball_temp_rise_c = 30.0
//! ```
//!
//! [`crate::emulator::verdict::Verdict::evaluate`] holds a run's report to the expectations.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Invalid, Source, parse_toml, positive};

mod bus;

pub use bus::{BusFault, BusFaultKind};

/// The built-in scenario (`configs/scenarios/power-loss.toml`).
pub const POWER_LOSS_TOML: &str = include_str!("../../configs/scenarios/power-loss.toml");

/// What an event of the timeline does to the machine (logged events are [`crate::emulator::record::EventKind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Injection {
    /// Mains power goes: the bus discharges, the drive stops.
    PowerLoss,
    /// Mains power returns.
    PowerRestore,
    /// The amplifiers trip (as if disabled).
    AmplifierTrip,
    /// The amplifiers are enabled again.
    AmplifierReset,
    /// The drive spins the rotor to `speed_rpm`.
    SpinTo,
    /// The position sensors report the reading of this instant for `duration_s`.
    SensorStuck,
    /// The position sensors report uniform noise of ±`amplitude_um` on top of the truth for
    /// `duration_s` (seeded by the step: the same in every run).
    SensorNoise,
    /// The bridge sends no feedback for `duration_s` (the controller hears nothing).
    CanSilence,
    /// The bridge discards the controller's heartbeats for `duration_s` (as if the link lost
    /// them).
    HeartbeatLoss,
}

impl Injection {
    /// Its name in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            Injection::PowerLoss => "power_loss",
            Injection::PowerRestore => "power_restore",
            Injection::AmplifierTrip => "amplifier_trip",
            Injection::AmplifierReset => "amplifier_reset",
            Injection::SpinTo => "spin_to",
            Injection::SensorStuck => "sensor_stuck",
            Injection::SensorNoise => "sensor_noise",
            Injection::CanSilence => "can_silence",
            Injection::HeartbeatLoss => "heartbeat_loss",
        }
    }

    /// Whether the event lasts `duration_s`.
    pub fn has_duration(self) -> bool {
        matches!(
            self,
            Injection::SensorStuck
                | Injection::SensorNoise
                | Injection::CanSilence
                | Injection::HeartbeatLoss
        )
    }
}

/// One event of the timeline.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimedEvent {
    /// When, since the start of the run.
    pub at_s: f64,
    /// What.
    pub kind: Injection,
    /// Target speed of `spin_to`.
    #[serde(default)]
    pub speed_rpm: Option<f64>,
    /// How long an injected fault lasts.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Noise amplitude of `sensor_noise`.
    #[serde(default)]
    pub amplitude_um: Option<f64>,
}

/// A scenario.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Free-text name.
    pub name: String,
    /// Length of the run.
    pub duration_s: f64,
    /// Spin speed at the start (levitated); default: the rotor's drop speed.
    #[serde(default)]
    pub initial_speed_rpm: Option<f64>,
    /// The timeline, in any order (run sorted by time; ties in file order).
    #[serde(default)]
    pub events: Vec<TimedEvent>,
    /// Faults on the CAN bus, each over its window (not repeated with `repeat`).
    #[serde(default)]
    pub bus_faults: Vec<BusFault>,
    /// What must follow.
    #[serde(default)]
    pub expect: Expectations,
    /// Run the timeline this many times back to back (a soak of drop cycles); the loaded
    /// scenario holds the whole expanded timeline and says 1 here.
    #[serde(default = "one")]
    pub repeat: u32,
}

fn one() -> u32 {
    1
}

/// What a shutdown's latency is measured from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Trigger {
    /// The DC bus falling below its undervoltage threshold.
    #[default]
    PowerGoodLost,
    /// The first journal contact after the rotor lost its support.
    Touchdown,
    /// The start of the first injected CAN silence.
    CanSilence,
}

impl Trigger {
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Trigger::PowerGoodLost => "power-good falling",
            Trigger::Touchdown => "touchdown",
            Trigger::CanSilence => "the CAN silence starting",
        }
    }
}

/// What a scenario expects of the run; every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expectations {
    /// The controller requests a shutdown at most this long after the trigger.
    pub shutdown_within_ms: Option<f64>,
    /// What `shutdown_within_ms` counts from.
    #[serde(default)]
    pub shutdown_after: Trigger,
    /// The reason the shutdown request gives (`power_loss`, `operator`, `fault`).
    pub shutdown_reason: Option<String>,
    /// The controller detects the drop: the rotor touches down and the controller requests a
    /// shutdown after its support went.
    pub drop_detected: Option<bool>,
    /// Longest gap between the controller's heartbeats the emulator may see (gaps the scenario
    /// injects do not count).
    pub max_heartbeat_gap_ms: Option<f64>,
    /// How many times the emulator must see the controller's heartbeat time out.
    pub heartbeat_timeouts: Option<u32>,
    /// How many times the emulator must see a received message of the signal map stay silent
    /// past its `timeout_ms`, over all such messages.
    pub rx_timeouts: Option<u32>,
    /// Whether the drop ends in backward whirl (false: it must not).
    pub backward_whirl: Option<bool>,
    /// Largest rotor–inner-race contact force allowed.
    pub max_contact_force_n: Option<f64>,
    /// Largest ball temperature rise allowed.
    pub max_ball_temp_rise_c: Option<f64>,
}

impl Scenario {
    /// The built-in scenario.
    pub fn power_loss() -> Result<Self, ConfigError> {
        Self::from_toml_str(POWER_LOSS_TOML, Source::BuiltIn)
    }

    /// Loads and validates a scenario file; the built-in one without a path.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        let Some(path) = path else {
            return Self::power_loss();
        };
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            source_name: Source::File(path.to_path_buf()),
            cause,
        })?;
        Self::from_toml_str(&text, Source::File(path.to_path_buf()))
    }

    /// Parses and validates TOML text.
    pub fn from_toml_str(text: &str, source_name: Source) -> Result<Self, ConfigError> {
        let mut s: Scenario = parse_toml(text, &source_name)?;
        s.validate().map_err(|e| ConfigError::Invalid {
            source_name,
            key: e.key,
            reason: e.reason,
        })?;
        // Stable: events at the same time keep their file order.
        s.events.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let cycles = s.repeat;
        s.repeat = 1;
        Ok(s.repeated(cycles))
    }

    /// The timeline `cycles` times back to back: each event again every `duration_s`, the
    /// duration `cycles` times as long. An event at the very end of a cycle stays in its cycle.
    pub fn repeated(&self, cycles: u32) -> Scenario {
        let mut s = self.clone();
        let cycle_s = self.duration_s;
        s.duration_s = cycle_s * f64::from(cycles.max(1));
        s.events = (0..cycles.max(1))
            .flat_map(|k| {
                self.events.iter().map(move |e| TimedEvent {
                    at_s: e.at_s + f64::from(k) * cycle_s,
                    ..*e
                })
            })
            .collect();
        s
    }

    fn validate(&self) -> Result<(), Invalid> {
        positive("duration_s", self.duration_s)?;
        if self.repeat == 0 {
            return Err(Invalid::new("repeat", "must be at least 1"));
        }
        let e = &self.expect;
        for (key, v) in [
            ("expect.shutdown_within_ms", e.shutdown_within_ms),
            ("expect.max_contact_force_n", e.max_contact_force_n),
            ("expect.max_ball_temp_rise_c", e.max_ball_temp_rise_c),
            ("expect.max_heartbeat_gap_ms", e.max_heartbeat_gap_ms),
        ] {
            if let Some(v) = v {
                positive(key, v)?;
            }
        }
        if let Some(reason) = &e.shutdown_reason
            && !crate::can::ShutdownReason::DBC_NAMES.contains(&reason.as_str())
        {
            return Err(Invalid::new(
                "expect.shutdown_reason",
                format!(
                    "{reason:?} is not one of {:?}",
                    crate::can::ShutdownReason::DBC_NAMES
                ),
            ));
        }
        if let Some(v) = self.initial_speed_rpm {
            crate::config::non_negative("initial_speed_rpm", v)?;
        }
        for (i, f) in self.bus_faults.iter().enumerate() {
            f.validate(&format!("bus_faults[{i}]"), self.duration_s)?;
        }
        for (i, e) in self.events.iter().enumerate() {
            let key = format!("events[{i}]");
            crate::config::non_negative(&format!("{key}.at_s"), e.at_s)?;
            if e.at_s > self.duration_s {
                return Err(Invalid::new(
                    format!("{key}.at_s"),
                    format!(
                        "{} s is after the end of the run ({} s)",
                        e.at_s, self.duration_s
                    ),
                ));
            }
            match (e.kind, e.speed_rpm) {
                (Injection::SpinTo, None) => {
                    return Err(Invalid::new(
                        format!("{key}.speed_rpm"),
                        "spin_to needs a target speed_rpm",
                    ));
                }
                (Injection::SpinTo, Some(v)) => {
                    crate::config::non_negative(&format!("{key}.speed_rpm"), v)?;
                }
                (_, Some(_)) => {
                    return Err(Invalid::new(
                        format!("{key}.speed_rpm"),
                        "only spin_to takes a speed_rpm",
                    ));
                }
                (_, None) => {}
            }
            match (e.kind.has_duration(), e.duration_s) {
                (true, None) => {
                    return Err(Invalid::new(
                        format!("{key}.duration_s"),
                        format!("{} needs a duration_s", e.kind.name()),
                    ));
                }
                (true, Some(d)) => positive(&format!("{key}.duration_s"), d)?,
                (false, Some(_)) => {
                    return Err(Invalid::new(
                        format!("{key}.duration_s"),
                        format!("{} takes no duration_s", e.kind.name()),
                    ));
                }
                (false, None) => {}
            }
            match (e.kind, e.amplitude_um) {
                (Injection::SensorNoise, None) => {
                    return Err(Invalid::new(
                        format!("{key}.amplitude_um"),
                        "sensor_noise needs an amplitude_um",
                    ));
                }
                (Injection::SensorNoise, Some(a)) => positive(&format!("{key}.amplitude_um"), a)?,
                (_, Some(_)) => {
                    return Err(Invalid::new(
                        format!("{key}.amplitude_um"),
                        "only sensor_noise takes an amplitude_um",
                    ));
                }
                (_, None) => {}
            }
        }
        Ok(())
    }

    /// Time of the first power loss, if any.
    pub fn power_loss_s(&self) -> Option<f64> {
        self.events
            .iter()
            .find(|e| e.kind == Injection::PowerLoss)
            .map(|e| e.at_s)
    }
}
