//! Clocks for the fixed-step loop: the monotonic wall clock and a virtual clock.

use std::time::{Duration, Instant};

/// A source of time that can wait for an absolute deadline (as rtic's `Monotonic` or embassy's
/// `Ticker`: waiting for `deadline = start + k·period`, not sleeping a period each time, keeps
/// the loop from drifting).
pub trait Clock {
    /// Nanoseconds since the clock's origin.
    fn now_ns(&self) -> u64;
    /// Returns at (or as soon as possible after) `deadline_ns`; at once if it has passed.
    fn wait_until_ns(&mut self, deadline_ns: u64);
}

/// The monotonic wall clock. Waits sleep until shortly before the deadline and spin the rest,
/// since a plain sleep on a shared VM overshoots by tens of microseconds.
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    origin: Instant,
    spin_ns: u64,
}

impl MonotonicClock {
    /// A clock whose origin is now, spinning the last `spin_ns` of each wait.
    pub fn new(spin_ns: u64) -> Self {
        Self {
            origin: Instant::now(),
            spin_ns,
        }
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        let now = self.now_ns();
        if deadline_ns > now + self.spin_ns {
            std::thread::sleep(Duration::from_nanos(deadline_ns - now - self.spin_ns));
        }
        while self.now_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }
}

/// A clock that reads `jump_ns` late from `at_ns` after its first reading (the loop's start, so
/// that the jump lands at that simulated time whatever the set-up before the loop took), as a
/// machine that stalled looks to a loop: the steps from there wake late and catch up. A test
/// hook (`[test_hooks] clock_jump`), so that lost real time can be injected into any run.
#[derive(Debug, Clone)]
pub struct JumpingClock<C> {
    inner: C,
    at_ns: u64,
    jump_ns: u64,
    /// The inner clock's first reading.
    start_ns: std::cell::Cell<Option<u64>>,
}

impl<C: Clock> JumpingClock<C> {
    /// `inner`, jumping forward by `jump_ns` at `at_ns` after its first reading.
    pub fn new(inner: C, at_ns: u64, jump_ns: u64) -> Self {
        Self {
            inner,
            at_ns,
            jump_ns,
            start_ns: std::cell::Cell::new(None),
        }
    }

    /// The inner clock's time of the jump.
    fn jump_at_ns(&self, inner_ns: u64) -> u64 {
        let start = self.start_ns.get().unwrap_or(inner_ns);
        self.start_ns.set(Some(start));
        start.saturating_add(self.at_ns)
    }
}

impl<C: Clock> Clock for JumpingClock<C> {
    fn now_ns(&self) -> u64 {
        let t = self.inner.now_ns();
        if t >= self.jump_at_ns(t) {
            t.saturating_add(self.jump_ns)
        } else {
            t
        }
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        // A deadline before the jump waits on the inner clock as it is; one after it, less the
        // jump (the inner clock has that much less to go).
        let at = self.jump_at_ns(self.inner.now_ns());
        let inner_deadline = if deadline_ns >= at.saturating_add(self.jump_ns) {
            deadline_ns - self.jump_ns
        } else {
            deadline_ns.min(at)
        };
        self.inner.wait_until_ns(inner_deadline);
    }
}

/// Virtual time: waiting jumps to the deadline, and work takes only the time the caller says it
/// takes ([`VirtualClock::advance_ns`]). The same loop then runs as fast as the CPU allows,
/// deterministically.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VirtualClock {
    now_ns: u64,
}

impl VirtualClock {
    /// A virtual clock at zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// Lets `ns` of virtual time pass (the cost of work, in tests).
    pub fn advance_ns(&mut self, ns: u64) {
        self.now_ns = self.now_ns.saturating_add(ns);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        self.now_ns = self.now_ns.max(deadline_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The jump lands `at_ns` after the first reading, not after the inner clock's epoch: a
    /// loop that starts 1 ms after its clock was made sees it at the time it asked for.
    #[test]
    fn the_jump_counts_from_the_first_reading() {
        let mut inner = VirtualClock::new();
        inner.advance_ns(1_000_000);
        let mut clock = JumpingClock::new(inner, 2_000_000, 10_000_000);
        assert_eq!(clock.now_ns(), 1_000_000);
        clock.wait_until_ns(2_500_000);
        assert_eq!(clock.now_ns(), 2_500_000, "before the jump");
        clock.wait_until_ns(3_000_000);
        assert_eq!(clock.now_ns(), 13_000_000, "reads 10 ms late from 3 ms on");
        clock.wait_until_ns(14_000_000);
        assert_eq!(
            clock.now_ns(),
            14_000_000,
            "a deadline past the jump waits 1 ms"
        );
    }
}
