//! Scenarios: what happens to the emulated machine and when (a timeline of injected events).
//!
//! ```toml
//! name = "power loss at speed"
//! duration_s = 1.0
//! initial_speed_rpm = 20000.0   # default: rotor.drop_speed_rpm
//! [[events]]
//! at_s = 0.2
//! kind = "power_loss"
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Invalid, Source, parse_toml, positive};

/// The built-in scenario (`configs/scenarios/power-loss.toml`).
pub const POWER_LOSS_TOML: &str = include_str!("../../configs/scenarios/power-loss.toml");

/// What an event does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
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
}

/// One event of the timeline.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TimedEvent {
    /// When, since the start of the run.
    pub at_s: f64,
    /// What.
    pub kind: EventKind,
    /// Target speed of `spin_to`.
    #[serde(default)]
    pub speed_rpm: Option<f64>,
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
        Ok(s)
    }

    fn validate(&self) -> Result<(), Invalid> {
        positive("duration_s", self.duration_s)?;
        if let Some(v) = self.initial_speed_rpm {
            crate::config::non_negative("initial_speed_rpm", v)?;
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
                (EventKind::SpinTo, None) => {
                    return Err(Invalid::new(
                        format!("{key}.speed_rpm"),
                        "spin_to needs a target speed_rpm",
                    ));
                }
                (EventKind::SpinTo, Some(v)) => {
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
        }
        Ok(())
    }

    /// Time of the first power loss, if any.
    pub fn power_loss_s(&self) -> Option<f64> {
        self.events
            .iter()
            .find(|e| e.kind == EventKind::PowerLoss)
            .map(|e| e.at_s)
    }
}
