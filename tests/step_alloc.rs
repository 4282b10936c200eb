//! The solver's step allocates nothing: through levitation, power loss, the drop and the whirl
//! on the auxiliary bearings, counted by a global allocator wrapper (this test binary only).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use touchdown::config::MachineConfig;
use touchdown::emulator::{Emulator, Outbox};
use touchdown::rt::sample::{Event, ThermalSample};
use touchdown::scenario::Scenario;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts what reaches the outbox, so the run is seen to produce events and thermal samples.
#[derive(Default)]
struct Tally {
    events: u64,
    thermal: u64,
}

impl Outbox for Tally {
    fn event(&mut self, _: Event) {
        self.events += 1;
    }
    fn thermal(&mut self, _: &ThermalSample) {
        self.thermal += 1;
    }
}

#[test]
fn the_emulator_step_does_not_allocate() {
    let config = MachineConfig::paper().expect("paper machine");
    let mut scenario = Scenario::power_loss().expect("built-in scenario");
    scenario.duration_s = 0.5;
    let mut emulator = Emulator::new(&config, &scenario).expect("emulator");
    let mut tally = Tally::default();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..emulator.steps() {
        emulator.step(&mut tally).expect("step");
    }
    let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(
        during,
        0,
        "{during} allocations in {} steps",
        emulator.steps()
    );
    let report = emulator.report();
    assert!(
        report.touchdown_time_s.is_some(),
        "the run includes the drop"
    );
    assert!(report.max_contact_force_n > 1000.0);
    assert!(
        tally.events >= 3 && tally.thermal >= 400,
        "{} {}",
        tally.events,
        tally.thermal
    );
}
