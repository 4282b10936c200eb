//! A CAN frame as the bridge saw it on the bus and the log keeps it: its direction and both
//! clocks.

use serde::Serialize;

use super::Frame;

/// Which way a logged CAN frame went, seen from the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CanDirection {
    /// Received from the bus (`/can/rx`).
    Rx,
    /// Sent to the bus (`/can/tx`).
    Tx,
}

/// A raw CAN frame on the bridge's bus, with both clocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanRecord {
    /// Received or sent.
    pub direction: CanDirection,
    /// Wall-clock time at the bridge: nanoseconds since the Unix epoch (candump's clock).
    pub wall_time_ns: u64,
    /// The emulator's simulated time in the latest state the bridge had.
    pub sim_time_s: f64,
    /// The frame as it was on the bus.
    pub frame: Frame,
}
