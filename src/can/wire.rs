//! A signal map compiled over its DBC: what both ends of the link put into each frame and take
//! out of it. The bridge and the reference controller speak through a [`Wire`], the built-in
//! protocol ([`Wire::builtin`], `configs/touchdown.dbc` with [`SignalMap::builtin`]) and a
//! user's DBC and map alike.
//!
//! - Values travel as [`Values`], one slot per quantity of [`QUANTITIES`] in touchdown's units
//!   (an enumeration as its variant's index in touchdown's names); `None` is a quantity not
//!   known now (a message whose quantities are all unknown is not sent).
//! - Encoding writes each signal that no quantity drives at its DBC start value
//!   (`GenSigStartValue`), then the rolling counter, then the checksum over the finished bytes.
//! - Decoding checks the frame's kind and length, its checksum and each bound signal's range
//!   and value table before it gives a value; a frame that fails is an [`RxError`] naming it.
//! - [`Sequences`] judges each received message's rolling counter, of any width.
//! - [`Schedule`] says which messages are due: at their cycle time (the map's, else the DBC's
//!   `GenMsgCycleTime`), at once when a flag or enumeration they carry changes, and a message
//!   without a cycle time whenever one of its values changes.

use super::checksum::Checksum;
use super::codec::{Frame, MAX_DATA_BYTES};
use super::dbc::EMBEDDED_DBC;
use super::layout::{Database, FrameLayout, LayoutError, RawKind};
use super::map::{
    Direction, Need, QUANTITIES, Severity, SignalMap, checksum_of, quantity, unit_scale,
};

/// Slots of [`Values`].
pub const SLOTS: usize = QUANTITIES.len();

/// One value per quantity of [`QUANTITIES`], in its unit; `None` where not known.
pub type Values = [Option<f64>; SLOTS];

/// The slot of each quantity in [`Values`]: its index in [`QUANTITIES`], found at compile time
/// (a key that is not there fails the build).
pub mod slot {
    #![allow(missing_docs)]
    use super::QUANTITIES;

    const fn same(a: &str, b: &str) -> bool {
        let (a, b) = (a.as_bytes(), b.as_bytes());
        if a.len() != b.len() {
            return false;
        }
        let mut i = 0;
        while i < a.len() {
            if a[i] != b[i] {
                return false;
            }
            i += 1;
        }
        true
    }

    const fn of(key: &str) -> usize {
        let mut i = 0;
        while i < QUANTITIES.len() {
            if same(QUANTITIES[i].key, key) {
                return i;
            }
            i += 1;
        }
        panic!("no such quantity")
    }

    pub const JOURNAL_X_A: usize = of("journal_x_a");
    pub const JOURNAL_Y_A: usize = of("journal_y_a");
    pub const JOURNAL_X_B: usize = of("journal_x_b");
    pub const JOURNAL_Y_B: usize = of("journal_y_b");
    pub const SPEED: usize = of("speed");
    pub const BUS_VOLTAGE: usize = of("bus_voltage");
    pub const POWER_GOOD: usize = of("power_good");
    pub const MAINS_PRESENT: usize = of("mains_present");
    pub const CONTACT_A: usize = of("contact_a");
    pub const CONTACT_B: usize = of("contact_b");
    pub const BACKWARD_WHIRL: usize = of("backward_whirl");
    pub const FORCE_A: usize = of("force_a");
    pub const FORCE_B: usize = of("force_b");
    pub const BALL_TEMP_A: usize = of("ball_temp_a");
    pub const BALL_TEMP_B: usize = of("ball_temp_b");
    pub const DROPS_TO_FAILURE: usize = of("drops_to_failure");
    pub const DROP_DAMAGE: usize = of("drop_damage");
    pub const EMULATOR_STATE: usize = of("emulator_state");
    pub const SIM_TIME: usize = of("sim_time");
    pub const OVERRUNS: usize = of("overruns");
    pub const LEVITATION_ENABLE: usize = of("levitation_enable");
    pub const AMPLIFIER_ENABLE: usize = of("amplifier_enable");
    pub const BRAKE: usize = of("brake");
    pub const RELEVITATE: usize = of("relevitate");
    pub const SPEED_SETPOINT: usize = of("speed_setpoint");
    pub const SHUTDOWN_REQUEST: usize = of("shutdown_request");
    pub const SHUTDOWN_REASON: usize = of("shutdown_reason");
    pub const CONTROLLER_ALIVE: usize = of("controller_alive");
    pub const CONTROLLER_STATE: usize = of("controller_state");
}

/// Why a DBC and a map cannot make a wire.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The DBC's layouts.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The map's errors against the DBC, as `touchdown can check` gives them.
    #[error("the signal map does not fit the DBC:\n{0}")]
    Map(String),
}

/// Why a received frame is not used. Every variant names the frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RxError {
    /// No mapped message has the id (of its kind, standard or extended).
    #[error("CAN frame 0x{id:X}: no message of the map has this id")]
    UnknownId {
        /// The id.
        id: u32,
    },
    /// A message this end sends, received.
    #[error("CAN frame 0x{id:X} ({message}): this end sends it, it does not receive it")]
    WrongDirection {
        /// The id.
        id: u32,
        /// Its message.
        message: String,
    },
    /// A remote frame, or a frame of the wrong format (FD or classic).
    #[error("CAN frame 0x{id:X} ({message}): {what}, the DBC says {expected}")]
    WrongFormat {
        /// The id.
        id: u32,
        /// Its message.
        message: String,
        /// What came.
        what: &'static str,
        /// What the DBC says.
        expected: &'static str,
    },
    /// A length other than the DBC's.
    #[error("CAN frame 0x{id:X} ({message}): {got} data bytes, the DBC says {expected}")]
    WrongLength {
        /// The id.
        id: u32,
        /// Its message.
        message: String,
        /// The DBC's.
        expected: usize,
        /// The frame's.
        got: usize,
    },
    /// The checksum byte does not hold the checksum.
    #[error("CAN frame 0x{id:X} ({message}): checksum 0x{got:02X}, the data give 0x{expected:02X}")]
    Checksum {
        /// The id.
        id: u32,
        /// Its message.
        message: String,
        /// What the data give.
        expected: u8,
        /// What the frame holds.
        got: u8,
    },
    /// A bound signal's value outside its DBC range or value table.
    #[error("CAN frame 0x{id:X} ({message}): signal {signal} is {value}, {why}")]
    OutOfRange {
        /// The id.
        id: u32,
        /// Its message.
        message: String,
        /// The signal.
        signal: String,
        /// Its value (raw for a value table).
        value: f64,
        /// What it should be.
        why: String,
    },
}

/// How a quantity becomes its signal's physical value and back.
#[derive(Debug, Clone, PartialEq)]
enum Conversion {
    /// signal = quantity / units, units being how many of the quantity's unit one of the
    /// signal's is (1 for flags and counts).
    Scale(f64),
    /// An enumeration: the DBC raw value of each of touchdown's names, by index.
    Enum(Vec<u64>),
}

/// A quantity bound to a signal.
#[derive(Debug, Clone, PartialEq)]
struct Binding {
    signal: usize,
    slot: usize,
    conversion: Conversion,
    /// A flag or an enumeration: a change is sent at once.
    discrete: bool,
}

/// One mapped message.
#[derive(Debug, Clone, PartialEq)]
pub struct WireMessage {
    /// Its layout.
    pub layout: FrameLayout,
    /// Who sends it: [`Direction::Send`], the emulator; [`Direction::Receive`], the controller.
    pub direction: Direction,
    bindings: Vec<Binding>,
    /// The binding of each signal, if any.
    bound: Vec<Option<usize>>,
    counter: Option<usize>,
    checksum: Option<Checksum>,
    /// Each signal's start bits.
    start_bits: Vec<u64>,
    /// Its send period; `None` for a message sent on change.
    pub period_s: Option<f64>,
    /// A received message's silence past this is an event.
    pub timeout_s: Option<f64>,
}

impl WireMessage {
    /// The slots it carries.
    pub fn slots(&self) -> impl Iterator<Item = usize> + '_ {
        self.bindings.iter().map(|b| b.slot)
    }

    /// Whether it has a rolling counter.
    pub fn has_counter(&self) -> bool {
        self.counter.is_some()
    }

    /// The modulus of its rolling counter (2^width), if it has one.
    pub fn counter_modulus(&self) -> Option<u64> {
        self.counter
            .map(|i| 1u64 << self.layout.signals[i].size_bits.min(63))
    }
}

/// A received frame's message and rolling counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// Its message's index in [`Wire::messages`].
    pub message: usize,
    /// Its rolling counter, if the message has one.
    pub counter: Option<u64>,
}

/// A map over its DBC, ready for frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Wire {
    messages: Vec<WireMessage>,
    /// The DBC text and the map, as loaded (for the run log).
    pub dbc_text: String,
    /// See `dbc_text`.
    pub map: SignalMap,
}

impl Wire {
    /// The wire of `map` over the DBC text `dbc_text`; refused with every error
    /// [`SignalMap::check`] finds.
    pub fn new(dbc_text: &str, map: &SignalMap) -> Result<Self, WireError> {
        let db = Database::parse(dbc_text)?;
        let errors: Vec<String> = map
            .check(&db)
            .into_iter()
            .filter(|f| f.severity == Severity::Error)
            .map(|f| match &f.signal {
                Some(s) => format!("  {}: {s}: {}", f.key, f.message),
                None => format!("  {}: {}", f.key, f.message),
            })
            .collect();
        if !errors.is_empty() {
            return Err(WireError::Map(errors.join("\n")));
        }
        let mut messages: Vec<WireMessage> = Vec::new();
        for (table, direction) in [
            (&map.send, Direction::Send),
            (&map.receive, Direction::Receive),
        ] {
            for (key, target) in table {
                let (Some(q), Some((name, signal))) = (quantity(key), target.split_once('.'))
                else {
                    continue;
                };
                let Some(layout) = db.by_name(name) else {
                    continue;
                };
                let index = match messages.iter().position(|m| m.layout.name == name) {
                    Some(i) => i,
                    None => {
                        messages.push(message(layout, direction, map));
                        messages.len() - 1
                    }
                };
                let m = &mut messages[index];
                let Some(s) = layout.signal(signal) else {
                    continue;
                };
                let sig = &layout.signals[s];
                let conversion = match q.need {
                    Need::Scalar { unit, .. } => {
                        Conversion::Scale(unit_scale(unit, &sig.unit).unwrap_or(1.0))
                    }
                    Need::Flag | Need::Count { .. } => Conversion::Scale(1.0),
                    Need::Enum(names) => Conversion::Enum(
                        names
                            .iter()
                            .map(|n| {
                                let theirs = map
                                    .enums
                                    .get(key)
                                    .and_then(|v| v.get(*n))
                                    .map_or(*n, String::as_str);
                                sig.values
                                    .iter()
                                    .find(|(_, v)| v == theirs)
                                    .map_or(0, |(raw, _)| *raw as u64)
                            })
                            .collect(),
                    ),
                };
                let slot = QUANTITIES.iter().position(|x| x.key == q.key).unwrap_or(0);
                m.bound[s] = Some(m.bindings.len());
                m.bindings.push(Binding {
                    signal: s,
                    slot,
                    conversion,
                    discrete: matches!(q.need, Need::Flag | Need::Enum(_)),
                });
            }
        }
        Ok(Self {
            messages,
            dbc_text: dbc_text.to_string(),
            map: map.clone(),
        })
    }

    /// touchdown's own protocol: `configs/touchdown.dbc` with [`SignalMap::builtin`].
    pub fn builtin() -> Result<Self, WireError> {
        Self::new(EMBEDDED_DBC, &SignalMap::builtin())
    }

    /// The mapped messages.
    pub fn messages(&self) -> &[WireMessage] {
        &self.messages
    }

    /// The index of the message named `name`.
    pub fn message_named(&self, name: &str) -> Option<usize> {
        self.messages.iter().position(|m| m.layout.name == name)
    }

    /// The mapped message of a frame's id.
    pub fn message_of(&self, frame: &Frame) -> Option<usize> {
        self.messages
            .iter()
            .position(|m| m.layout.id == frame.id && m.layout.extended == frame.extended)
    }

    /// Encodes message `index` from `values` with rolling counter `counter` (modulo its
    /// width), sealing its checksum. Values round to the nearest raw value and saturate at the
    /// signal's width; unknown ones take the start value. Allocation-free.
    pub fn encode(&self, index: usize, values: &Values, counter: u64) -> Frame {
        let m = &self.messages[index];
        let l = &m.layout;
        let mut frame = Frame {
            id: l.id,
            extended: l.extended,
            fd: l.fd,
            len: l.len as u8,
            ..Frame::default()
        };
        let data = &mut frame.data[..l.len.min(MAX_DATA_BYTES)];
        let bits_of = |i: usize| {
            if m.counter == Some(i) {
                return counter;
            }
            let value = m.bound[i].and_then(|b| {
                let b = &m.bindings[b];
                values[b.slot].map(|v| (b, v))
            });
            match value {
                Some((b, v)) => match &b.conversion {
                    Conversion::Scale(units) => l.signals[i].bits_of(v / units),
                    Conversion::Enum(raw) => raw
                        .get(v.max(0.0) as usize)
                        .copied()
                        .unwrap_or(m.start_bits[i]),
                },
                None => m.start_bits[i],
            }
        };
        // The buffer is the layout's length (checked when the DBC loads), so this cannot fail.
        if l.encode_by(data, bits_of).is_ok()
            && let Some(c) = &m.checksum
        {
            c.seal(data);
        }
        frame
    }

    /// The rolling counter in a frame of message `index`, if it has one.
    pub fn counter_of(&self, index: usize, frame: &Frame) -> Option<u64> {
        let m = &self.messages[index];
        let data = frame.data.get(..m.layout.len)?;
        m.counter.map(|c| m.layout.signals[c].extract(data))
    }

    /// Writes `counter` into a frame of message `index` and seals its checksum again.
    pub fn recount(&self, index: usize, frame: &mut Frame, counter: u64) {
        let m = &self.messages[index];
        let (Some(c), Some(data)) = (m.counter, frame.data.get_mut(..m.layout.len)) else {
            return;
        };
        m.layout.signals[c].insert(data, counter);
        if let Some(checksum) = &m.checksum {
            checksum.seal(data);
        }
    }

    /// Decodes a frame into `values` (the slots its message carries) at the end that sends the
    /// messages of direction `own`; the frame is refused, and `values` left as they were, if
    /// anything in it is wrong, a message of `own` included.
    pub fn decode(
        &self,
        frame: &Frame,
        own: Direction,
        values: &mut Values,
    ) -> Result<Received, RxError> {
        let index = self
            .message_of(frame)
            .ok_or(RxError::UnknownId { id: frame.id })?;
        let m = &self.messages[index];
        let l = &m.layout;
        let named = || l.name.clone();
        let format = |fd: bool| {
            if fd {
                "a CAN FD frame"
            } else {
                "a classic frame"
            }
        };
        if frame.remote || frame.fd != l.fd {
            return Err(RxError::WrongFormat {
                id: frame.id,
                message: named(),
                what: if frame.remote {
                    "a remote frame"
                } else {
                    format(frame.fd)
                },
                expected: format(l.fd),
            });
        }
        if usize::from(frame.len) != l.len {
            return Err(RxError::WrongLength {
                id: frame.id,
                message: named(),
                expected: l.len,
                got: usize::from(frame.len),
            });
        }
        let data = &frame.data[..l.len];
        if let Some(c) = &m.checksum
            && !c.holds(data)
        {
            return Err(RxError::Checksum {
                id: frame.id,
                message: named(),
                expected: c.compute(data),
                got: data[c.byte],
            });
        }
        let selector = l.selector(data);
        let mut decoded = [None; SLOTS];
        for b in &m.bindings {
            if !l.carries(b.signal, selector) {
                continue;
            }
            let s = &l.signals[b.signal];
            let bits = s.extract(data);
            let bad = |value: f64, why: String| RxError::OutOfRange {
                id: frame.id,
                message: named(),
                signal: s.name.clone(),
                value,
                why,
            };
            decoded[b.slot] = Some(match &b.conversion {
                Conversion::Enum(raw) => {
                    raw.iter().position(|&r| r == bits).ok_or_else(|| {
                        bad(bits as f64, "not a value the map gives a meaning".into())
                    })? as f64
                }
                Conversion::Scale(units) => {
                    let v = s.physical(bits);
                    let ranged = !(s.min == 0.0 && s.max == 0.0);
                    let slack = 1e-9 * (s.max - s.min).abs();
                    if !v.is_finite() || (ranged && (v < s.min - slack || v > s.max + slack)) {
                        return Err(bad(
                            v,
                            format!("outside the DBC range {}..={}", s.min, s.max),
                        ));
                    }
                    v * units
                }
            });
        }
        // Last, so that a frame wrong in itself is counted as that wherever it came from.
        if m.direction == own {
            return Err(RxError::WrongDirection {
                id: frame.id,
                message: named(),
            });
        }
        for (slot, v) in decoded.iter().enumerate() {
            if v.is_some() {
                values[slot] = *v;
            }
        }
        Ok(Received {
            message: index,
            counter: m.counter.map(|i| l.signals[i].extract(data)),
        })
    }
}

/// A message of `layout` with its entry in the map (no bindings yet).
fn message(layout: &FrameLayout, direction: Direction, map: &SignalMap) -> WireMessage {
    let entry = map.messages.get(&layout.name).cloned().unwrap_or_default();
    let counter = entry.counter.as_deref().and_then(|c| layout.signal(c));
    let checksum = entry
        .checksum
        .as_ref()
        .and_then(|c| checksum_of(layout, c).ok())
        .map(|(c, _)| c);
    let cycle_ms = entry
        .cycle_time_ms
        .or(layout.cycle_time_ms)
        .filter(|&ms| ms > 0);
    let start_bits = layout
        .signals
        .iter()
        .map(|s| {
            let raw = s.start_raw.unwrap_or(0.0);
            match s.raw {
                RawKind::Float32 | RawKind::Float64 => s.bits_of(raw * s.factor + s.offset),
                // The start value is raw: its bits as the signal's width holds them.
                _ => (raw as i64 as u64) & width_mask(s.size_bits),
            }
        })
        .collect();
    WireMessage {
        layout: layout.clone(),
        direction,
        bindings: Vec::new(),
        bound: vec![None; layout.signals.len()],
        counter,
        checksum,
        start_bits,
        period_s: cycle_ms.map(|ms| f64::from(ms) * 1e-3),
        timeout_s: entry.timeout_ms.map(|ms| f64::from(ms) * 1e-3),
    }
}

fn width_mask(bits: u8) -> u64 {
    if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    }
}

/// What a frame's rolling counter says about the frames of its message before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sequence {
    /// The first frame of its message, or one without a counter.
    First,
    /// One more than the last (wrapping).
    InSequence,
    /// `missing` frames are missing before this one.
    Gap {
        /// How many.
        missing: u64,
    },
    /// A frame counted missing, arrived late: reordered, not lost.
    Reordered,
    /// A counter already seen: a frozen counter or a duplicated frame.
    Repeated,
}

/// The rolling-counter state of one message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct CounterState {
    last: Option<u64>,
    /// Bit k: the counter k + 1 behind `last` was missing and may still arrive.
    missing: u16,
}

/// Judges each received message's rolling counter against the highest seen of it. Ahead by 2
/// to `window` is a gap; behind by 1 to `window` − 1 a late frame, reordered if it was missing,
/// else repeated. The window is half the counter's range, at most 8: a 4-bit counter (AUTOSAR
/// E2E profile 1's) cannot tell a gap of 9 from a late frame, and a wider one is not trusted
/// further.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sequences {
    states: Vec<CounterState>,
}

impl Sequences {
    /// A tracker for `wire`'s messages.
    pub fn new(wire: &Wire) -> Self {
        Self {
            states: vec![CounterState::default(); wire.messages.len()],
        }
    }

    /// Notes a received frame and classifies its counter.
    pub fn observe(&mut self, wire: &Wire, r: &Received) -> Sequence {
        let (Some(got), Some(modulus), Some(state)) = (
            r.counter,
            wire.messages[r.message].counter_modulus(),
            self.states.get_mut(r.message),
        ) else {
            return Sequence::First;
        };
        let window = (modulus / 2).clamp(1, 8);
        let Some(last) = state.last else {
            state.last = Some(got);
            return Sequence::First;
        };
        let ahead = got.wrapping_sub(last) % modulus;
        if ahead == 0 || ahead > window {
            let behind = (last.wrapping_sub(got) % modulus).max(1);
            let bit = if behind <= 16 {
                1u16 << (behind - 1)
            } else {
                0
            };
            return if state.missing & bit != 0 {
                state.missing &= !bit;
                Sequence::Reordered
            } else {
                Sequence::Repeated
            };
        }
        // Shift the missing set to the new highest, adding those skipped.
        let mut missing = if ahead >= 16 {
            0
        } else {
            state.missing << ahead
        };
        for skipped in 1..ahead {
            missing |= 1 << (ahead - skipped - 1);
        }
        // Only counters less than the window behind can still be told apart.
        let keep = (1u32 << (window - 1).min(16)) - 1;
        state.missing = missing & keep as u16;
        state.last = Some(got);
        if ahead == 1 {
            Sequence::InSequence
        } else {
            Sequence::Gap { missing: ahead - 1 }
        }
    }
}

/// Which of one end's messages are due, from the values it has now.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Per message: when last sent, and its values as sent.
    last_s: Vec<Option<f64>>,
    sent: Vec<Values>,
    counters: Vec<u64>,
    sender: Direction,
}

impl Schedule {
    /// The schedule of the messages `sender` sends.
    pub fn new(wire: &Wire, sender: Direction) -> Self {
        let n = wire.messages.len();
        Self {
            last_s: vec![None; n],
            sent: vec![[None; SLOTS]; n],
            counters: vec![0; n],
            sender,
        }
    }

    /// Calls `send` with each message due at `now_s` and its frame. A message is due when it
    /// carries a known value and: it was never sent, or its period has passed (half a
    /// millisecond early counts: values come at a 1 kHz rate), or a flag or enumeration of it
    /// changed, or a value in `urgent` (slots) changed, or, for a message without a period,
    /// any of its values changed.
    pub fn due(
        &mut self,
        wire: &Wire,
        now_s: f64,
        values: &Values,
        urgent: &[usize],
        mut send: impl FnMut(usize, Frame),
    ) {
        for (i, m) in wire.messages.iter().enumerate() {
            if m.direction != self.sender {
                continue;
            }
            let known = m.bindings.iter().any(|b| values[b.slot].is_some());
            if !known {
                self.last_s[i] = None;
                continue;
            }
            let sent = &self.sent[i];
            let changed = |b: &Binding| sent[b.slot] != values[b.slot];
            let due = match (self.last_s[i], m.period_s) {
                (None, _) => true,
                (Some(last), Some(period)) => {
                    now_s - last >= period - 5e-4
                        || m.bindings
                            .iter()
                            .any(|b| changed(b) && (b.discrete || urgent.contains(&b.slot)))
                }
                (Some(_), None) => m.bindings.iter().any(changed),
            };
            if !due {
                continue;
            }
            let frame = wire.encode(i, values, self.counters[i]);
            self.counters[i] =
                self.counters[i].wrapping_add(1) % m.counter_modulus().unwrap_or(1 << 32);
            self.last_s[i] = Some(now_s);
            for b in &m.bindings {
                self.sent[i][b.slot] = values[b.slot];
            }
            send(i, frame);
        }
    }
}
