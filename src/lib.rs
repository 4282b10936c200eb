//! touchdown: a real-time hardware-in-the-loop drop emulator for active-magnetic-bearing
//! machines, and the high-fidelity drop model it is checked against.
//!
//! The modules in layers, lowest first; each uses only the layers below its own
//! (`tests/system/layering.rs` holds the source to it):
//!
//! 0. [`rng`], [`plot`], [`rt`]: seeded randomness, PNG charts; clocks, the fixed-step loop, timing.
//! 1. [`can`]: the CAN protocol, its codec, counters and transports.
//! 2. [`config`]: the machine as TOML, validated with key paths in every message.
//! 3. [`model`]: pure physics (rotor, bearings, damper, contacts, heat, fatigue, magnetic bearings).
//! 4. [`sim`], [`scenario`]: drops and analyses built from the models; scenario timelines.
//! 5. [`emulator`]: the emulated machine as the solver steps it, its records and the verdict.
//! 6. [`log`], [`rig`]: MCAP logs and candump; the reference AMB supervisor.
//! 7. [`live`]: the live view over the Foxglove WebSocket protocol, of a run or a log.
//! 8. [`runtime`]: a run's threads, the CAN bridge and shared memory.
//! 9. [`replay`], [`sweep`]: logged runs replayed and verified; design sweeps.
//! 10. [`cli`]: the command line.

#![deny(missing_docs)]

pub mod can;
pub mod cli;
pub mod config;
pub mod emulator;
pub mod live;
pub mod log;
pub mod model;
pub mod plot;
pub mod replay;
pub mod rig;
pub mod rng;
pub mod rt;
pub mod runtime;
pub mod scenario;
pub mod sim;
pub mod sweep;
