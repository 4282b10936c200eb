//! The CAN protocol between the emulator and the controller under test, driven by
//! `configs/touchdown.dbc` (compiled in as [`EMBEDDED_DBC`]) so code and DBC cannot drift:
//!
//! - [`dbc`]: the DBC parsed once at start (with `can-dbc`) into a [`Protocol`] of message
//!   layouts, validated against every message and signal the typed layer uses.
//! - [`codec`]: the typed messages ([`EmuPos`], [`CtrlCmd`], ...) in physical units, their
//!   allocation-free, saturating [`Message::encode`], [`Protocol::decode`] of hostile frames into
//!   [`DecodeError`]s, and the [`CounterTracker`] of rolling counters.
//!
//! - [`transport`]: the buses (SocketCAN, the in-process loopback) behind one trait;
//! - [`bridge`]: the emulator's end of the bus (feedback out, commands in, counters, the raw
//!   frames to the log).

pub mod bridge;
pub mod codec;
pub mod dbc;
pub mod transport;

pub use codec::{
    Bearing, CounterCheck, CounterTracker, CtrlCmd, CtrlHeartbeat, CtrlShutdown, CtrlState,
    DecodeError, Decoded, EmuAbDamage, EmuAbHealth, EmuHeartbeat, EmuPos, EmuPower, EmuSpeed,
    EmuState, EmuTouchdown, Encoded, Frame, Message, ShutdownReason,
};
pub use dbc::{EMBEDDED_DBC, MessageKind, MessageLayout, Protocol, ProtocolError, SignalLayout};
