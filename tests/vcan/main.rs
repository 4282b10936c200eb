//! The tests on real SocketCAN vcan interfaces (feature `vcan-tests`, as socketcan-rs gates its
//! own): the socketcan crate's smoke test, the emulator and the reference controller as separate
//! processes, replay and can-utils. `scripts/test-vcan.sh` runs them in a QEMU guest where the
//! kernel has no CAN.

#[path = "../common/mod.rs"]
mod common;

mod replay;
mod rig;
mod smoke;
