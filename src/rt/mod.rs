//! The real-time edge: clocks, the fixed-step loop with absolute deadlines and explicit overrun
//! policies, allocation-free timing statistics, the real-time set-up of the solver thread and
//! the stop request of SIGINT/SIGTERM. The loop is generic over [`clock::Clock`], so tests and
//! replay run it in virtual time and benches run it on the wall clock.

pub mod clock;
pub mod fixed_step;
pub mod sample;
pub mod shm;
pub mod signal;
pub mod thread;
pub mod timing;
