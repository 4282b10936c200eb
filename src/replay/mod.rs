//! Replay of logged runs: [`verify`] re-runs the model from a log's configuration and logged
//! controller commands and compares the state channels bit for bit.

pub mod verify;
