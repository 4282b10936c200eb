//! The CAN protocol between the emulator and the controller under test, driven by
//! `configs/touchdown.dbc` (compiled in as [`EMBEDDED_DBC`]) so code and DBC cannot drift:
//!
//! - [`dbc`]: the DBC parsed once at start (with `can-dbc`) into a [`Protocol`] of message
//!   layouts, validated against every message and signal the typed layer uses.
//! - [`codec`]: the typed messages ([`EmuPos`], [`CtrlCmd`], ...) in physical units, their
//!   allocation-free, saturating [`Message::encode`], [`Protocol::decode`] of hostile frames into
//!   [`DecodeError`]s, and the [`CounterTracker`] of rolling counters;
//! - [`layout`]: any DBC's frame layouts loaded at run time (Intel and Motorola, integers and
//!   IEEE floats up to 64 bits, extended ids, CAN FD, simple multiplexing), with their
//!   allocation-free bit-level encode and decode: the ground for a user's own database;
//! - [`map`]: a signal map binding the emulator's quantities to a DBC's signals, with counters,
//!   checksums, periods and timeouts, and its check against the DBC;
//! - [`wire`]: a map compiled over its DBC, through which the bridge and the reference
//!   controller encode, decode, sequence and schedule every frame (the built-in protocol too);
//! - [`checksum`]: CRC-8 SAE J1850, CRC-8/H2F, AUTOSAR E2E profile 1, XOR and byte sums over a
//!   frame's declared bytes;
//! - [`enums`]: the enumerated signals ([`EmuState`], [`CtrlState`], [`ShutdownReason`]);
//! - [`counters`]: what an endpoint counts (frames per message, bad frames, counter jumps, link);
//! - [`transport`]: the buses (SocketCAN, the in-process loopback) behind one trait;
//! - [`hostile`]: malformed frames of a broken peer, counted by kind; [`bench_peer`]: the
//!   far end of the bridge's throughput benchmark;
//! - [`record`]: a frame as the bus carried it, with its direction and both clocks (as logged).

pub mod bench_peer;
pub mod checksum;
pub mod codec;
pub mod counters;
pub mod dbc;
pub mod enums;
pub mod hostile;
pub mod layout;
pub mod map;
pub mod record;
pub mod transport;
pub mod wire;

pub use codec::{
    Bearing, CounterCheck, CounterTracker, CtrlCmd, CtrlHeartbeat, CtrlShutdown, DecodeError,
    Decoded, EmuAbDamage, EmuAbHealth, EmuHeartbeat, EmuPos, EmuPower, EmuSpeed, EmuTouchdown,
    Encoded, Frame, Message,
};
pub use dbc::{EMBEDDED_DBC, MessageKind, MessageLayout, Protocol, ProtocolError, SignalLayout};
pub use enums::{CtrlState, EmuState, ShutdownReason};
