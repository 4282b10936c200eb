//! `touchdown replay RUN.mcap --verify`: the run again, in virtual time, from what its log
//! holds (the resolved machine and scenario in the `touchdown.run` metadata, the controller
//! commands on `/ctrl/commands` with the step each was applied before), its state channels
//! (`/rotor/state`, `/ab/contact`, `/sfd/force`) compared with the logged ones byte for byte.
//!
//! The solver is deterministic and the commands are applied at the same steps, so a log of a
//! real-time run with a controller on CAN replays to the same bytes; the first message that
//! differs is reported with its time, channel and field.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::{MachineConfig, Source};
use crate::emulator::record::{Event, ThermalSample};
use crate::emulator::{Command, Emulator, Outbox};
use crate::log::LogError;
use crate::log::read::{RawMessage, metadata, read_raw_topics};
use crate::log::run_log::{TOPIC_COMMANDS, TOPIC_CONTACT, TOPIC_ROTOR, TOPIC_SFD, state_messages};
use crate::scenario::Scenario;

/// Why a log cannot be verified.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// The file could not be read as a touchdown log.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The log lacks what a replay needs.
    #[error("{path}: {what}")]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// What is missing or malformed.
        what: String,
    },
    /// The logged configuration no longer builds a model.
    #[error("{path}: the logged run cannot be rebuilt: {cause}")]
    Model {
        /// The file.
        path: PathBuf,
        /// The model's error.
        cause: String,
    },
}

/// The first place where the replay and the log differ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// Simulated time of the message.
    pub time_s: f64,
    /// Its channel.
    pub channel: String,
    /// Its sequence number on the channel.
    pub sequence: u32,
    /// The first field that differs (a JSON path such as `journals[1].x_um`), or `message`
    /// when one side has no message there.
    pub field: String,
    /// The field's value in the log.
    pub logged: String,
    /// The field's value in the replay.
    pub replayed: String,
}

/// What the verification found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerifyReport {
    /// The log.
    pub path: String,
    /// Steps replayed.
    pub steps: u64,
    /// Logged commands applied.
    pub commands: u64,
    /// State messages compared (all matched up to `divergence`).
    pub messages_compared: u64,
    /// The first difference, if any.
    pub divergence: Option<Divergence>,
}

struct Discard;

impl Outbox for Discard {
    fn event(&mut self, _: Event) {}
    fn thermal(&mut self, _: &ThermalSample) {}
}

#[derive(serde::Deserialize)]
struct LoggedCommand {
    step: u64,
    command: Command,
}

/// The first differing field of two JSON values, as (path, left, right).
fn first_difference(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_difference(&p, v, w) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, v.to_string(), "(absent)".into())),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| (k.clone(), "(absent)".into(), y[k].to_string()))
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                if let Some(d) = first_difference(&format!("{path}[{i}]"), v, w) {
                    return Some(d);
                }
            }
            (x.len() != y.len()).then(|| {
                (
                    format!("{path}.length"),
                    x.len().to_string(),
                    y.len().to_string(),
                )
            })
        }
        // Numbers are parsed exactly (`float_roundtrip`): equal values are equal bits.
        _ => (a != b).then(|| (path.into(), a.to_string(), b.to_string())),
    }
}

fn divergence(channel: &str, logged: &RawMessage, replayed: &[u8]) -> Divergence {
    let parse = |bytes: &[u8]| serde_json::from_slice::<serde_json::Value>(bytes).ok();
    let (field, l, r) = match (parse(&logged.data), parse(replayed)) {
        (Some(a), Some(b)) => first_difference("", &a, &b).unwrap_or_else(|| {
            // Same values, different bytes (formatting): name the message.
            (
                "message".into(),
                String::from_utf8_lossy(&logged.data).into_owned(),
                String::from_utf8_lossy(replayed).into_owned(),
            )
        }),
        _ => (
            "message".into(),
            String::from_utf8_lossy(&logged.data).into_owned(),
            String::from_utf8_lossy(replayed).into_owned(),
        ),
    };
    Divergence {
        time_s: logged.log_time_ns as f64 * 1e-9,
        channel: channel.to_string(),
        sequence: logged.sequence,
        field,
        logged: l,
        replayed: r,
    }
}

/// Replays the run of the log at `path` and compares its state channels.
pub fn verify(path: &Path) -> Result<VerifyReport, VerifyError> {
    let incomplete = |what: String| VerifyError::Incomplete {
        path: path.to_path_buf(),
        what,
    };
    let run = metadata(path, "touchdown.run")?
        .ok_or_else(|| incomplete("no touchdown.run metadata: not a touchdown run log".into()))?;
    let field = |key: &str| {
        run.get(key)
            .filter(|v| !v.is_empty())
            .ok_or_else(|| incomplete(format!("the touchdown.run metadata has no {key}")))
    };
    let source = Source::File(path.to_path_buf());
    let config = MachineConfig::from_toml_str(field("config_toml")?, source.clone())
        .map_err(|e| incomplete(format!("config_toml: {e}")))?;
    let scenario = Scenario::from_toml_str(field("scenario_toml")?, source)
        .map_err(|e| incomplete(format!("scenario_toml: {e}")))?;
    let topics = [TOPIC_ROTOR, TOPIC_CONTACT, TOPIC_SFD, TOPIC_COMMANDS];
    let logged = read_raw_topics(path, &topics)?;
    let mut commands: BTreeMap<u64, Vec<Command>> = BTreeMap::new();
    for m in &logged[TOPIC_COMMANDS] {
        let c: LoggedCommand = serde_json::from_slice(&m.data).map_err(|e| {
            incomplete(format!(
                "{TOPIC_COMMANDS} message {} is not a command: {e}",
                m.sequence
            ))
        })?;
        commands.entry(c.step).or_default().push(c.command);
    }
    let mut emulator = Emulator::new(&config, &scenario).map_err(|e| VerifyError::Model {
        path: path.to_path_buf(),
        cause: e.to_string(),
    })?;
    let log_every = u64::from(config.rt.log_every_steps);
    let state_topics = [TOPIC_ROTOR, TOPIC_CONTACT, TOPIC_SFD];
    let mut next = [0usize; 3];
    let mut report = VerifyReport {
        path: path.display().to_string(),
        steps: 0,
        commands: 0,
        messages_compared: 0,
        divergence: None,
    };
    // Compares the messages of the current sample; false at the first difference or when the
    // log has ended.
    let mut compare = |emulator: &Emulator, report: &mut VerifyReport| -> bool {
        for (i, (topic, bytes)) in state_messages(emulator.sample()).iter().enumerate() {
            let list = &logged[state_topics[i]];
            let Some(m) = list.get(next[i]) else {
                return false;
            };
            next[i] += 1;
            if m.data != *bytes {
                report.divergence = Some(divergence(topic, m, bytes));
                return false;
            }
            report.messages_compared += 1;
        }
        true
    };
    let mut sink = Discard;
    if compare(&emulator, &mut report) {
        for _ in 0..emulator.steps() {
            if let Some(cs) = commands.get(&emulator.sample().step) {
                for &c in cs {
                    emulator.command(c, &mut sink);
                    report.commands += 1;
                }
            }
            emulator.step(&mut sink).map_err(|e| VerifyError::Model {
                path: path.to_path_buf(),
                cause: e.to_string(),
            })?;
            report.steps += 1;
            if emulator.sample().step.is_multiple_of(log_every) && !compare(&emulator, &mut report)
            {
                break;
            }
        }
    }
    if report.divergence.is_none() {
        // Logged messages the replay did not reach (a log longer than its run).
        for (i, topic) in state_topics.iter().enumerate() {
            if let Some(m) = logged[*topic].get(next[i]) {
                report.divergence = Some(Divergence {
                    time_s: m.log_time_ns as f64 * 1e-9,
                    channel: topic.to_string(),
                    sequence: m.sequence,
                    field: "message".into(),
                    logged: String::from_utf8_lossy(&m.data).into_owned(),
                    replayed: "(none: the replay ended)".into(),
                });
                break;
            }
        }
    }
    Ok(report)
}
