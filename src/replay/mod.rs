//! Replay of logged runs: [`verify`] re-runs the model from a log's configuration and logged
//! controller commands and compares the state channels bit for bit; [`send`] puts the log's
//! CAN feedback (`/can/tx`) back onto a bus with its logged timing.

pub mod send;
pub mod verify;
