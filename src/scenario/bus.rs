//! Faults on the CAN bus, per message of the run's protocol (by its DBC name), each over a
//! window of simulated time: frames dropped, delayed (fixed latency plus random jitter),
//! duplicated or corrupted (one random bit flipped, after the checksum is sealed, so a
//! checksummed message fails its check), a frozen rolling counter, and a bus-off window in
//! which the emulator's side sends nothing (its silence counts as a CAN silence for
//! `shutdown_after = "can_silence"`). A received frame the emulator judges repeated or after a
//! counter jump is counted and not acted on.
//!
//! ```toml
//! [[bus_faults]]
//! fault = "drop"          # drop | delay | duplicate | corrupt | freeze_counter | bus_off
//! message = "EMU_POWER"   # every fault but bus_off
//! at_s = 0.1
//! duration_s = 0.3
//! fraction = 0.5          # drop, duplicate, corrupt: the share of the frames (default 1)
//! delay_ms = 2.0          # delay: the fixed latency
//! jitter_ms = 1.0         # delay: plus a uniform random latency up to this
//! seed = 7                # the random choices (default 0)
//! ```

use serde::{Deserialize, Serialize};

use crate::config::{Invalid, non_negative, positive};

/// What a bus fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BusFaultKind {
    /// A share of the message's frames is lost.
    Drop,
    /// Its frames arrive late.
    Delay,
    /// A share of its frames arrives twice.
    Duplicate,
    /// A share of its frames has one random bit flipped.
    Corrupt,
    /// Its rolling counter stays at its value when the window opens (frames the emulator sends).
    FreezeCounter,
    /// The emulator's side is off the bus: it sends nothing.
    BusOff,
}

impl BusFaultKind {
    /// Its name in a scenario file.
    pub fn name(self) -> &'static str {
        match self {
            BusFaultKind::Drop => "drop",
            BusFaultKind::Delay => "delay",
            BusFaultKind::Duplicate => "duplicate",
            BusFaultKind::Corrupt => "corrupt",
            BusFaultKind::FreezeCounter => "freeze_counter",
            BusFaultKind::BusOff => "bus_off",
        }
    }
}

/// One fault on the bus.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BusFault {
    /// What it does.
    pub fault: BusFaultKind,
    /// The message it acts on, by its DBC name (every fault but `bus_off`).
    #[serde(default)]
    pub message: Option<String>,
    /// When its window opens.
    pub at_s: f64,
    /// How long it lasts.
    pub duration_s: f64,
    /// The share of the frames it takes: `drop`, `duplicate`, `corrupt`.
    #[serde(default)]
    pub fraction: Option<f64>,
    /// The fixed latency of `delay`.
    #[serde(default)]
    pub delay_ms: Option<f64>,
    /// The random latency of `delay`, uniform up to this, on top of `delay_ms`.
    #[serde(default)]
    pub jitter_ms: Option<f64>,
    /// Seed of its random choices.
    #[serde(default)]
    pub seed: u64,
}

impl BusFault {
    /// The window's end.
    pub fn until_s(&self) -> f64 {
        self.at_s + self.duration_s
    }

    /// Checks it within a run of `run_s`; `key` names it (`bus_faults[2]`).
    pub(crate) fn validate(&self, key: &str, run_s: f64) -> Result<(), Invalid> {
        let name = self.fault.name();
        non_negative(&format!("{key}.at_s"), self.at_s)?;
        positive(&format!("{key}.duration_s"), self.duration_s)?;
        if self.at_s > run_s {
            return Err(Invalid::new(
                format!("{key}.at_s"),
                format!("{} s is after the end of the run ({run_s} s)", self.at_s),
            ));
        }
        match (self.fault, &self.message) {
            (BusFaultKind::BusOff, Some(_)) => {
                return Err(Invalid::new(
                    format!("{key}.message"),
                    "bus_off takes the emulator's whole side off the bus: no message",
                ));
            }
            (BusFaultKind::BusOff, None) | (_, Some(_)) => {}
            (_, None) => {
                return Err(Invalid::new(
                    format!("{key}.message"),
                    format!("{name} needs the message it acts on, by its DBC name"),
                ));
            }
        }
        let takes_fraction = matches!(
            self.fault,
            BusFaultKind::Drop | BusFaultKind::Duplicate | BusFaultKind::Corrupt
        );
        match (takes_fraction, self.fraction) {
            (true, Some(f)) if !(f > 0.0 && f <= 1.0) => {
                return Err(Invalid::new(
                    format!("{key}.fraction"),
                    format!("{f} is not a share in (0, 1]"),
                ));
            }
            (false, Some(_)) => {
                return Err(Invalid::new(
                    format!("{key}.fraction"),
                    format!("{name} takes no fraction"),
                ));
            }
            _ => {}
        }
        let is_delay = self.fault == BusFaultKind::Delay;
        for (field, v) in [("delay_ms", self.delay_ms), ("jitter_ms", self.jitter_ms)] {
            match (is_delay, v) {
                (true, Some(v)) => non_negative(&format!("{key}.{field}"), v)?,
                (false, Some(_)) => {
                    return Err(Invalid::new(
                        format!("{key}.{field}"),
                        format!("only delay takes a {field}"),
                    ));
                }
                _ => {}
            }
        }
        if is_delay && self.delay_ms.unwrap_or(0.0) + self.jitter_ms.unwrap_or(0.0) <= 0.0 {
            return Err(Invalid::new(
                format!("{key}.delay_ms"),
                "delay needs a delay_ms or a jitter_ms above 0",
            ));
        }
        Ok(())
    }
}
