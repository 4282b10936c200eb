//! The real-time edge, knowing nothing of the machine: clocks, the fixed-step loop with absolute
//! deadlines and explicit overrun policies, allocation-free timing statistics and per-step
//! timing, the real-time set-up of a thread and the stop request of SIGINT/SIGTERM. The loop is generic over [`clock::Clock`], so tests and
//! replay run it in virtual time and benches run it on the wall clock.

pub mod clock;
pub mod fixed_step;
pub mod signal;
pub mod thread;
pub mod timing;
