//! The edges that read and write bytes: the CAN codec and the signal-mapped wire against
//! `cantools` and `crccheck`, the bridge under
//! random frames, candump import and export, the run log and its Python reader, shared memory
//! between processes, SIGTERM, and the readers fuzzed with arbitrary bytes.

#[path = "../common/mod.rs"]
mod common;

mod bridge;
mod can_codec;
mod can_layout;
mod candump;
mod checksum;
mod fuzz;
mod run_log;
mod shm;
mod signal;
mod wire;
