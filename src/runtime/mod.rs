//! The emulator at run time: the threads around the pure [`crate::emulator::Emulator`] and the
//! bounded queues between them.
//!
//! - [`run`]: a whole run: the solver thread on the fixed-step loop, the logger, the
//!   shared-memory publisher, the fatigue count and the CAN bridge, and the run's report;
//! - [`bridge`]: the emulator's end of the CAN bus (feedback out, commands in, counters, the raw
//!   frames to the log);
//! - [`bus_faults`]: the scenario's faults on the bus, as the bridge applies them;
//! - [`fatigue`]: the inner-race fatigue count off the solver thread;
//! - [`shm`]: the state on iceoryx2 shared memory for other processes.

pub mod bridge;
pub mod bus_faults;
pub mod fatigue;
pub mod run;
pub mod shm;
