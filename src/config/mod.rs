//! Machine configuration: TOML in SI units, unit suffixes in key names.
//!
//! Loading happens in two steps, as in ripgrep's low/high-level arguments: the file is parsed
//! into plain structs that reject unknown keys (`serde(deny_unknown_fields)`), then
//! [`MachineConfig::validate`] range-checks every value. Either step reports the file, the key
//! path (`rotor.sections[2].outer_diameter_m`) and the reason.

mod amb;
mod bearing;
mod drop;
pub mod overrides;
pub mod path;
mod rotor;
mod rt;
mod sfd;
mod test_hooks;

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use amb::{AmbConfig, AmbParams};
pub use bearing::{AuxiliaryBearingConfig, BallBearingConfig, DragAxialLoad, ThermalConfig};
pub use drop::{BallDynamics, DropConfig, SupportKind};
pub use rotor::{
    DiskConfig, MaterialConfig, RotorConfig, SectionConfig, SupportConfig, UnbalanceConfig,
};
pub use rt::{RealTimeBudget, RtConfig};
pub use sfd::{
    SfdCavitation, SfdConfig, SfdEndCondition, SfdFile, SfdMeshConfig, SfdTableConfig,
    load_sfd_file, sfd_from_toml_str,
};
pub use test_hooks::{
    ClockJumpHook, HookBearing, HookQuantity, NonFiniteHook, NonFiniteValue, PenetrationPushHook,
    SlowStepHook, TestHooks,
};

/// The paper's machine (`configs/paper.toml`), built in so that every command has a default.
pub const PAPER_TOML: &str = include_str!("../../configs/paper.toml");
/// Name shown in messages for the built-in configuration.
pub const PAPER_SOURCE: &str = "<built-in configs/paper.toml>";

/// A whole machine: rotor, auxiliary bearings and their squeeze film dampers.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MachineConfig {
    /// Free-text name of the machine.
    pub name: String,
    /// Rotor geometry, material, disks, unbalance and linear supports.
    pub rotor: RotorConfig,
    /// The auxiliary (touchdown) bearings; absent for a rotor-only study such as Friswell's.
    #[serde(default)]
    pub auxiliary_bearing: Option<AuxiliaryBearingConfig>,
    /// The squeeze film damper under each auxiliary bearing's outer race.
    #[serde(default)]
    pub sfd: Option<SfdConfig>,
    /// Set-up of the offline drop simulation.
    #[serde(default)]
    pub drop: Option<DropConfig>,
    /// The magnetic bearings (the real-time emulator levitates the rotor with them).
    #[serde(default)]
    pub amb: Option<AmbConfig>,
    /// The real-time emulator (defaults when absent).
    #[serde(default)]
    pub rt: RtConfig,
    /// The controller's own CAN protocol (default: touchdown's built-in one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub can: Option<CanConfig>,
    /// Faults injected on purpose, for the fault tests only (off when absent; see
    /// [`TestHooks`]).
    #[serde(default, skip_serializing_if = "TestHooks::is_off")]
    pub test_hooks: TestHooks,
}

/// The CAN protocol of the machine's controller: its DBC and the signal map that binds
/// touchdown's quantities to it (`touchdown can check`), paths relative to the machine file.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// The controller's CAN database.
    pub dbc: PathBuf,
    /// The signal map (TOML).
    pub map: PathBuf,
}

/// Where a configuration came from, for messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The built-in paper machine.
    BuiltIn,
    /// A file given by the user.
    File(PathBuf),
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::BuiltIn => f.write_str(PAPER_SOURCE),
            Source::File(p) => write!(f, "{}", p.display()),
        }
    }
}

/// Everything that can be wrong with a configuration file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{source_name}: cannot read the file: {cause}")]
    Read {
        /// The file.
        source_name: Source,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The text is not TOML, a key is unknown, or a value has the wrong type.
    #[error("{source_name}: {location}{}{reason}", key_prefix(key))]
    Parse {
        /// The file.
        source_name: Source,
        /// `line L, column C: ` where known.
        location: String,
        /// Key path, e.g. `rotor.sections[2].length_m` (empty when the file is not TOML at all).
        key: String,
        /// What the parser said.
        reason: String,
    },
    /// A value is out of its range or inconsistent with another.
    #[error("{source_name}: {key}: {reason}")]
    Invalid {
        /// The file.
        source_name: Source,
        /// Key path of the offending value.
        key: String,
        /// Why it is rejected.
        reason: String,
    },
}

fn key_prefix(key: &str) -> String {
    if key.is_empty() {
        String::new()
    } else {
        format!("{key}: ")
    }
}

/// One range-check failure before it is attached to a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// Key path of the offending value.
    pub key: String,
    /// Why it is rejected.
    pub reason: String,
}

impl Invalid {
    pub(crate) fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Range checks shared by the section validators.
pub(crate) fn positive(key: &str, value: f64) -> Result<(), Invalid> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be a positive finite number, got {value}"),
        ))
    }
}

pub(crate) fn non_negative(key: &str, value: f64) -> Result<(), Invalid> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be zero or positive and finite, got {value}"),
        ))
    }
}

pub(crate) fn finite(key: &str, value: f64) -> Result<(), Invalid> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be a finite number, got {value}"),
        ))
    }
}

impl MachineConfig {
    /// The built-in paper machine. It is validated by the test suite, so this cannot fail at run
    /// time for a released binary; the `Result` keeps the one code path for all sources.
    pub fn paper() -> Result<Self, ConfigError> {
        Self::from_toml_str(PAPER_TOML, Source::BuiltIn)
    }

    /// Load and validate a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            source_name: Source::File(path.to_path_buf()),
            cause,
        })?;
        Self::from_toml_str(&text, Source::File(path.to_path_buf()))
    }

    /// The file when one is given, the paper's machine otherwise.
    pub fn load_or_paper(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::paper(),
        }
    }

    /// Parse and validate TOML text.
    pub fn from_toml_str(text: &str, source_name: Source) -> Result<Self, ConfigError> {
        let config: MachineConfig = parse_toml(text, &source_name)?;
        config.validate().map_err(|e| ConfigError::Invalid {
            source_name,
            key: e.key,
            reason: e.reason,
        })?;
        Ok(config)
    }

    /// Range and consistency checks of every section.
    pub fn validate(&self) -> Result<(), Invalid> {
        if self.name.trim().is_empty() {
            return Err(Invalid::new("name", "must not be empty"));
        }
        self.rotor.validate("rotor")?;
        if let Some(ab) = &self.auxiliary_bearing {
            ab.validate("auxiliary_bearing", &self.rotor)?;
        }
        if let Some(sfd) = &self.sfd {
            sfd.validate("sfd")?;
        }
        if let Some(amb) = &self.amb {
            amb.validate("amb", &self.rotor)?;
        }
        self.rt.validate("rt")?;
        self.test_hooks.validate("test_hooks")?;
        if let Some(sfd) = &self.sfd
            && self.rt.max_penetration_m <= sfd.radial_clearance_m
        {
            return Err(Invalid::new(
                "rt.max_penetration_m",
                format!(
                    "{} m is within the damper's clearance sfd.radial_clearance_m = {} m, which a \
                     normal drop may use up",
                    self.rt.max_penetration_m, sfd.radial_clearance_m
                ),
            ));
        }
        if self.rt.support == Some(SupportKind::Sfd) && self.sfd.is_none() {
            return Err(Invalid::new(
                "rt.support",
                "is \"sfd\" but the file has no [sfd] section",
            ));
        }
        if let Some(drop) = &self.drop {
            drop.validate("drop", &self.rotor)?;
            if drop.support == SupportKind::Sfd && self.sfd.is_none() {
                return Err(Invalid::new(
                    "drop.support",
                    "is \"sfd\" but the file has no [sfd] section",
                ));
            }
        }
        Ok(())
    }
}

/// Deserialize any config type from TOML, reporting the key path of a failure.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    source_name: &Source,
) -> Result<T, ConfigError> {
    let deserializer =
        toml::Deserializer::parse(text).map_err(|e| parse_error(text, source_name, "", &e))?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let key = e.path().to_string();
        let key = if key == "." { String::new() } else { key };
        parse_error(text, source_name, &key, e.inner())
    })
}

fn parse_error(text: &str, source_name: &Source, key: &str, e: &toml::de::Error) -> ConfigError {
    let location = e
        .span()
        .map(|span| {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: ")
        })
        .unwrap_or_default();
    ConfigError::Parse {
        source_name: source_name.clone(),
        location,
        key: key.to_string(),
        reason: e.message().trim().to_string(),
    }
}
