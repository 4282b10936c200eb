//! Typed messages over the DBC layouts of [`Protocol`]: encoding (allocation-free, rounding to
//! the nearest raw value and saturating at the DBC range), decoding of hostile frames into
//! [`DecodeError`]s that name the frame, and rolling-counter tracking.

use super::dbc::{MAX_SIGNALS, MessageKind, MessageLayout, Protocol};
use super::enums::{CtrlState, EmuState, ShutdownReason};

/// Most data bytes of a frame: a CAN FD frame's 64.
pub const MAX_DATA_BYTES: usize = 64;

/// A CAN frame as it was on the bus: protocol frames are classic data frames with an 11-bit
/// standard id and up to 8 data bytes; anything else a peer sends (CAN FD frames included) is
/// kept as it came and rejected by [`Protocol::decode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// The id: 11 bits, or 29 with `extended`.
    pub id: u32,
    /// A 29-bit extended id (never a protocol message: unknown on decode).
    pub extended: bool,
    /// A remote (RTR) frame: `len` is the requested length, `data` is empty.
    pub remote: bool,
    /// A CAN FD frame (never a protocol message: the protocol is classic CAN).
    pub fd: bool,
    /// Data length (bytes in use at the start of `data`): up to 8 in a classic frame (more is a
    /// wrong length), up to 64 in an FD frame.
    pub len: u8,
    /// Data bytes; those past `len` are zero when encoded and ignored when decoded.
    pub data: [u8; MAX_DATA_BYTES],
}

impl Default for Frame {
    fn default() -> Self {
        Frame {
            id: 0,
            extended: false,
            remote: false,
            fd: false,
            len: 0,
            data: [0; MAX_DATA_BYTES],
        }
    }
}

impl Frame {
    /// A data frame with a standard id and the bytes of `data` (at most 8; more are cut).
    pub fn standard(id: u16, data: &[u8]) -> Frame {
        let len = data.len().min(8);
        let mut bytes = [0u8; MAX_DATA_BYTES];
        bytes[..len].copy_from_slice(&data[..len]);
        Frame {
            id: u32::from(id & 0x7FF),
            len: len as u8,
            data: bytes,
            ..Frame::default()
        }
    }

    /// A CAN FD data frame with a standard id and the bytes of `data` (at most 64; more are
    /// cut).
    pub fn fd(id: u16, data: &[u8]) -> Frame {
        let len = data.len().min(MAX_DATA_BYTES);
        let mut bytes = [0u8; MAX_DATA_BYTES];
        bytes[..len].copy_from_slice(&data[..len]);
        Frame {
            id: u32::from(id & 0x7FF),
            fd: true,
            len: len as u8,
            data: bytes,
            ..Frame::default()
        }
    }

    /// Most data bytes a frame of its kind carries: 64 for FD, 8 for classic.
    pub fn max_len(&self) -> u8 {
        if self.fd { MAX_DATA_BYTES as u8 } else { 8 }
    }

    /// The data bytes in use (none for a remote frame).
    pub fn payload(&self) -> &[u8] {
        if self.remote {
            return &[];
        }
        &self.data[..usize::from(self.len.min(self.max_len()))]
    }
}

/// An encoded frame and how many of its signals saturated at their DBC range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Encoded {
    /// The frame to send.
    pub frame: Frame,
    /// Signals whose value was outside the DBC range (or NaN) and was clamped; 0 normally.
    pub saturated: u8,
}

/// A decoded frame: its message and its rolling counter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    /// The message.
    pub message: Message,
    /// The frame's 4-bit rolling counter.
    pub counter: u8,
}

/// Why a frame could not be decoded. Every variant names the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// A CAN FD frame: the protocol is classic CAN.
    #[error("CAN frame 0x{id:03X}: a CAN FD frame of {len} bytes, the protocol is classic CAN")]
    Fd {
        /// The frame's id.
        id: u32,
        /// Its length.
        len: u8,
    },
    /// No protocol message has this id.
    #[error("CAN frame 0x{id:03X}: unknown id")]
    UnknownId {
        /// The frame's id.
        id: u32,
    },
    /// A remote (RTR) frame with a protocol message's id: the protocol has none.
    #[error("CAN frame 0x{id:03X} ({message}): a remote frame, the protocol has none")]
    Remote {
        /// The frame's id.
        id: u32,
        /// The message of its id.
        message: &'static str,
    },
    /// The frame's length is not its message's.
    #[error("CAN frame 0x{id:03X} ({message}): {got} data bytes, the DBC says {expected}")]
    WrongLength {
        /// The frame's id.
        id: u32,
        /// Its message.
        message: &'static str,
        /// The DBC's length.
        expected: u8,
        /// The frame's length.
        got: u8,
    },
    /// A signal's raw value is outside its DBC range (or not one of its enum's values).
    #[error(
        "CAN frame 0x{id:03X} ({message}): signal {signal} has raw value {raw}, outside the DBC range {raw_min}..={raw_max}"
    )]
    OutOfRange {
        /// The frame's id.
        id: u32,
        /// Its message.
        message: &'static str,
        /// The signal.
        signal: &'static str,
        /// The raw value found.
        raw: i64,
        /// The smallest raw value allowed.
        raw_min: i64,
        /// The largest raw value allowed.
        raw_max: i64,
    },
}

/// Which magnetic-bearing plane an [`EmuPos`] is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Bearing {
    /// Bearing A (`EMU_POS_A`).
    A,
    /// Bearing B (`EMU_POS_B`).
    B,
}

/// `EMU_POS_A` / `EMU_POS_B`: rotor displacement at one magnetic-bearing plane (sensor reading).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuPos {
    /// Which plane (and so which message).
    pub bearing: Bearing,
    /// Displacement along x, housing frame.
    pub x_um: f64,
    /// Displacement along y, housing frame.
    pub y_um: f64,
}

/// `EMU_SPEED`: rotor spin speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuSpeed {
    /// Spin speed.
    pub speed_rpm: f64,
}

/// `EMU_POWER`: DC bus and mains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuPower {
    /// DC bus voltage.
    pub bus_voltage_v: f64,
    /// The bus is above its undervoltage threshold.
    pub power_good: bool,
    /// Mains power is present.
    pub mains_present: bool,
}

/// `EMU_TOUCHDOWN`: auxiliary-bearing contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuTouchdown {
    /// Journal A touches its inner race.
    pub contact_a: bool,
    /// Journal B touches its inner race.
    pub contact_b: bool,
    /// Backward whirl at either bearing.
    pub backward_whirl: bool,
    /// Rotor–inner-race normal force at bearing A.
    pub force_a_n: f64,
    /// Rotor–inner-race normal force at bearing B.
    pub force_b_n: f64,
}

/// `EMU_AB_HEALTH`: auxiliary-bearing ball temperatures and remaining drops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuAbHealth {
    /// Ball temperature of bearing A.
    pub ball_temp_a_c: f64,
    /// Ball temperature of bearing B.
    pub ball_temp_b_c: f64,
    /// Drops left before failure; saturates at the DBC maximum (65535); 0 = unknown.
    pub drops_to_failure: u64,
}

/// `EMU_AB_DAMAGE`: fatigue damage of the current drop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuAbDamage {
    /// Damage of this drop as a Miner fraction (1 = failure).
    pub drop_damage_fraction: f64,
}

/// `EMU_HEARTBEAT`: emulator liveness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmuHeartbeat {
    /// Emulator state.
    pub state: EmuState,
    /// Simulated time since the start of the run.
    pub sim_time_s: f64,
    /// Solver overruns so far; saturates at the DBC maximum (65535).
    pub overruns: u64,
}

/// `CTRL_CMD`: the controller's commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtrlCmd {
    /// Enable the levitation loop.
    pub levitation_enable: bool,
    /// Enable the amplifiers.
    pub amplifier_enable: bool,
    /// Brake the drive.
    pub brake: bool,
    /// Lift the rotor off its auxiliary bearings.
    pub relevitate_request: bool,
    /// Drive speed setpoint.
    pub speed_setpoint_rpm: f64,
}

/// `CTRL_SHUTDOWN`: the controller asks for a shutdown (sent on event).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtrlShutdown {
    /// Shutdown requested.
    pub request: bool,
    /// Why.
    pub reason: ShutdownReason,
}

/// `CTRL_HEARTBEAT`: controller liveness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtrlHeartbeat {
    /// Free-running alive count of the controller.
    pub alive: u8,
    /// Controller state.
    pub state: CtrlState,
}

/// Any protocol message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// `EMU_POS_A` or `EMU_POS_B`.
    EmuPos(EmuPos),
    /// `EMU_SPEED`.
    EmuSpeed(EmuSpeed),
    /// `EMU_POWER`.
    EmuPower(EmuPower),
    /// `EMU_TOUCHDOWN`.
    EmuTouchdown(EmuTouchdown),
    /// `EMU_AB_HEALTH`.
    EmuAbHealth(EmuAbHealth),
    /// `EMU_AB_DAMAGE`.
    EmuAbDamage(EmuAbDamage),
    /// `EMU_HEARTBEAT`.
    EmuHeartbeat(EmuHeartbeat),
    /// `CTRL_CMD`.
    CtrlCmd(CtrlCmd),
    /// `CTRL_SHUTDOWN`.
    CtrlShutdown(CtrlShutdown),
    /// `CTRL_HEARTBEAT`.
    CtrlHeartbeat(CtrlHeartbeat),
}

/// Physical values in [`MessageKind::signals`] order, padded.
type Values = [f64; MAX_SIGNALS];

fn flag(on: bool) -> f64 {
    if on { 1.0 } else { 0.0 }
}

impl Message {
    /// Which message it is.
    pub fn kind(&self) -> MessageKind {
        match self {
            Message::EmuPos(EmuPos {
                bearing: Bearing::A,
                ..
            }) => MessageKind::EmuPosA,
            Message::EmuPos(EmuPos {
                bearing: Bearing::B,
                ..
            }) => MessageKind::EmuPosB,
            Message::EmuSpeed(_) => MessageKind::EmuSpeed,
            Message::EmuPower(_) => MessageKind::EmuPower,
            Message::EmuTouchdown(_) => MessageKind::EmuTouchdown,
            Message::EmuAbHealth(_) => MessageKind::EmuAbHealth,
            Message::EmuAbDamage(_) => MessageKind::EmuAbDamage,
            Message::EmuHeartbeat(_) => MessageKind::EmuHeartbeat,
            Message::CtrlCmd(_) => MessageKind::CtrlCmd,
            Message::CtrlShutdown(_) => MessageKind::CtrlShutdown,
            Message::CtrlHeartbeat(_) => MessageKind::CtrlHeartbeat,
        }
    }

    fn values(&self) -> Values {
        let mut v = [0.0; MAX_SIGNALS];
        match *self {
            Message::EmuPos(m) => v[..2].copy_from_slice(&[m.x_um, m.y_um]),
            Message::EmuSpeed(m) => v[0] = m.speed_rpm,
            Message::EmuPower(m) => v[..3].copy_from_slice(&[
                m.bus_voltage_v,
                flag(m.power_good),
                flag(m.mains_present),
            ]),
            Message::EmuTouchdown(m) => v.copy_from_slice(&[
                flag(m.contact_a),
                flag(m.contact_b),
                flag(m.backward_whirl),
                m.force_a_n,
                m.force_b_n,
            ]),
            Message::EmuAbHealth(m) => v[..3].copy_from_slice(&[
                m.ball_temp_a_c,
                m.ball_temp_b_c,
                m.drops_to_failure as f64,
            ]),
            Message::EmuAbDamage(m) => v[0] = m.drop_damage_fraction,
            Message::EmuHeartbeat(m) => {
                v[..3].copy_from_slice(&[f64::from(m.state as u8), m.sim_time_s, m.overruns as f64])
            }
            Message::CtrlCmd(m) => v.copy_from_slice(&[
                flag(m.levitation_enable),
                flag(m.amplifier_enable),
                flag(m.brake),
                flag(m.relevitate_request),
                m.speed_setpoint_rpm,
            ]),
            Message::CtrlShutdown(m) => {
                v[..2].copy_from_slice(&[flag(m.request), f64::from(m.reason as u8)])
            }
            Message::CtrlHeartbeat(m) => {
                v[..2].copy_from_slice(&[f64::from(m.alive), f64::from(m.state as u8)])
            }
        }
        v
    }

    /// Encodes the message with rolling counter `counter` (taken modulo 16) into its frame.
    /// Allocation-free. Values round to the nearest raw value and saturate at the DBC range,
    /// counted in [`Encoded::saturated`].
    pub fn encode(&self, counter: u8, protocol: &Protocol) -> Encoded {
        let layout = protocol.message(self.kind());
        let mut bits = 0u64;
        let mut saturated = 0u8;
        for (signal, value) in layout.signals.iter().zip(self.values()) {
            saturated += u8::from(signal.write(value, &mut bits));
        }
        layout.counter.write(f64::from(counter % 16), &mut bits);
        let mut data = [0u8; MAX_DATA_BYTES];
        data[..usize::from(layout.dlc)]
            .copy_from_slice(&bits.to_le_bytes()[..usize::from(layout.dlc)]);
        Encoded {
            frame: Frame {
                id: u32::from(layout.id),
                len: layout.dlc,
                data,
                ..Frame::default()
            },
            saturated,
        }
    }
}

/// Gives each typed message an `encode` of its own.
macro_rules! typed_encode {
    ($($name:ident),+) => {$(
        impl $name {
            /// Encodes it with rolling counter `counter` (taken modulo 16): see
            /// [`Message::encode`].
            pub fn encode(&self, counter: u8, protocol: &Protocol) -> Encoded {
                Message::$name(*self).encode(counter, protocol)
            }
        }
    )+};
}

typed_encode!(
    EmuPos,
    EmuSpeed,
    EmuPower,
    EmuTouchdown,
    EmuAbHealth,
    EmuAbDamage,
    EmuHeartbeat,
    CtrlCmd,
    CtrlShutdown,
    CtrlHeartbeat
);

/// A frame's raw signal values, checked against their DBC ranges.
struct Raw<'a> {
    layout: &'a MessageLayout,
    raw: [i64; MAX_SIGNALS],
}

impl Raw<'_> {
    fn error(&self, i: usize) -> DecodeError {
        let (signal, (raw_min, raw_max)) = match (
            self.layout.kind.signals().get(i),
            self.layout.signals.get(i),
        ) {
            (Some((name, _)), Some(s)) => (*name, (s.raw_min, s.raw_max)),
            _ => ("?", (0, 0)),
        };
        DecodeError::OutOfRange {
            id: u32::from(self.layout.id),
            message: self.layout.kind.name(),
            signal,
            raw: self.raw.get(i).copied().unwrap_or_default(),
            raw_min,
            raw_max,
        }
    }

    fn physical(&self, i: usize) -> f64 {
        match (self.layout.signals.get(i), self.raw.get(i)) {
            (Some(s), Some(&r)) => s.physical(r),
            _ => 0.0,
        }
    }

    fn flag(&self, i: usize) -> bool {
        self.raw.get(i).is_some_and(|&r| r != 0)
    }

    fn count(&self, i: usize) -> Result<u64, DecodeError> {
        self.raw
            .get(i)
            .and_then(|&r| u64::try_from(r).ok())
            .ok_or_else(|| self.error(i))
    }

    fn enumerated<T>(&self, i: usize, from_raw: fn(i64) -> Option<T>) -> Result<T, DecodeError> {
        self.raw
            .get(i)
            .and_then(|&r| from_raw(r))
            .ok_or_else(|| self.error(i))
    }
}

impl Protocol {
    /// Decodes a frame. Any bytes are safe: an unknown id, a wrong length or a raw value outside
    /// its DBC range is an error naming the frame. The counter is returned, not judged: see
    /// [`CounterTracker`].
    pub fn decode(&self, frame: &Frame) -> Result<Decoded, DecodeError> {
        if frame.fd {
            return Err(DecodeError::Fd {
                id: frame.id,
                len: frame.len,
            });
        }
        let kind = self
            .kind_of(frame.id)
            .filter(|_| !frame.extended)
            .ok_or(DecodeError::UnknownId { id: frame.id })?;
        if frame.remote {
            return Err(DecodeError::Remote {
                id: frame.id,
                message: kind.name(),
            });
        }
        let layout = self.message(kind);
        if frame.len != layout.dlc {
            return Err(DecodeError::WrongLength {
                id: frame.id,
                message: kind.name(),
                expected: layout.dlc,
                got: frame.len,
            });
        }
        let mut data = [0u8; 8];
        data[..usize::from(layout.dlc)].copy_from_slice(&frame.data[..usize::from(layout.dlc)]);
        let bits = u64::from_le_bytes(data);
        let mut r = Raw {
            layout,
            raw: [0; MAX_SIGNALS],
        };
        for (i, (signal, slot)) in layout.signals.iter().zip(r.raw.iter_mut()).enumerate() {
            *slot = signal.read(bits);
            if !(signal.raw_min..=signal.raw_max).contains(slot) {
                return Err(r.error(i));
            }
        }
        // 4 bits (checked when the protocol is built): always 0..=15.
        let counter = (layout.counter.read(bits) & 0xF) as u8;
        let message = match kind {
            MessageKind::EmuPosA | MessageKind::EmuPosB => Message::EmuPos(EmuPos {
                bearing: if kind == MessageKind::EmuPosA {
                    Bearing::A
                } else {
                    Bearing::B
                },
                x_um: r.physical(0),
                y_um: r.physical(1),
            }),
            MessageKind::EmuSpeed => Message::EmuSpeed(EmuSpeed {
                speed_rpm: r.physical(0),
            }),
            MessageKind::EmuPower => Message::EmuPower(EmuPower {
                bus_voltage_v: r.physical(0),
                power_good: r.flag(1),
                mains_present: r.flag(2),
            }),
            MessageKind::EmuTouchdown => Message::EmuTouchdown(EmuTouchdown {
                contact_a: r.flag(0),
                contact_b: r.flag(1),
                backward_whirl: r.flag(2),
                force_a_n: r.physical(3),
                force_b_n: r.physical(4),
            }),
            MessageKind::EmuAbHealth => Message::EmuAbHealth(EmuAbHealth {
                ball_temp_a_c: r.physical(0),
                ball_temp_b_c: r.physical(1),
                drops_to_failure: r.count(2)?,
            }),
            MessageKind::EmuAbDamage => Message::EmuAbDamage(EmuAbDamage {
                drop_damage_fraction: r.physical(0),
            }),
            MessageKind::EmuHeartbeat => Message::EmuHeartbeat(EmuHeartbeat {
                state: r.enumerated(0, EmuState::from_raw)?,
                sim_time_s: r.physical(1),
                overruns: r.count(2)?,
            }),
            MessageKind::CtrlCmd => Message::CtrlCmd(CtrlCmd {
                levitation_enable: r.flag(0),
                amplifier_enable: r.flag(1),
                brake: r.flag(2),
                relevitate_request: r.flag(3),
                speed_setpoint_rpm: r.physical(4),
            }),
            MessageKind::CtrlShutdown => Message::CtrlShutdown(CtrlShutdown {
                request: r.flag(0),
                reason: r.enumerated(1, ShutdownReason::from_raw)?,
            }),
            MessageKind::CtrlHeartbeat => Message::CtrlHeartbeat(CtrlHeartbeat {
                alive: r
                    .count(0)
                    .and_then(|a| u8::try_from(a).map_err(|_| r.error(0)))?,
                state: r.enumerated(1, CtrlState::from_raw)?,
            }),
        };
        Ok(Decoded { message, counter })
    }
}

/// What a frame's rolling counter (4 bits) says about the frames before it, judged against
/// the highest counter seen of its id. Ahead by 2 to 8 is a gap; behind by 1 to 7 is a frame
/// that arrives late: reordered if its counter was missing, else repeated. A 4-bit counter
/// cannot tell a gap of 9 or more frames from a late frame (AUTOSAR E2E profile 1 draws the
/// same line with its maximum delta counter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterCheck {
    /// The first frame of its id: nothing to compare with.
    First,
    /// One more than the last frame's (15 → 0 included).
    InSequence,
    /// Frames are missing before this one: `missing` of them, counters `expected` to `got` − 1.
    Gap {
        /// The last frame's counter plus one (modulo 16).
        expected: u8,
        /// This frame's counter.
        got: u8,
        /// Frames missing.
        missing: u8,
    },
    /// A frame counted missing arrives late: reordered on the bus, not lost.
    Reordered {
        /// Its counter.
        got: u8,
    },
    /// The counter of a frame already seen: a stuck counter or a duplicated frame.
    Repeated {
        /// Its counter.
        got: u8,
    },
}

/// The rolling-counter state of one message id.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct CounterState {
    /// The highest counter seen (modulo 16), if any.
    last: Option<u8>,
    /// Counters counted missing that may still arrive (within 7 behind `last`), one bit each.
    missing: u16,
}

/// Tracks the rolling counter of each message id. Fixed size, allocation-free.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CounterTracker {
    ids: [CounterState; MessageKind::ALL.len()],
}

impl CounterTracker {
    /// A tracker that has seen no frame.
    pub fn new() -> CounterTracker {
        CounterTracker::default()
    }

    /// Notes a decoded frame's counter and classifies it against the frames of its id so far.
    pub fn observe(&mut self, decoded: &Decoded) -> CounterCheck {
        const HALF: u8 = 8;
        let got = decoded.counter & 0xF;
        let state = &mut self.ids[decoded.message.kind() as usize];
        let Some(last) = state.last else {
            state.last = Some(got);
            return CounterCheck::First;
        };
        let ahead = got.wrapping_sub(last) & 0xF;
        if ahead == 0 || ahead > HALF {
            // Behind (or equal to) the highest counter: a late frame.
            let bit = 1u16 << got;
            return if state.missing & bit != 0 {
                state.missing &= !bit;
                CounterCheck::Reordered { got }
            } else {
                CounterCheck::Repeated { got }
            };
        }
        let expected = (last + 1) & 0xF;
        for skipped in 1..ahead {
            state.missing |= 1 << ((last + skipped) & 0xF);
        }
        // Counters 8 or more behind the new highest can no longer be told from ones ahead.
        for behind in HALF..16 {
            state.missing &= !(1 << (got.wrapping_sub(behind) & 0xF));
        }
        state.missing &= !(1 << got);
        state.last = Some(got);
        if ahead == 1 {
            CounterCheck::InSequence
        } else {
            CounterCheck::Gap {
                expected,
                got,
                missing: ahead - 1,
            }
        }
    }
}
