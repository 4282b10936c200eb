//! Values of a machine configuration overridden by parameter path (`sfd.radial_clearance_m`),
//! from a command-line option or a sweep plan. Each is set in the configuration's TOML tree,
//! which is then deserialized and validated as a file is: the one way an override is checked,
//! so that an option can never make a machine no file could describe.

use super::MachineConfig;
use super::path::{ParamPath, Set};

/// One value to set: where it comes from (`--sfd-clearance-mm`, a plan's `axes[1]`), the path
/// and the value.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Where the value comes from, for messages.
    pub origin: String,
    /// The key it sets.
    pub path: ParamPath,
    /// The value, as TOML.
    pub value: toml::Value,
}

impl Override {
    /// `value` at `path` from `origin`.
    pub fn new(
        origin: &str,
        path: &str,
        value: &impl serde::Serialize,
    ) -> Result<Self, OverrideError> {
        let path = ParamPath::parse(path).map_err(|e| OverrideError::UnknownPath {
            origin: origin.to_string(),
            path: path.to_string(),
            reason: e.to_string(),
        })?;
        let value = toml::Value::try_from(value).map_err(|e| OverrideError::BadValue {
            origin: origin.to_string(),
            path: path.to_string(),
            value: String::new(),
            reason: format!("not a TOML value: {e}"),
        })?;
        Ok(Self {
            origin: origin.to_string(),
            path,
            value,
        })
    }
}

/// Why overridden values do not make a valid configuration. Each names the override to blame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OverrideError {
    /// A path names no key of the configuration.
    #[error("{origin}: unknown parameter path `{path}`: {reason}")]
    UnknownPath {
        /// Where the override comes from.
        origin: String,
        /// Its path.
        path: String,
        /// What is missing.
        reason: String,
    },
    /// A value makes the configuration invalid.
    #[error("{origin}: {path} = {value}: {reason}")]
    BadValue {
        /// Where the override comes from.
        origin: String,
        /// Its path.
        path: String,
        /// The value, as TOML.
        value: String,
        /// Why the configuration rejects it.
        reason: String,
    },
    /// The configuration is invalid whatever the overrides (no override's key is to blame).
    #[error("{reason}")]
    Base {
        /// Why the configuration is rejected.
        reason: String,
    },
}

impl MachineConfig {
    /// This configuration with `overrides` applied, deserialized and validated.
    pub fn overridden(&self, overrides: &[Override]) -> Result<MachineConfig, OverrideError> {
        let base = toml::Value::try_from(self).map_err(|e| OverrideError::Base {
            reason: format!("the configuration as TOML: {e}"),
        })?;
        apply(&base, overrides)
    }
}

/// The configuration's TOML tree `base` with `overrides` applied, deserialized and validated;
/// on failure, the error names the override that caused it (the one whose path is the failing
/// key or contains it, else the last).
pub fn apply(base: &toml::Value, overrides: &[Override]) -> Result<MachineConfig, OverrideError> {
    let mut tree = base.clone();
    let mut added = Vec::new();
    for o in overrides {
        match o.path.set(&mut tree, o.value.clone()) {
            Ok(Set::Added) => added.push(o),
            Ok(Set::Replaced) => {}
            Err(reason) => {
                return Err(OverrideError::UnknownPath {
                    origin: o.origin.clone(),
                    path: o.path.to_string(),
                    reason: reason.to_string(),
                });
            }
        }
    }
    let blame = |key: &str| {
        overrides
            .iter()
            .find(|o| key == o.path.as_str() || key.starts_with(&format!("{}.", o.path)))
            .or(overrides.last())
    };
    let bad_value = |o: &Override, reason: String| OverrideError::BadValue {
        origin: o.origin.clone(),
        path: o.path.to_string(),
        value: o.value.to_string(),
        reason,
    };
    let config: MachineConfig = match serde_path_to_error::deserialize(tree) {
        Ok(c) => c,
        Err(e) => {
            let key = e.path().to_string();
            let reason = e.inner().message().trim().to_string();
            // A key the base did not have, rejected: the path names nothing in the schema.
            if let Some(o) = added.first().filter(|_| reason.contains("unknown field")) {
                return Err(OverrideError::UnknownPath {
                    origin: o.origin.clone(),
                    path: o.path.to_string(),
                    reason,
                });
            }
            let reason = if key.is_empty() || key == "." {
                reason
            } else {
                format!("{key}: {reason}")
            };
            return Err(match blame(&key) {
                Some(o) => bad_value(o, reason),
                None => OverrideError::Base { reason },
            });
        }
    };
    if let Err(e) = config.validate() {
        let reason = format!("{}: {}", e.key, e.reason);
        return Err(match blame(&e.key) {
            Some(o) => bad_value(o, reason),
            None => OverrideError::Base { reason },
        });
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> MachineConfig {
        MachineConfig::paper().expect("the paper machine")
    }

    /// No override: the round trip through TOML gives the configuration back, bit for bit.
    #[test]
    fn no_override_is_the_configuration_itself() {
        let c = paper();
        assert_eq!(c.overridden(&[]), Ok(c));
    }

    #[test]
    fn a_valid_override_is_applied() {
        let o = Override::new("--sfd-clearance-mm", "sfd.radial_clearance_m", &0.2e-3).unwrap();
        let c = paper().overridden(&[o]).unwrap();
        assert_eq!(c.sfd.map(|s| s.radial_clearance_m), Some(0.2e-3));
    }

    /// A value the validation rejects names the option, the key and the reason.
    #[test]
    fn an_invalid_value_names_its_origin_and_key() {
        let o = Override::new("--sfd-clearance-mm", "sfd.radial_clearance_m", &-1e-3).unwrap();
        let e = paper().overridden(&[o]).unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(&e, OverrideError::BadValue { origin, .. } if origin == "--sfd-clearance-mm")
                && text.contains("sfd.radial_clearance_m"),
            "{text}"
        );
    }

    #[test]
    fn an_unknown_key_is_an_unknown_path() {
        let o = Override::new("test", "sfd.radial_clearence_m", &1e-4).unwrap();
        assert!(matches!(
            paper().overridden(&[o]),
            Err(OverrideError::UnknownPath { .. })
        ));
        let o = Override::new("test", "sdf.radial_clearance_m", &1e-4).unwrap();
        assert!(matches!(
            paper().overridden(&[o]),
            Err(OverrideError::UnknownPath { .. })
        ));
    }
}
