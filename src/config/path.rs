//! Dotted parameter paths into a machine configuration, as its TOML spells them:
//! `sfd.radial_clearance_m`, `drop.duration_s`, `rotor.unbalances[0].magnitude_kg_m`.
//!
//! A path is applied to the configuration's TOML tree: every table and array entry on the way
//! must exist (so a misspelt section fails here); the last key may be new (an optional key the
//! base leaves out), and deserializing the result rejects it if the configuration has no such
//! key.

use std::fmt;

/// Why a path cannot be parsed or applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PathError {
    /// The text is not a path.
    #[error("malformed parameter path `{path}`: {why}")]
    Malformed {
        /// The text.
        path: String,
        /// What is wrong with it.
        why: String,
    },
    /// A table or array entry on the way does not exist, or is not a table or an array.
    #[error("{0}")]
    Missing(String),
}

/// One step of a path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    /// A table key.
    Key(String),
    /// An array entry.
    Index(usize),
}

/// A parsed parameter path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamPath {
    text: String,
    steps: Vec<Step>,
}

impl fmt::Display for ParamPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// Whether [`ParamPath::set`] replaced a value or added a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Set {
    /// The key was there; its value is replaced.
    Replaced,
    /// The key was not there; it is added.
    Added,
}

fn describe(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

impl ParamPath {
    /// Parses `key(.key)*`, each key of letters, digits, `_` or `-`, optionally followed by
    /// `[N]` array indices.
    pub fn parse(text: &str) -> Result<Self, PathError> {
        let malformed = |why: &str| PathError::Malformed {
            path: text.to_string(),
            why: why.to_string(),
        };
        if text.is_empty() {
            return Err(malformed("empty"));
        }
        let mut steps = Vec::new();
        for part in text.split('.') {
            let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
            if key.is_empty() {
                return Err(malformed("a key is empty"));
            }
            if !key
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(malformed(&format!(
                    "`{key}` has a character other than letters, digits, `_` and `-`"
                )));
            }
            steps.push(Step::Key(key.to_string()));
            while !rest.is_empty() {
                let close = rest
                    .find(']')
                    .filter(|_| rest.starts_with('['))
                    .ok_or_else(|| malformed("an index is not `[N]`"))?;
                let index = rest[1..close]
                    .parse::<usize>()
                    .map_err(|_| malformed(&format!("`{}` is not an index", &rest[1..close])))?;
                steps.push(Step::Index(index));
                rest = &rest[close + 1..];
            }
        }
        Ok(Self {
            text: text.to_string(),
            steps,
        })
    }

    /// The path as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Sets `value` at this path in `root`. Fails, with what is missing, when a table or array
    /// entry on the way does not exist.
    pub fn set(&self, root: &mut toml::Value, value: toml::Value) -> Result<Set, PathError> {
        self.set_in(root, value).map_err(PathError::Missing)
    }

    fn set_in(&self, root: &mut toml::Value, value: toml::Value) -> Result<Set, String> {
        let mut node = root;
        let mut walked = String::new();
        let last = self.steps.len() - 1;
        for (i, step) in self.steps.iter().enumerate() {
            let here = if walked.is_empty() {
                "the configuration".to_string()
            } else {
                format!("`{walked}`")
            };
            match step {
                Step::Key(key) => {
                    let kind = describe(node);
                    let toml::Value::Table(table) = node else {
                        return Err(format!("{here} is {kind}, not a table"));
                    };
                    if i == last {
                        let replaced = table.insert(key.clone(), value).is_some();
                        return Ok(if replaced { Set::Replaced } else { Set::Added });
                    }
                    if !table.contains_key(key) {
                        let keys: Vec<&str> = table.keys().map(String::as_str).collect();
                        return Err(format!(
                            "{here} has no `{key}` (it has: {})",
                            keys.join(", ")
                        ));
                    }
                    node = table
                        .get_mut(key)
                        .ok_or_else(|| format!("{here} has no `{key}`"))?;
                    if !walked.is_empty() {
                        walked.push('.');
                    }
                    walked.push_str(key);
                }
                Step::Index(index) => {
                    let kind = describe(node);
                    let toml::Value::Array(array) = node else {
                        return Err(format!("{here} is {kind}, not an array"));
                    };
                    let len = array.len();
                    let slot = array
                        .get_mut(*index)
                        .ok_or_else(|| format!("{here} has {len} entries, so no [{index}]"))?;
                    if i == last {
                        *slot = value;
                        return Ok(Set::Replaced);
                    }
                    node = slot;
                    walked.push_str(&format!("[{index}]"));
                }
            }
        }
        Err(format!("malformed parameter path `{}`", self.text))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree() -> toml::Value {
        toml::from_str(
            "[sfd]\nradial_clearance_m = 1.0\n[[rotor.unbalances]]\nphase_deg = 0.0\n[[rotor.unbalances]]\nphase_deg = 1.0\n",
        )
        .unwrap()
    }

    #[test]
    fn parses_keys_and_indices() {
        let p = ParamPath::parse("rotor.unbalances[1].phase_deg").unwrap();
        assert_eq!(
            p.steps,
            [
                Step::Key("rotor".into()),
                Step::Key("unbalances".into()),
                Step::Index(1),
                Step::Key("phase_deg".into())
            ]
        );
        for bad in ["", "a..b", "a[", "a[x]", "a]", "a b", ".a", "a[1]x"] {
            assert!(ParamPath::parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn sets_existing_and_new_keys() {
        let mut t = tree();
        let p = ParamPath::parse("rotor.unbalances[1].phase_deg").unwrap();
        assert_eq!(p.set(&mut t, toml::Value::Float(5.0)), Ok(Set::Replaced));
        assert_eq!(
            t["rotor"]["unbalances"][1]["phase_deg"].as_float(),
            Some(5.0)
        );
        let p = ParamPath::parse("sfd.fluid_inertia").unwrap();
        assert_eq!(p.set(&mut t, toml::Value::Boolean(false)), Ok(Set::Added));
    }

    #[test]
    fn missing_tables_and_entries_are_named() {
        let mut t = tree();
        let e = ParamPath::parse("sdf.radial_clearance_m")
            .unwrap()
            .set(&mut t, toml::Value::Float(1.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("has no `sdf`") && e.contains("sfd"), "{e}");
        let e = ParamPath::parse("rotor.unbalances[2].phase_deg")
            .unwrap()
            .set(&mut t, toml::Value::Float(1.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`rotor.unbalances` has 2 entries"), "{e}");
        let e = ParamPath::parse("sfd.radial_clearance_m.x")
            .unwrap()
            .set(&mut t, toml::Value::Float(1.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`sfd.radial_clearance_m` is a number"), "{e}");
    }
}
