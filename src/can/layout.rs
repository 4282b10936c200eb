//! Any DBC's frame layouts, loaded at run time: Intel and Motorola byte order, signed and
//! unsigned integers and IEEE floats (`SIG_VALTYPE_`) of any width up to 64 bits, 11- and 29-bit
//! ids, CAN FD frames up to 64 bytes, simple multiplexing, value tables, factor, offset and range.
//! Encoding and decoding work on a caller's buffers and allocate nothing.
//!
//! Bit numbering is the DBC's (Vector, *DBC File Format Documentation* 1.0.1, `SG_`): bit k is
//! bit k % 8 of byte k / 8. An Intel (`@1`) signal's start bit is its least significant bit and
//! it runs up through the numbering; a Motorola (`@0`) signal's start bit is its most significant
//! bit and it runs down within a byte, then on to bit 7 of the next byte.

use can_dbc::{
    AttributeDefinition, AttributeValue, AttributeValueType, ByteOrder, Dbc, MessageId,
    MultiplexIndicator, SignalExtendedValueType, ValueType,
};

/// Largest CAN FD payload.
pub const MAX_FD_BYTES: usize = 64;
/// The payload lengths a CAN FD frame can have (ISO 11898-1:2015, the DLC table).
pub const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// Why a DBC's layouts cannot be loaded. Each names the message (and signal) at fault.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The text is not a DBC.
    #[error("the DBC does not parse: {0}")]
    Parse(String),
    /// A message that no frame can carry.
    #[error("DBC message {message}: {reason}")]
    Message {
        /// Its name.
        message: String,
        /// What is wrong.
        reason: String,
    },
    /// A signal that its message cannot carry.
    #[error("DBC signal {message}.{signal}: {reason}")]
    Signal {
        /// Its message.
        message: String,
        /// Its name.
        signal: String,
        /// What is wrong.
        reason: String,
    },
}

/// A buffer shorter than its message's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{got} data bytes where the message has {need}")]
pub struct ShortFrame {
    /// The buffer's length.
    pub got: usize,
    /// The frame's.
    pub need: usize,
}

/// How a signal's raw bits are a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawKind {
    /// Unsigned integer.
    Unsigned,
    /// Two's-complement integer.
    Signed,
    /// IEEE 754 binary32 (32 bits).
    Float32,
    /// IEEE 754 binary64 (64 bits).
    Float64,
}

/// Where a signal sits in its message's multiplexing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mux {
    /// In every frame.
    Plain,
    /// The multiplexor: its value says which multiplexed signals a frame carries.
    Multiplexor,
    /// In frames whose multiplexor has this value.
    When(u64),
}

/// One signal's place and meaning.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalLayout {
    /// Name.
    pub name: String,
    /// Start bit as the DBC gives it (LSB for Intel, MSB for Motorola).
    pub start_bit: u16,
    /// Width.
    pub size_bits: u8,
    /// Motorola (big-endian) rather than Intel.
    pub motorola: bool,
    /// How the raw bits are a number.
    pub raw: RawKind,
    /// physical = raw × factor + offset.
    pub factor: f64,
    /// See [`Self::factor`].
    pub offset: f64,
    /// Physical range (both 0: none given).
    pub min: f64,
    /// See [`Self::min`].
    pub max: f64,
    /// Unit.
    pub unit: String,
    /// Multiplexing.
    pub mux: Mux,
    /// Value table: raw value and name.
    pub values: Vec<(i64, String)>,
    /// `GenSigStartValue`, raw, if the DBC gives one.
    pub start_raw: Option<f64>,
    /// Least significant bit's position in the frame (k = byte × 8 + bit).
    lsb: u16,
}

/// One message's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameLayout {
    /// Name.
    pub name: String,
    /// CAN id (11 or 29 bits).
    pub id: u32,
    /// A 29-bit id.
    pub extended: bool,
    /// A CAN FD frame.
    pub fd: bool,
    /// Payload length in bytes.
    pub len: usize,
    /// `GenMsgCycleTime`, if set and not 0.
    pub cycle_time_ms: Option<u32>,
    /// Signals in DBC order.
    pub signals: Vec<SignalLayout>,
    /// Index of the multiplexor in [`Self::signals`], if multiplexed.
    pub multiplexor: Option<usize>,
}

/// Every message of a DBC.
#[derive(Debug, Clone, PartialEq)]
pub struct Database {
    /// In DBC order.
    pub messages: Vec<FrameLayout>,
}

/// The next bit of a Motorola signal, going from its MSB towards its LSB.
fn motorola_next(k: u16) -> u16 {
    if k.is_multiple_of(8) { k + 15 } else { k - 1 }
}

impl SignalLayout {
    /// The bytes the signal spans, first and last, and the shift of its LSB within the
    /// window they make: Intel bytes read little-endian from the LSB's byte up, Motorola bytes
    /// big-endian from the MSB's byte down to the LSB's (at most 9 bytes for 64 bits).
    fn window(&self) -> (usize, usize, u32) {
        let lsb = usize::from(self.lsb);
        let shift = (lsb % 8) as u32;
        if self.motorola {
            (usize::from(self.start_bit) / 8, lsb / 8, shift)
        } else {
            let last = (lsb + usize::from(self.size_bits) - 1) / 8;
            (lsb / 8, last, shift)
        }
    }

    fn mask(&self) -> u128 {
        (1u128 << self.size_bits) - 1
    }

    fn read_window(&self, data: &[u8]) -> (u128, usize, usize, u32) {
        let (first, last, shift) = self.window();
        let w = if self.motorola {
            data[first..=last]
                .iter()
                .fold(0u128, |w, &b| (w << 8) | u128::from(b))
        } else {
            data[first..=last]
                .iter()
                .rev()
                .fold(0u128, |w, &b| (w << 8) | u128::from(b))
        };
        (w, first, last, shift)
    }

    /// The raw bits from `data` (zero-extended).
    pub fn extract(&self, data: &[u8]) -> u64 {
        let (w, _, _, shift) = self.read_window(data);
        ((w >> shift) & self.mask()) as u64
    }

    /// Writes the low bits of `raw` into `data`, leaving every other bit as it was.
    pub fn insert(&self, data: &mut [u8], raw: u64) {
        let (w, first, last, shift) = self.read_window(data);
        let mask = self.mask() << shift;
        let mut w = (w & !mask) | ((u128::from(raw) << shift) & mask);
        if self.motorola {
            for b in data[first..=last].iter_mut().rev() {
                *b = w as u8;
                w >>= 8;
            }
        } else {
            for b in &mut data[first..=last] {
                *b = w as u8;
                w >>= 8;
            }
        }
    }

    /// The raw bits as a number: sign-extended, or a float's value.
    pub fn raw_value(&self, bits: u64) -> f64 {
        let n = u32::from(self.size_bits);
        match self.raw {
            RawKind::Unsigned => bits as f64,
            RawKind::Signed => {
                let shift = 64 - n;
                (((bits << shift) as i64) >> shift) as f64
            }
            RawKind::Float32 => f64::from(f32::from_bits(bits as u32)),
            RawKind::Float64 => f64::from_bits(bits),
        }
    }

    /// The physical value of raw bits.
    pub fn physical(&self, bits: u64) -> f64 {
        self.raw_value(bits) * self.factor + self.offset
    }

    /// The raw bits of a physical value: (value − offset) / factor, rounded to the nearest
    /// integer (ties to even, as cantools' Python `round`) and saturated to the width; a float
    /// signal's IEEE bits.
    pub fn bits_of(&self, physical: f64) -> u64 {
        let scaled = (physical - self.offset) / self.factor;
        let n = u32::from(self.size_bits);
        let mask = if n == 64 { u64::MAX } else { (1u64 << n) - 1 };
        match self.raw {
            RawKind::Float32 => u64::from((scaled as f32).to_bits()),
            RawKind::Float64 => scaled.to_bits(),
            // Casts saturate: a value past the width's range takes its end.
            RawKind::Unsigned => (scaled.round_ties_even() as u64).min(mask),
            RawKind::Signed => {
                let half = 1i64 << (n - 1).min(62);
                let raw = scaled.round_ties_even() as i64;
                let (lo, hi) = if n == 64 {
                    (i64::MIN, i64::MAX)
                } else {
                    (-half, half - 1)
                };
                (raw.clamp(lo, hi) as u64) & mask
            }
        }
    }
}

impl FrameLayout {
    /// Whether signal `i` is in a frame whose multiplexor reads `selector`.
    pub fn carries(&self, i: usize, selector: Option<u64>) -> bool {
        match self.signals[i].mux {
            Mux::Plain | Mux::Multiplexor => true,
            Mux::When(v) => selector == Some(v),
        }
    }

    /// The multiplexor's raw value in `data` (at least [`Self::len`] bytes), if the message is
    /// multiplexed.
    pub fn selector(&self, data: &[u8]) -> Option<u64> {
        self.multiplexor.map(|m| self.signals[m].extract(data))
    }

    fn check(&self, got: usize) -> Result<(), ShortFrame> {
        if got < self.len {
            return Err(ShortFrame {
                got,
                need: self.len,
            });
        }
        Ok(())
    }

    /// Decodes `data` (at least [`Self::len`] bytes): each signal's physical value into
    /// `values` (as long as [`Self::signals`]), `None` for a multiplexed signal the frame does
    /// not carry.
    pub fn decode(&self, data: &[u8], values: &mut [Option<f64>]) -> Result<(), ShortFrame> {
        self.check(data.len())?;
        let selector = self.selector(data);
        for (i, (s, v)) in self.signals.iter().zip(values.iter_mut()).enumerate() {
            *v = self
                .carries(i, selector)
                .then(|| s.physical(s.extract(data)));
        }
        Ok(())
    }

    /// Encodes `values` (physical, as long as [`Self::signals`]; `None`: the signal's start
    /// value, else 0) into `data` (at least [`Self::len`] bytes, zeroed first). A multiplexed
    /// signal goes only into a frame of its multiplexor value.
    pub fn encode(&self, values: &[Option<f64>], data: &mut [u8]) -> Result<(), ShortFrame> {
        self.encode_by(data, |i| {
            let s = &self.signals[i];
            match values[i] {
                Some(v) => s.bits_of(v),
                None => s.bits_of(s.start_raw.unwrap_or(0.0) * s.factor + s.offset),
            }
        })
    }

    /// Encodes each signal's raw bits (as long as [`Self::signals`]) into `data`, as
    /// [`Self::encode`] does physical values.
    pub fn encode_raw(&self, bits: &[u64], data: &mut [u8]) -> Result<(), ShortFrame> {
        self.encode_by(data, |i| bits[i])
    }

    /// Encodes each signal's raw bits as `bits_of(i)` gives them, as [`Self::encode`] does.
    pub fn encode_by(
        &self,
        data: &mut [u8],
        bits_of: impl Fn(usize) -> u64,
    ) -> Result<(), ShortFrame> {
        self.check(data.len())?;
        data[..self.len].fill(0);
        let selector = self.multiplexor.map(&bits_of);
        for (i, s) in self.signals.iter().enumerate() {
            if self.carries(i, selector) {
                s.insert(data, bits_of(i));
            }
        }
        Ok(())
    }

    /// The index of signal `name`.
    pub fn signal(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }
}

fn number(v: can_dbc::NumericValue) -> f64 {
    match v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    }
}

/// Whether the message's `VFrameFormat` attribute names a CAN FD format.
fn vframe_is_fd(dbc: &Dbc, id: MessageId) -> bool {
    let names = dbc.attribute_definitions.iter().find_map(|d| match d {
        AttributeDefinition::Message(n, AttributeValueType::Enum(values))
            if n == "VFrameFormat" =>
        {
            Some(values)
        }
        _ => None,
    });
    match dbc.resolved_message_attribute(id, "VFrameFormat") {
        Some(AttributeValue::String(s)) => s.ends_with("_FD"),
        Some(AttributeValue::Uint(i)) => names
            .and_then(|n| n.get(*i as usize))
            .is_some_and(|s| s.ends_with("_FD")),
        Some(AttributeValue::Int(i)) => names
            .and_then(|n| usize::try_from(*i).ok().and_then(|i| n.get(i)))
            .is_some_and(|s| s.ends_with("_FD")),
        _ => false,
    }
}

impl Database {
    /// Loads every message of the DBC text `text`.
    pub fn parse(text: &str) -> Result<Self, LayoutError> {
        let dbc = Dbc::try_from(text).map_err(|e| LayoutError::Parse(e.to_string()))?;
        let messages = dbc
            .messages
            .iter()
            .map(|m| frame_layout(&dbc, m))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, m) in messages.iter().enumerate() {
            if let Some(other) = messages[..i]
                .iter()
                .find(|o| o.id == m.id && o.extended == m.extended)
            {
                return Err(LayoutError::Message {
                    message: m.name.clone(),
                    reason: format!("id 0x{:X} is {}'s as well", m.id, other.name),
                });
            }
        }
        Ok(Self { messages })
    }

    /// The message of a received frame's id.
    pub fn by_id(&self, id: u32, extended: bool) -> Option<&FrameLayout> {
        self.messages
            .iter()
            .find(|m| m.id == id && m.extended == extended)
    }

    /// The message named `name`.
    pub fn by_name(&self, name: &str) -> Option<&FrameLayout> {
        self.messages.iter().find(|m| m.name == name)
    }
}

fn frame_layout(dbc: &Dbc, m: &can_dbc::Message) -> Result<FrameLayout, LayoutError> {
    let bad = |reason: String| LayoutError::Message {
        message: m.name.clone(),
        reason,
    };
    let (id, extended) = match m.id {
        MessageId::Standard(id) if id <= 0x7FF => (u32::from(id), false),
        MessageId::Extended(id) if id <= 0x1FFF_FFFF => (id, true),
        other => return Err(bad(format!("id {other:?} is not an 11- or 29-bit id"))),
    };
    let len = usize::try_from(m.size).unwrap_or(usize::MAX);
    let fd = vframe_is_fd(dbc, m.id) || len > 8;
    if fd && !FD_LENGTHS.contains(&len) {
        return Err(bad(format!(
            "length {len}: a CAN FD frame carries one of {FD_LENGTHS:?} bytes"
        )));
    }
    let cycle_time_ms = match dbc.resolved_message_attribute(m.id, "GenMsgCycleTime") {
        Some(AttributeValue::Uint(ms)) if *ms > 0 => Some(u32::try_from(*ms).unwrap_or(u32::MAX)),
        Some(AttributeValue::Int(ms)) if *ms > 0 => Some(u32::try_from(*ms).unwrap_or(u32::MAX)),
        _ => None,
    };
    let mut signals = Vec::with_capacity(m.signals.len());
    let mut multiplexor = None;
    for s in &m.signals {
        let layout = signal_layout(dbc, m, s, len)?;
        if layout.mux == Mux::Multiplexor {
            if multiplexor.is_some() {
                return Err(bad(format!(
                    "{} is a second multiplexor: only simple multiplexing is handled",
                    s.name
                )));
            }
            multiplexor = Some(signals.len());
        }
        signals.push(layout);
    }
    if multiplexor.is_none()
        && let Some(s) = signals.iter().find(|s| matches!(s.mux, Mux::When(_)))
    {
        return Err(bad(format!(
            "{} is multiplexed but there is no multiplexor",
            s.name
        )));
    }
    Ok(FrameLayout {
        name: m.name.clone(),
        id,
        extended,
        fd,
        len,
        cycle_time_ms,
        signals,
        multiplexor,
    })
}

fn signal_layout(
    dbc: &Dbc,
    m: &can_dbc::Message,
    s: &can_dbc::Signal,
    len: usize,
) -> Result<SignalLayout, LayoutError> {
    let bad = |reason: String| LayoutError::Signal {
        message: m.name.clone(),
        signal: s.name.clone(),
        reason,
    };
    let size_bits = u8::try_from(s.size)
        .ok()
        .filter(|n| (1..=64).contains(n))
        .ok_or_else(|| bad(format!("{} bits: a signal has 1 to 64", s.size)))?;
    let raw = match dbc.extended_value_type_for_signal(m.id, &s.name) {
        Some(SignalExtendedValueType::IEEEfloat32Bit) => RawKind::Float32,
        Some(SignalExtendedValueType::IEEEdouble64bit) => RawKind::Float64,
        _ if s.value_type == ValueType::Signed => RawKind::Signed,
        _ => RawKind::Unsigned,
    };
    match (raw, size_bits) {
        (RawKind::Float32, 32) | (RawKind::Float64, 64) => {}
        (RawKind::Float32 | RawKind::Float64, n) => {
            return Err(bad(format!(
                "an IEEE float of {n} bits: SIG_VALTYPE_ 1 is 32 bits, 2 is 64"
            )));
        }
        _ => {}
    }
    if !(s.factor.is_finite() && s.factor != 0.0 && s.offset.is_finite()) {
        return Err(bad(format!(
            "factor {} and offset {}: the factor must be non-zero, both finite",
            s.factor, s.offset
        )));
    }
    let mux = match s.multiplexer_indicator {
        MultiplexIndicator::Plain => Mux::Plain,
        MultiplexIndicator::Multiplexor => Mux::Multiplexor,
        MultiplexIndicator::MultiplexedSignal(v) => Mux::When(v),
        MultiplexIndicator::MultiplexorAndMultiplexedSignal(_) => {
            return Err(bad(
                "a multiplexor that is itself multiplexed: only simple multiplexing is handled"
                    .into(),
            ));
        }
    };
    let start_bit = u16::try_from(s.start_bit).unwrap_or(u16::MAX);
    let frame_bits = 8 * len;
    // The least significant bit, walking the signal's bits; every bit must be in the frame.
    let mut k = usize::from(start_bit);
    let motorola = s.byte_order == ByteOrder::BigEndian;
    for i in 0..usize::from(size_bits) {
        if k >= frame_bits {
            return Err(bad(format!(
                "start bit {} and {size_bits} bits run past the {len} data bytes",
                s.start_bit
            )));
        }
        if i + 1 < usize::from(size_bits) {
            k = if motorola {
                usize::from(motorola_next(k as u16))
            } else {
                k + 1
            };
        }
    }
    let lsb = if motorola { k as u16 } else { start_bit };
    let values = dbc
        .value_descriptions_for_signal(m.id, &s.name)
        .unwrap_or_default()
        .iter()
        .map(|v| (v.id, v.description.clone()))
        .collect();
    let start_raw = match dbc.resolved_signal_attribute(m.id, &s.name, "GenSigStartValue") {
        Some(AttributeValue::Uint(u)) => Some(*u as f64),
        Some(AttributeValue::Int(i)) => Some(*i as f64),
        Some(AttributeValue::Double(d)) => Some(*d),
        _ => None,
    };
    Ok(SignalLayout {
        name: s.name.clone(),
        start_bit,
        size_bits,
        motorola,
        raw,
        factor: s.factor,
        offset: s.offset,
        min: number(s.min),
        max: number(s.max),
        unit: s.unit.clone(),
        mux,
        values,
        start_raw,
        lsb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Motorola example of the DBC documentation's figure: a 12-bit signal with start bit
    /// (MSB) 7 covers byte 0 whole and the top half of byte 1.
    #[test]
    fn a_motorola_signal_runs_down_a_byte_then_into_the_next() {
        let s = SignalLayout {
            name: "S".into(),
            start_bit: 7,
            size_bits: 12,
            motorola: true,
            raw: RawKind::Unsigned,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
            unit: String::new(),
            mux: Mux::Plain,
            values: Vec::new(),
            start_raw: None,
            lsb: 12,
        };
        let mut bits = vec![7u16];
        while bits.len() < 12 {
            bits.push(motorola_next(*bits.last().expect("one")));
        }
        assert_eq!(bits, [7, 6, 5, 4, 3, 2, 1, 0, 15, 14, 13, 12]);
        let mut data = [0u8; 8];
        s.insert(&mut data, 0xABC);
        assert_eq!(data[..2], [0xAB, 0xC0]);
        assert_eq!(s.extract(&data), 0xABC);
    }
}
