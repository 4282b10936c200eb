//! SIGINT and SIGTERM as a stop request: the solver loop polls a [`StopFlag`], the run then
//! finalizes its log and prints its summary. A second signal, once the flag is set, terminates
//! the process at once (the signal's default action), in case finalizing hangs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// Set by the first SIGINT or SIGTERM. Cheap to clone and to poll (one atomic load). The
/// handlers stay registered for the life of the process.
#[derive(Debug, Clone)]
pub struct StopFlag {
    stop: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl StopFlag {
    /// Registers the handlers for SIGINT and SIGTERM.
    pub fn register() -> std::io::Result<Self> {
        let flag = Self {
            stop: Arc::new(AtomicBool::new(false)),
            signal: Arc::new(AtomicUsize::new(0)),
        };
        for signal in [SIGINT, SIGTERM] {
            // The second signal's default action must be registered before the flag's setter.
            signal_hook::flag::register_conditional_default(signal, Arc::clone(&flag.stop))?;
            // `signal` is a small positive number.
            signal_hook::flag::register_usize(signal, Arc::clone(&flag.signal), signal as usize)?;
            signal_hook::flag::register(signal, Arc::clone(&flag.stop))?;
        }
        Ok(flag)
    }

    /// Whether a stop was requested.
    pub fn is_set(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// The signal that arrived last (`SIGINT` or `SIGTERM`), if any.
    pub fn signal(&self) -> Option<i32> {
        match self.signal.load(Ordering::Relaxed) {
            0 => None,
            s => i32::try_from(s).ok(),
        }
    }
}
