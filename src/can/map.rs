//! A signal map: which message and signal of a controller's own DBC carries each quantity the
//! emulator sends and each command it reads, and per message its rolling counter, checksum,
//! send period and receive timeout. [`SignalMap::check`] holds a map to its DBC and says,
//! naming the key and the signal, what cannot work; `touchdown can check` prints that.
//!
//! The map is TOML:
//!
//! ```toml
//! [send]                      # quantity = "MESSAGE.Signal"
//! journal_x_a = "POS_FEEDBACK.JournalX_A"
//! [receive]
//! levitation_enable = "CTRL_REQUEST.LevEnable"
//! [enums.controller_state]    # touchdown's name = the DBC value table's name
//! levitating = "Levitating"
//! [messages.POS_FEEDBACK]
//! counter = "SeqCnt"
//! checksum = { signal = "Crc8", algorithm = "crc8-sae-j1850", bytes = [0, 7] }
//! cycle_time_ms = 1           # else the DBC's GenMsgCycleTime
//! timeout_ms = 50             # a received message: its silence past this is an event
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::checksum::{Algorithm, Checksum};
use super::layout::{Database, FrameLayout, RawKind, SignalLayout};

/// Which way a quantity goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// The emulator sends it.
    Send,
    /// The emulator reads it.
    Receive,
}

/// What a quantity is, and what its signal must be able to carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Need {
    /// A physical value in `unit`: steps no coarser than `step`, the range `min..=max`.
    Scalar {
        /// Unit.
        unit: &'static str,
        /// Coarsest step.
        step: f64,
        /// Range.
        min: f64,
        /// See `min`.
        max: f64,
    },
    /// A flag: raw 0 and 1.
    Flag,
    /// A count up to `max` (a rolling alive count wraps: `max` 1).
    Count {
        /// Largest count carried.
        max: f64,
    },
    /// One of these names, by the DBC's value table.
    Enum(&'static [&'static str]),
}

/// A quantity of the map: its key, direction, need, and its signal in touchdown's own protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// The map's key.
    pub key: &'static str,
    /// Which way it goes.
    pub direction: Direction,
    /// What it needs of its signal.
    pub need: Need,
    /// Its signal in `configs/touchdown.dbc`, the built-in protocol.
    pub builtin: &'static str,
}

const fn scalar(unit: &'static str, step: f64, min: f64, max: f64) -> Need {
    Need::Scalar {
        unit,
        step,
        min,
        max,
    }
}

const fn send(key: &'static str, need: Need, builtin: &'static str) -> Quantity {
    Quantity {
        key,
        direction: Direction::Send,
        need,
        builtin,
    }
}

const fn receive(key: &'static str, need: Need, builtin: &'static str) -> Quantity {
    Quantity {
        key,
        direction: Direction::Receive,
        need,
        builtin,
    }
}

/// Journal positions: 0.1 µm steps (the built-in protocol's), ±1 mm (twice the largest
/// auxiliary clearance `validate-reduced` draws, 0.5 mm).
const POSITION: Need = scalar("um", 0.1, -1000.0, 1000.0);

/// Every quantity a map can bind. Steps are the built-in protocol's; ranges what a drop of the
/// machines touchdown is validated on reaches, with room: speeds to 30,000 rpm (drops from
/// 10,000-20,000 rpm), forces to 100 kN (peaks of 20-65 kN), ball temperatures to 300 °C.
pub const QUANTITIES: [Quantity; 29] = [
    send("journal_x_a", POSITION, "EMU_POS_A.X"),
    send("journal_y_a", POSITION, "EMU_POS_A.Y"),
    send("journal_x_b", POSITION, "EMU_POS_B.X"),
    send("journal_y_b", POSITION, "EMU_POS_B.Y"),
    send(
        "speed",
        scalar("rpm", 1.0, 0.0, 30_000.0),
        "EMU_SPEED.Speed",
    ),
    send(
        "bus_voltage",
        scalar("V", 0.01, 0.0, 600.0),
        "EMU_POWER.BusVoltage",
    ),
    send("power_good", Need::Flag, "EMU_POWER.PowerGood"),
    send("mains_present", Need::Flag, "EMU_POWER.MainsPresent"),
    send("contact_a", Need::Flag, "EMU_TOUCHDOWN.ContactA"),
    send("contact_b", Need::Flag, "EMU_TOUCHDOWN.ContactB"),
    send("backward_whirl", Need::Flag, "EMU_TOUCHDOWN.BackwardWhirl"),
    send(
        "force_a",
        scalar("N", 2.0, 0.0, 100_000.0),
        "EMU_TOUCHDOWN.ForceA",
    ),
    send(
        "force_b",
        scalar("N", 2.0, 0.0, 100_000.0),
        "EMU_TOUCHDOWN.ForceB",
    ),
    send(
        "ball_temp_a",
        scalar("degC", 0.1, -40.0, 300.0),
        "EMU_AB_HEALTH.BallTempA",
    ),
    send(
        "ball_temp_b",
        scalar("degC", 0.1, -40.0, 300.0),
        "EMU_AB_HEALTH.BallTempB",
    ),
    send(
        "drops_to_failure",
        Need::Count { max: 65_535.0 },
        "EMU_AB_HEALTH.DropsToFailure",
    ),
    send(
        "drop_damage",
        scalar("", 1e-9, 0.0, 1.0),
        "EMU_AB_DAMAGE.DropDamage",
    ),
    send(
        "emulator_state",
        Need::Enum(&super::EmuState::DBC_NAMES),
        "EMU_HEARTBEAT.State",
    ),
    send(
        "sim_time",
        scalar("s", 0.001, 0.0, 86_400.0),
        "EMU_HEARTBEAT.SimTime",
    ),
    send(
        "overruns",
        Need::Count { max: 65_535.0 },
        "EMU_HEARTBEAT.Overruns",
    ),
    receive("levitation_enable", Need::Flag, "CTRL_CMD.LevitationEnable"),
    receive("amplifier_enable", Need::Flag, "CTRL_CMD.AmplifierEnable"),
    receive("brake", Need::Flag, "CTRL_CMD.Brake"),
    receive("relevitate", Need::Flag, "CTRL_CMD.RelevitateRequest"),
    receive(
        "speed_setpoint",
        scalar("rpm", 1.0, 0.0, 30_000.0),
        "CTRL_CMD.SpeedSetpoint",
    ),
    receive("shutdown_request", Need::Flag, "CTRL_SHUTDOWN.Request"),
    receive(
        "shutdown_reason",
        Need::Enum(&super::ShutdownReason::DBC_NAMES),
        "CTRL_SHUTDOWN.Reason",
    ),
    receive(
        "controller_alive",
        Need::Count { max: 1.0 },
        "CTRL_HEARTBEAT.Alive",
    ),
    receive(
        "controller_state",
        Need::Enum(&super::CtrlState::DBC_NAMES),
        "CTRL_HEARTBEAT.State",
    ),
];

/// The quantity of `key`.
pub fn quantity(key: &str) -> Option<&'static Quantity> {
    QUANTITIES.iter().find(|q| q.key == key)
}

/// A checksum as the map declares it.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksumEntry {
    /// The 8-bit, byte-aligned signal that holds it.
    pub signal: String,
    /// `crc8-sae-j1850`, `crc8-h2f`, `e2e-profile1`, `xor` or `sum`.
    pub algorithm: String,
    /// The first and last byte covered (the checksum's own byte left out).
    pub bytes: [usize; 2],
    /// The data id of `e2e-profile1`.
    #[serde(default)]
    pub data_id: Option<u16>,
}

/// What the map says of one message.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MessageEntry {
    /// Its rolling counter's signal.
    #[serde(default)]
    pub counter: Option<String>,
    /// Its checksum.
    #[serde(default)]
    pub checksum: Option<ChecksumEntry>,
    /// Send period, overriding the DBC's `GenMsgCycleTime` (0: on change).
    #[serde(default)]
    pub cycle_time_ms: Option<u32>,
    /// A received message's silence past this is an event.
    #[serde(default)]
    pub timeout_ms: Option<u32>,
}

/// A signal map as written.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SignalMap {
    /// Quantities the emulator sends: key = "MESSAGE.Signal".
    #[serde(default)]
    pub send: BTreeMap<String, String>,
    /// Commands it reads.
    #[serde(default)]
    pub receive: BTreeMap<String, String>,
    /// Per enumerated quantity: touchdown's value name = the DBC value table's.
    #[serde(default)]
    pub enums: BTreeMap<String, BTreeMap<String, String>>,
    /// Per message.
    #[serde(default)]
    pub messages: BTreeMap<String, MessageEntry>,
}

/// How bad a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Works, but likely not what was meant.
    Warning,
    /// Cannot work.
    Error,
}

/// One thing [`SignalMap::check`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// How bad.
    pub severity: Severity,
    /// The map's key at fault, as a TOML path (`send.journal_x_a`).
    pub key: String,
    /// The DBC signal or message concerned, if any (`POS_FEEDBACK.JournalX_A`).
    pub signal: Option<String>,
    /// What is wrong.
    pub message: String,
}

/// Why a map file cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("signal map {source_name}: {reason}")]
pub struct MapError {
    /// The file.
    pub source_name: String,
    /// What is wrong, with the key path.
    pub reason: String,
}

impl SignalMap {
    /// Parses a map from TOML; `source_name` names it in errors.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, MapError> {
        let de = toml::Deserializer::parse(text).map_err(|e| MapError {
            source_name: source_name.to_string(),
            reason: e.to_string(),
        })?;
        serde_path_to_error::deserialize(de).map_err(|e| MapError {
            source_name: source_name.to_string(),
            reason: format!("{}: {}", e.path(), e.inner()),
        })
    }

    /// touchdown's own protocol as a map: every quantity to its built-in signal, each
    /// message's `<MESSAGE>_Counter` as its counter.
    pub fn builtin() -> Self {
        let mut map = Self::default();
        for q in &QUANTITIES {
            let table = match q.direction {
                Direction::Send => &mut map.send,
                Direction::Receive => &mut map.receive,
            };
            table.insert(q.key.to_string(), q.builtin.to_string());
            let message = q.builtin.split('.').next().unwrap_or_default();
            map.messages.entry(message.to_string()).or_default().counter =
                Some(format!("{message}_Counter"));
        }
        map
    }

    /// Everything that cannot work (errors) or looks wrong (warnings) in this map over `db`.
    pub fn check(&self, db: &Database) -> Vec<Finding> {
        let mut findings = Vec::new();
        let mut used: BTreeMap<String, String> = BTreeMap::new();
        let mut directions: BTreeMap<String, Direction> = BTreeMap::new();
        for (table, direction, entries) in [
            ("send", Direction::Send, &self.send),
            ("receive", Direction::Receive, &self.receive),
        ] {
            for (key, target) in entries {
                let path = format!("{table}.{key}");
                let mut say = |severity, signal: Option<&str>, message: String| {
                    findings.push(Finding {
                        severity,
                        key: path.clone(),
                        signal: signal.map(str::to_string),
                        message,
                    })
                };
                let Some(q) = quantity(key).filter(|q| q.direction == direction) else {
                    let known: Vec<&str> = QUANTITIES
                        .iter()
                        .filter(|q| q.direction == direction)
                        .map(|q| q.key)
                        .collect();
                    say(
                        Severity::Error,
                        None,
                        format!(
                            "no quantity {key:?} to {table}; these are: {}",
                            known.join(", ")
                        ),
                    );
                    continue;
                };
                let Some((m, s)) = resolve(db, target) else {
                    say(Severity::Error, Some(target), unknown(db, target));
                    continue;
                };
                if let Some(other) = used.insert(target.clone(), path.clone()) {
                    say(
                        Severity::Error,
                        Some(target),
                        format!("{other} is on this signal as well"),
                    );
                }
                match directions.insert(m.name.clone(), direction) {
                    Some(d) if d != direction => say(
                        Severity::Error,
                        Some(&m.name),
                        format!(
                            "message {} both sent and received: a frame has one sender",
                            m.name
                        ),
                    ),
                    _ => {}
                }
                let values = self.enums.get(key);
                for problem in carries(q, s, values) {
                    say(Severity::Error, Some(target), problem);
                }
            }
        }
        for (name, entry) in &self.messages {
            let path = format!("messages.{name}");
            let Some(m) = db.by_name(name) else {
                findings.push(Finding {
                    severity: Severity::Error,
                    key: path,
                    signal: Some(name.clone()),
                    message: format!("the DBC has no message {name}"),
                });
                continue;
            };
            findings.extend(check_message(m, entry, &path, &used));
        }
        for (key, values) in &self.enums {
            let Some(Need::Enum(names)) = quantity(key).map(|q| q.need) else {
                findings.push(Finding {
                    severity: Severity::Error,
                    key: format!("enums.{key}"),
                    signal: None,
                    message: format!("{key} is not an enumerated quantity"),
                });
                continue;
            };
            for name in values.keys().filter(|n| !names.contains(&n.as_str())) {
                findings.push(Finding {
                    severity: Severity::Error,
                    key: format!("enums.{key}.{name}"),
                    signal: None,
                    message: format!(
                        "{key} has no value {name:?}; its values are {}",
                        names.join(", ")
                    ),
                });
            }
        }
        if self.send.is_empty() && self.receive.is_empty() {
            findings.push(Finding {
                severity: Severity::Warning,
                key: String::new(),
                signal: None,
                message: "the map binds no quantity: nothing would be sent or read".into(),
            });
        }
        findings
    }
}

/// The message and signal of "MESSAGE.Signal".
fn resolve<'a>(db: &'a Database, target: &str) -> Option<(&'a FrameLayout, &'a SignalLayout)> {
    let (message, signal) = target.split_once('.')?;
    let m = db.by_name(message)?;
    Some((m, &m.signals[m.signal(signal)?]))
}

/// Why "MESSAGE.Signal" resolves to nothing.
fn unknown(db: &Database, target: &str) -> String {
    let Some((message, signal)) = target.split_once('.') else {
        return format!("{target:?} is not MESSAGE.Signal");
    };
    match db.by_name(message) {
        None => format!("the DBC has no message {message}"),
        Some(m) => format!(
            "message {message} has no signal {signal}; it has {}",
            m.signals
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A unit's size in `unit`'s terms: how many `unit` one `other` is.
pub(crate) fn unit_scale(unit: &str, other: &str) -> Option<f64> {
    const SCALES: [(&str, &str, f64); 8] = [
        ("um", "mm", 1e3),
        ("um", "m", 1e6),
        ("N", "kN", 1e3),
        ("s", "ms", 1e-3),
        ("s", "us", 1e-6),
        ("V", "mV", 1e-3),
        ("rpm", "Hz", 60.0),
        ("rpm", "1/min", 1.0),
    ];
    if unit == other {
        return Some(1.0);
    }
    SCALES
        .iter()
        .find(|(u, o, _)| *u == unit && *o == other)
        .map(|(_, _, k)| *k)
}

/// The raw range of a signal's bits.
fn raw_range(s: &SignalLayout) -> (f64, f64) {
    let n = i32::from(s.size_bits);
    match s.raw {
        RawKind::Unsigned => (0.0, 2f64.powi(n) - 1.0),
        RawKind::Signed => (-(2f64.powi(n - 1)), 2f64.powi(n - 1) - 1.0),
        RawKind::Float32 => (-f64::from(f32::MAX), f64::from(f32::MAX)),
        RawKind::Float64 => (-f64::MAX, f64::MAX),
    }
}

/// The physical range the signal's bits and its DBC range allow (the DBC's [0|0] is none).
fn physical_range(s: &SignalLayout) -> (f64, f64) {
    let (lo, hi) = raw_range(s);
    let (a, b) = (lo * s.factor + s.offset, hi * s.factor + s.offset);
    let (bits_lo, bits_hi) = (a.min(b), a.max(b));
    if s.min == 0.0 && s.max == 0.0 {
        (bits_lo, bits_hi)
    } else {
        (s.min.max(bits_lo), s.max.min(bits_hi))
    }
}

/// Why `s` cannot carry `q`, if it cannot.
fn carries(
    q: &Quantity,
    s: &SignalLayout,
    values: Option<&BTreeMap<String, String>>,
) -> Vec<String> {
    let mut problems = Vec::new();
    let float = matches!(s.raw, RawKind::Float32 | RawKind::Float64);
    // Whole raw values for the physical values lo..=hi, one raw step per unit.
    let integer_values = |lo: f64, hi: f64| {
        let (a, b) = physical_range(s);
        let whole = float || (s.factor == 1.0 && s.offset.fract() == 0.0);
        whole && a <= lo && b >= hi
    };
    match q.need {
        Need::Scalar {
            unit,
            step,
            min,
            max,
        } => {
            let Some(k) = unit_scale(unit, &s.unit) else {
                problems.push(format!(
                    "unit {:?}: {} is in {unit:?} (or a unit touchdown converts)",
                    s.unit, q.key
                ));
                return problems;
            };
            let carried_step = if float { 0.0 } else { s.factor.abs() * k };
            if carried_step > step * (1.0 + 1e-9) {
                problems.push(format!(
                    "steps of {carried_step} {unit} where touchdown's protocol carries {step} {unit}"
                ));
            }
            let (lo, hi) = physical_range(s);
            let (lo, hi) = (lo * k, hi * k);
            if lo > min || hi < max {
                problems.push(format!(
                    "carries {lo}..{hi} {unit}; {} needs {min}..{max} {unit}",
                    q.key
                ));
            }
        }
        Need::Flag => {
            if !integer_values(0.0, 1.0) {
                problems.push("a flag needs the raw values 0 and 1 (factor 1, offset 0)".into());
            }
        }
        Need::Count { max } => {
            if !integer_values(0.0, max) {
                problems.push(format!(
                    "a count to {max} needs whole raw values 0..{max} (factor 1, offset 0)"
                ));
            }
        }
        Need::Enum(names) => {
            for name in names {
                let theirs = values
                    .and_then(|v| v.get(*name))
                    .map_or(*name, String::as_str);
                if !s.values.iter().any(|(_, v)| v == theirs) {
                    problems.push(format!(
                        "its value table has no {theirs:?} for {}'s {name:?} (map it under [enums.{}])",
                        q.key, q.key
                    ));
                }
            }
        }
    }
    problems
}

/// The bits a signal covers, as a mask per byte.
fn bit_mask(s: &SignalLayout, len: usize) -> Vec<u8> {
    let mut ones = vec![0u8; len];
    s.insert(&mut ones, u64::MAX);
    ones
}

fn overlaps(a: &[u8], b: &[u8]) -> bool {
    a.iter().zip(b).any(|(x, y)| x & y != 0)
}

/// The checks of one message's entry: counter, checksum, their bits against the data's.
fn check_message(
    m: &FrameLayout,
    entry: &MessageEntry,
    path: &str,
    used: &BTreeMap<String, String>,
) -> Vec<Finding> {
    let mut findings = Vec::new();
    let mut say = |key: String, signal: String, message: String| {
        findings.push(Finding {
            severity: Severity::Error,
            key,
            signal: Some(signal),
            message,
        })
    };
    let data: Vec<&SignalLayout> = m
        .signals
        .iter()
        .filter(|s| used.contains_key(&format!("{}.{}", m.name, s.name)))
        .collect();
    let mut special: Vec<(String, &SignalLayout)> = Vec::new();
    if let Some(counter) = &entry.counter {
        let key = format!("{path}.counter");
        match m.signal(counter).map(|i| &m.signals[i]) {
            None => say(
                key,
                format!("{}.{counter}", m.name),
                format!("message {} has no signal {counter}", m.name),
            ),
            Some(s) if s.raw != RawKind::Unsigned || s.factor != 1.0 || s.offset != 0.0 => say(
                key,
                format!("{}.{counter}", m.name),
                "a rolling counter must be unsigned raw (factor 1, offset 0)".into(),
            ),
            Some(s) => special.push((key, s)),
        }
    }
    if let Some(c) = &entry.checksum {
        let key = format!("{path}.checksum");
        let name = format!("{}.{}", m.name, c.signal);
        match checksum_of(m, c) {
            Err(why) => say(key, name, why),
            Ok((_, s)) => special.push((key, s)),
        }
    }
    for (key, s) in &special {
        let mask = bit_mask(s, m.len);
        for d in &data {
            if overlaps(&mask, &bit_mask(d, m.len)) {
                say(
                    key.clone(),
                    format!("{}.{}", m.name, s.name),
                    format!("its bits overlap the data signal {}", d.name),
                );
            }
        }
    }
    if let [(_, a), (key, b)] = special.as_slice()
        && overlaps(&bit_mask(a, m.len), &bit_mask(b, m.len))
    {
        say(
            key.clone(),
            format!("{}.{}", m.name, b.name),
            format!("the checksum's bits overlap the counter {}", a.name),
        );
    }
    findings
}

/// The checksum an entry declares, and its signal.
pub fn checksum_of<'a>(
    m: &'a FrameLayout,
    c: &ChecksumEntry,
) -> Result<(Checksum, &'a SignalLayout), String> {
    let s = m
        .signal(&c.signal)
        .map(|i| &m.signals[i])
        .ok_or_else(|| format!("message {} has no signal {}", m.name, c.signal))?;
    let lsb_byte = {
        let mut probe = vec![0u8; m.len];
        s.insert(&mut probe, u64::MAX);
        let bytes: Vec<usize> = (0..m.len).filter(|&i| probe[i] != 0).collect();
        match bytes.as_slice() {
            [b] if probe[*b] == 0xFF && s.size_bits == 8 => *b,
            _ => return Err("a checksum is a whole byte: 8 bits at a byte boundary".into()),
        }
    };
    let algorithm = match (c.algorithm.as_str(), c.data_id) {
        ("crc8-sae-j1850", None) => Algorithm::Crc8SaeJ1850,
        ("crc8-h2f", None) => Algorithm::Crc8H2f,
        ("e2e-profile1", Some(data_id)) => Algorithm::E2eProfile1 { data_id },
        ("e2e-profile1", None) => return Err("e2e-profile1 needs its data_id".into()),
        ("xor", None) => Algorithm::Xor,
        ("sum", None) => Algorithm::Sum,
        (known @ ("crc8-sae-j1850" | "crc8-h2f" | "xor" | "sum"), Some(_)) => {
            return Err(format!("{known} takes no data_id"));
        }
        (other, _) => {
            return Err(format!(
                "algorithm {other:?}: crc8-sae-j1850, crc8-h2f, e2e-profile1, xor or sum"
            ));
        }
    };
    let [first, last] = c.bytes;
    let checksum = Checksum {
        algorithm,
        byte: lsb_byte,
        covers: first..last.saturating_add(1),
    };
    if first > last || !checksum.fits(m.len) {
        return Err(format!(
            "bytes [{first}, {last}] are not a range within the {} data bytes",
            m.len
        ));
    }
    Ok((checksum, s))
}
