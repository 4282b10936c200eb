//! The protocol as the DBC defines it: every message's id, length, cycle time and signal layouts,
//! parsed with `can-dbc` and checked against what the typed messages of [`super::codec`] need, so
//! a DBC edit that the code does not follow fails when the [`Protocol`] is built, never on the bus.

use can_dbc::{AttributeValue, ByteOrder, Dbc, MessageId, MultiplexIndicator, ValueType};

use super::enums::{CtrlState, EmuState, ShutdownReason};

/// The protocol file, `configs/touchdown.dbc`, compiled into the binary.
pub const EMBEDDED_DBC: &str = include_str!("../../configs/touchdown.dbc");

/// The largest number of signals (not counting the rolling counter) of a typed message.
pub(crate) const MAX_SIGNALS: usize = 5;

/// Why a DBC cannot serve as the protocol. Each variant names the message (and signal) at fault.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// The text is not a DBC that `can-dbc` parses.
    #[error("the DBC does not parse: {source}")]
    Parse {
        /// The parser's error.
        #[source]
        source: can_dbc::DbcError,
    },
    /// A message the typed layer uses is not in the DBC.
    #[error("the DBC has no message {message}")]
    MissingMessage {
        /// The missing message.
        message: &'static str,
    },
    /// The DBC has a message the typed layer does not know (it would never be sent or decoded).
    #[error("the DBC message {message} (id 0x{id:X}) has no typed message in touchdown::can")]
    UnknownMessage {
        /// Its name.
        message: String,
        /// Its id.
        id: u32,
    },
    /// A message's frame is not one the codec handles.
    #[error("DBC message {message}: {reason}")]
    BadMessage {
        /// The message.
        message: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A signal the typed layer uses is not in its message.
    #[error("DBC message {message} has no signal {signal}")]
    MissingSignal {
        /// The message.
        message: &'static str,
        /// The missing signal.
        signal: &'static str,
    },
    /// A message has a signal the typed layer does not know (it would always be sent as zero).
    #[error("DBC message {message} has signal {signal}, which its typed message does not know")]
    UnknownSignal {
        /// The message.
        message: &'static str,
        /// The signal.
        signal: String,
    },
    /// A signal's layout is not what its typed field needs.
    #[error("DBC signal {message}.{signal}: {reason}")]
    BadSignal {
        /// The message.
        message: &'static str,
        /// The signal.
        signal: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// The messages the typed layer encodes and decodes, one per CAN id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageKind {
    /// `EMU_POS_A`: displacement at magnetic bearing A.
    EmuPosA,
    /// `EMU_POS_B`: displacement at magnetic bearing B.
    EmuPosB,
    /// `EMU_SPEED`: spin speed.
    EmuSpeed,
    /// `EMU_POWER`: DC bus and mains.
    EmuPower,
    /// `EMU_TOUCHDOWN`: contact flags and forces.
    EmuTouchdown,
    /// `EMU_AB_HEALTH`: ball temperatures, drops to failure.
    EmuAbHealth,
    /// `EMU_AB_DAMAGE`: damage of this drop.
    EmuAbDamage,
    /// `EMU_HEARTBEAT`: emulator state, simulated time, overruns.
    EmuHeartbeat,
    /// `CTRL_CMD`: the controller's commands.
    CtrlCmd,
    /// `CTRL_SHUTDOWN`: the controller's shutdown request.
    CtrlShutdown,
    /// `CTRL_HEARTBEAT`: the controller's heartbeat.
    CtrlHeartbeat,
}

/// What a typed field asks of its DBC signal.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Expect {
    /// A physical value (`f64`) in this unit: any positive factor and offset.
    Scalar(&'static str),
    /// A `bool`: 1 bit, raw 0 or 1.
    Flag,
    /// An integer count in this unit: factor 1, offset 0, unsigned.
    Count(&'static str),
    /// An enum: factor 1, offset 0, raw 0..n with exactly these value-table names.
    Enum(&'static [&'static str]),
}

impl MessageKind {
    /// Every typed message, in the order [`Protocol`] keeps them.
    pub const ALL: [MessageKind; 11] = [
        MessageKind::EmuPosA,
        MessageKind::EmuPosB,
        MessageKind::EmuSpeed,
        MessageKind::EmuPower,
        MessageKind::EmuTouchdown,
        MessageKind::EmuAbHealth,
        MessageKind::EmuAbDamage,
        MessageKind::EmuHeartbeat,
        MessageKind::CtrlCmd,
        MessageKind::CtrlShutdown,
        MessageKind::CtrlHeartbeat,
    ];

    /// The message's name in the DBC.
    pub const fn name(self) -> &'static str {
        match self {
            MessageKind::EmuPosA => "EMU_POS_A",
            MessageKind::EmuPosB => "EMU_POS_B",
            MessageKind::EmuSpeed => "EMU_SPEED",
            MessageKind::EmuPower => "EMU_POWER",
            MessageKind::EmuTouchdown => "EMU_TOUCHDOWN",
            MessageKind::EmuAbHealth => "EMU_AB_HEALTH",
            MessageKind::EmuAbDamage => "EMU_AB_DAMAGE",
            MessageKind::EmuHeartbeat => "EMU_HEARTBEAT",
            MessageKind::CtrlCmd => "CTRL_CMD",
            MessageKind::CtrlShutdown => "CTRL_SHUTDOWN",
            MessageKind::CtrlHeartbeat => "CTRL_HEARTBEAT",
        }
    }

    /// The name of its rolling-counter signal (`<message>_Counter`).
    pub const fn counter_name(self) -> &'static str {
        match self {
            MessageKind::EmuPosA => "EMU_POS_A_Counter",
            MessageKind::EmuPosB => "EMU_POS_B_Counter",
            MessageKind::EmuSpeed => "EMU_SPEED_Counter",
            MessageKind::EmuPower => "EMU_POWER_Counter",
            MessageKind::EmuTouchdown => "EMU_TOUCHDOWN_Counter",
            MessageKind::EmuAbHealth => "EMU_AB_HEALTH_Counter",
            MessageKind::EmuAbDamage => "EMU_AB_DAMAGE_Counter",
            MessageKind::EmuHeartbeat => "EMU_HEARTBEAT_Counter",
            MessageKind::CtrlCmd => "CTRL_CMD_Counter",
            MessageKind::CtrlShutdown => "CTRL_SHUTDOWN_Counter",
            MessageKind::CtrlHeartbeat => "CTRL_HEARTBEAT_Counter",
        }
    }

    /// The signals of its typed message in field order (the counter apart), with what each
    /// field needs of its layout. `codec` reads and writes values in this order.
    pub(crate) const fn signals(self) -> &'static [(&'static str, Expect)] {
        use Expect::{Count, Enum, Flag, Scalar};
        match self {
            MessageKind::EmuPosA | MessageKind::EmuPosB => {
                &[("X", Scalar("um")), ("Y", Scalar("um"))]
            }
            MessageKind::EmuSpeed => &[("Speed", Scalar("rpm"))],
            MessageKind::EmuPower => &[
                ("BusVoltage", Scalar("V")),
                ("PowerGood", Flag),
                ("MainsPresent", Flag),
            ],
            MessageKind::EmuTouchdown => &[
                ("ContactA", Flag),
                ("ContactB", Flag),
                ("BackwardWhirl", Flag),
                ("ForceA", Scalar("N")),
                ("ForceB", Scalar("N")),
            ],
            MessageKind::EmuAbHealth => &[
                ("BallTempA", Scalar("degC")),
                ("BallTempB", Scalar("degC")),
                ("DropsToFailure", Count("drops")),
            ],
            MessageKind::EmuAbDamage => &[("DropDamage", Scalar(""))],
            MessageKind::EmuHeartbeat => &[
                ("State", Enum(&EmuState::DBC_NAMES)),
                ("SimTime", Scalar("s")),
                ("Overruns", Count("")),
            ],
            MessageKind::CtrlCmd => &[
                ("LevitationEnable", Flag),
                ("AmplifierEnable", Flag),
                ("Brake", Flag),
                ("RelevitateRequest", Flag),
                ("SpeedSetpoint", Scalar("rpm")),
            ],
            MessageKind::CtrlShutdown => &[
                ("Request", Flag),
                ("Reason", Enum(&ShutdownReason::DBC_NAMES)),
            ],
            MessageKind::CtrlHeartbeat => {
                &[("Alive", Count("")), ("State", Enum(&CtrlState::DBC_NAMES))]
            }
        }
    }
}

/// One signal's layout, from the DBC. Little-endian (Intel) only: `start_bit` is the position of
/// the least significant bit, counting bit 0 of byte 0 as 0.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalLayout {
    /// Its name in the DBC.
    pub name: String,
    /// Position of its least significant bit in the frame.
    pub start_bit: u8,
    /// Its width (1..=32).
    pub length_bits: u8,
    /// Two's-complement signed raw value.
    pub signed: bool,
    /// physical = raw × factor + offset (factor > 0).
    pub factor: f64,
    /// physical = raw × factor + offset.
    pub offset: f64,
    /// Smallest physical value (DBC minimum).
    pub min: f64,
    /// Largest physical value (DBC maximum).
    pub max: f64,
    /// Its unit in the DBC.
    pub unit: String,
    /// The raw value of `min`.
    pub raw_min: i64,
    /// The raw value of `max`.
    pub raw_max: i64,
}

impl SignalLayout {
    /// The physical value of a raw value.
    pub fn physical(&self, raw: i64) -> f64 {
        raw as f64 * self.factor + self.offset
    }

    fn mask(&self) -> u64 {
        (1u64 << self.length_bits) - 1
    }

    /// Writes `physical` into `bits` (the frame as a little-endian `u64`), rounded to the nearest
    /// raw value (half away from zero) and clamped to [`raw_min`, `raw_max`]. Returns whether it
    /// saturated; NaN saturates to the raw value nearest physical zero.
    ///
    /// [`raw_min`]: SignalLayout::raw_min
    /// [`raw_max`]: SignalLayout::raw_max
    pub(crate) fn write(&self, physical: f64, bits: &mut u64) -> bool {
        let (lo, hi) = (self.raw_min as f64, self.raw_max as f64);
        let scaled = ((physical - self.offset) / self.factor).round();
        let (raw, saturated) = if scaled.is_nan() {
            ((-self.offset / self.factor).round().clamp(lo, hi), true)
        } else if scaled < lo {
            (lo, true)
        } else if scaled > hi {
            (hi, true)
        } else {
            (scaled, false)
        };
        // In range of i64 (|raw| < 2^32) and exact: the cast neither truncates nor saturates.
        let raw = raw as i64;
        *bits |= (raw as u64 & self.mask()) << self.start_bit;
        saturated
    }

    /// Reads this signal's raw value out of `bits` (the frame as a little-endian `u64`).
    pub(crate) fn read(&self, bits: u64) -> i64 {
        let value = (bits >> self.start_bit) & self.mask();
        if self.signed && value >> (self.length_bits - 1) != 0 {
            value as i64 - (1i64 << self.length_bits)
        } else {
            value as i64
        }
    }
}

/// One message's layout, from the DBC.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageLayout {
    /// Which typed message it is.
    pub kind: MessageKind,
    /// Its 11-bit CAN id.
    pub id: u16,
    /// Its data length (bytes).
    pub dlc: u8,
    /// Its default period (DBC attribute `GenMsgCycleTime`); `None` for a message sent on event.
    pub cycle_time_ms: Option<u32>,
    /// Its signals in the typed message's field order, the counter apart.
    pub signals: Vec<SignalLayout>,
    /// Its 4-bit rolling counter.
    pub counter: SignalLayout,
}

/// The protocol: every typed message's layout, validated against what the typed layer needs.
/// Build it once at start; encoding and decoding then only read it.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// In [`MessageKind::ALL`] order.
    messages: Vec<MessageLayout>,
}

impl Protocol {
    /// The protocol of the DBC compiled into the binary ([`EMBEDDED_DBC`]).
    pub fn embedded() -> Result<Protocol, ProtocolError> {
        Protocol::from_dbc(EMBEDDED_DBC)
    }

    /// The protocol of a DBC text: fails if any message or signal the typed layer uses is
    /// missing, has a layout it cannot handle, or if the DBC has messages or signals it does not
    /// know.
    pub fn from_dbc(text: &str) -> Result<Protocol, ProtocolError> {
        let dbc = Dbc::try_from(text).map_err(|source| ProtocolError::Parse { source })?;
        let mut messages = Vec::with_capacity(MessageKind::ALL.len());
        for kind in MessageKind::ALL {
            messages.push(message_layout(&dbc, kind)?);
        }
        if let Some(extra) = dbc
            .messages
            .iter()
            .find(|m| !MessageKind::ALL.iter().any(|k| k.name() == m.name))
        {
            return Err(ProtocolError::UnknownMessage {
                message: extra.name.clone(),
                id: extra.id.raw(),
            });
        }
        for (i, a) in messages.iter().enumerate() {
            if let Some(b) = messages[i + 1..].iter().find(|b| b.id == a.id) {
                return Err(ProtocolError::BadMessage {
                    message: b.kind.name(),
                    reason: format!("id 0x{:X} is also {}'s", b.id, a.kind.name()),
                });
            }
        }
        Ok(Protocol { messages })
    }

    /// The layout of a typed message.
    pub fn message(&self, kind: MessageKind) -> &MessageLayout {
        // `messages` holds one layout per kind in `ALL` order (built so in `from_dbc`).
        &self.messages[kind as usize]
    }

    /// Every message's layout, in [`MessageKind::ALL`] order.
    pub fn messages(&self) -> &[MessageLayout] {
        &self.messages
    }

    /// The typed message with this CAN id, if any.
    pub fn kind_of(&self, id: u32) -> Option<MessageKind> {
        self.messages
            .iter()
            .find(|m| u32::from(m.id) == id)
            .map(|m| m.kind)
    }
}

fn message_layout(dbc: &Dbc, kind: MessageKind) -> Result<MessageLayout, ProtocolError> {
    let name = kind.name();
    let bad = |reason: String| ProtocolError::BadMessage {
        message: name,
        reason,
    };
    let message = dbc
        .messages
        .iter()
        .find(|m| m.name == name)
        .ok_or(ProtocolError::MissingMessage { message: name })?;
    let id = match message.id {
        MessageId::Standard(id) if id <= 0x7FF => id,
        other => return Err(bad(format!("id {other:?} is not an 11-bit standard id"))),
    };
    let dlc = u8::try_from(message.size)
        .ok()
        .filter(|&n| n <= 8)
        .ok_or_else(|| {
            bad(format!(
                "length {} is over classic CAN's 8 bytes",
                message.size
            ))
        })?;
    let cycle_time_ms = match dbc.resolved_message_attribute(message.id, "GenMsgCycleTime") {
        None | Some(AttributeValue::Uint(0)) => None,
        Some(AttributeValue::Uint(ms)) => Some(
            u32::try_from(*ms).map_err(|_| bad(format!("GenMsgCycleTime {ms} is too large")))?,
        ),
        Some(other) => {
            return Err(bad(format!(
                "GenMsgCycleTime {other:?} is not a whole number"
            )));
        }
    };

    let mut signals = Vec::with_capacity(MAX_SIGNALS);
    for &(signal, expect) in kind.signals() {
        signals.push(signal_layout(dbc, message, kind, signal, Some(expect))?);
    }
    let counter = signal_layout(dbc, message, kind, kind.counter_name(), None)?;
    if let Some(extra) = message.signals.iter().find(|s| {
        s.name != kind.counter_name() && !kind.signals().iter().any(|(n, _)| *n == s.name)
    }) {
        return Err(ProtocolError::UnknownSignal {
            message: name,
            signal: extra.name.clone(),
        });
    }

    let mut used = 0u64;
    for s in signals.iter().chain(std::iter::once(&counter)) {
        let bits = ((1u64 << s.length_bits) - 1) << s.start_bit;
        if used & bits != 0 {
            return Err(bad(format!("signal {} overlaps another signal", s.name)));
        }
        if u32::from(s.start_bit) + u32::from(s.length_bits) > u32::from(dlc) * 8 {
            return Err(bad(format!(
                "signal {} runs past the {dlc} data bytes",
                s.name
            )));
        }
        used |= bits;
    }
    Ok(MessageLayout {
        kind,
        id,
        dlc,
        cycle_time_ms,
        signals,
        counter,
    })
}

/// `expect` is `None` for the rolling counter.
fn signal_layout(
    dbc: &Dbc,
    message: &can_dbc::Message,
    kind: MessageKind,
    name: &'static str,
    expect: Option<Expect>,
) -> Result<SignalLayout, ProtocolError> {
    let bad = |reason: String| ProtocolError::BadSignal {
        message: kind.name(),
        signal: name,
        reason,
    };
    let s =
        message
            .signals
            .iter()
            .find(|s| s.name == name)
            .ok_or(ProtocolError::MissingSignal {
                message: kind.name(),
                signal: name,
            })?;
    if s.byte_order != ByteOrder::LittleEndian {
        return Err(bad(
            "big-endian (Motorola); the codec handles little-endian only".into(),
        ));
    }
    if s.multiplexer_indicator != MultiplexIndicator::Plain {
        return Err(bad(
            "multiplexed; the codec handles plain signals only".into()
        ));
    }
    let length_bits = u8::try_from(s.size)
        .ok()
        .filter(|n| (1..=32).contains(n))
        .ok_or_else(|| bad(format!("{} bits; the codec handles 1 to 32", s.size)))?;
    let start_bit = u8::try_from(s.start_bit)
        .ok()
        .filter(|&b| u32::from(b) + u32::from(length_bits) <= 64)
        .ok_or_else(|| bad(format!("start bit {} is past 8 bytes", s.start_bit)))?;
    if !(s.factor.is_finite() && s.factor > 0.0 && s.offset.is_finite()) {
        return Err(bad(format!(
            "factor {} and offset {}: the factor must be positive, both finite",
            s.factor, s.offset
        )));
    }
    let signed = s.value_type == ValueType::Signed;
    let (bits_min, bits_max) = if signed {
        (
            -(1i64 << (length_bits - 1)),
            (1i64 << (length_bits - 1)) - 1,
        )
    } else {
        (0, (1i64 << length_bits) - 1)
    };
    let to_f64 = |v: can_dbc::NumericValue| match v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    };
    let (min, max) = (to_f64(s.min), to_f64(s.max));
    let on_grid = |physical: f64, what: &str| {
        let scaled = (physical - s.offset) / s.factor;
        let raw = scaled.round();
        if (scaled - raw).abs() > 1e-6 || !(bits_min as f64..=bits_max as f64).contains(&raw) {
            Err(bad(format!(
                "{what} {physical} is not a raw value {bits_min}..={bits_max} of factor {} and offset {}",
                s.factor, s.offset
            )))
        } else {
            Ok(raw as i64)
        }
    };
    let raw_min = on_grid(min, "minimum")?;
    let raw_max = on_grid(max, "maximum")?;
    if raw_min >= raw_max {
        return Err(bad(format!("minimum {min} is not below maximum {max}")));
    }
    let layout = SignalLayout {
        name: s.name.clone(),
        start_bit,
        length_bits,
        signed,
        factor: s.factor,
        offset: s.offset,
        min,
        max,
        unit: s.unit.clone(),
        raw_min,
        raw_max,
    };
    let integer = layout.factor == 1.0 && layout.offset == 0.0 && !signed;
    let unit_is = |unit: &str| {
        if layout.unit == unit {
            Ok(())
        } else {
            Err(bad(format!(
                "unit {:?}, the typed field is in {unit:?}",
                layout.unit
            )))
        }
    };
    match expect {
        None => {
            if !(integer && length_bits == 4 && raw_min == 0 && raw_max == 15) {
                return Err(bad(
                    "a rolling counter must be 4 bits unsigned, factor 1, offset 0, [0|15]".into(),
                ));
            }
        }
        Some(Expect::Scalar(unit)) => unit_is(unit)?,
        Some(Expect::Flag) => {
            if !(integer && length_bits == 1 && raw_min == 0 && raw_max == 1) {
                return Err(bad(
                    "a flag must be 1 bit unsigned, factor 1, offset 0, [0|1]".into(),
                ));
            }
        }
        Some(Expect::Count(unit)) => {
            if !integer {
                return Err(bad("a count must be unsigned, factor 1, offset 0".into()));
            }
            unit_is(unit)?;
        }
        Some(Expect::Enum(names)) => {
            if !(integer && raw_min == 0 && raw_max + 1 == names.len() as i64) {
                return Err(bad(format!(
                    "an enum of {} values must be unsigned, factor 1, offset 0, [0|{}]",
                    names.len(),
                    names.len() - 1
                )));
            }
            let table = dbc
                .value_descriptions_for_signal(message.id, name)
                .unwrap_or_default();
            let matches = table.len() == names.len()
                && table.iter().all(|v| {
                    usize::try_from(v.id)
                        .ok()
                        .and_then(|i| names.get(i))
                        .is_some_and(|n| *n == v.description)
                });
            if !matches {
                return Err(bad(format!(
                    "its value table must be exactly {names:?} for raw 0..{}",
                    names.len()
                )));
            }
        }
    }
    Ok(layout)
}
