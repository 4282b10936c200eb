//! touchdown: a real-time hardware-in-the-loop drop emulator for active-magnetic-bearing
//! machines, and the high-fidelity drop model it is checked against.
//!
//! - [`model`]: pure physics (rotor, ...): no threads, CAN or files.
//! - [`sim`]: analyses and steppers built from the models (modal analysis, ...).
//! - [`config`]: the machine as TOML, validated with key paths in every message.
//! - [`rt`]: clocks, the fixed-step loop and its timing statistics.
//! - [`emulator`] and [`scenario`]: the emulated machine as the solver thread steps it, and the
//!   timelines of injected events it runs.
//! - [`rig`]: the reference AMB supervisor the emulator is tested with.
//! - [`sweep`]: design sweeps over parameter axes, local or as Slurm job arrays, merged.
//! - [`log`], [`plot`] and [`cli`]: the edges: MCAP logs, PNG plots and the command line.

#![deny(missing_docs)]

pub mod can;
pub mod cli;
pub mod config;
pub mod emulator;
pub mod log;
pub mod model;
pub mod plot;
pub mod replay;
pub mod rig;
pub mod rng;
pub mod rt;
pub mod scenario;
pub mod sim;
pub mod sweep;
