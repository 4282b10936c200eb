//! The solver's step allocates nothing: through levitation, power loss, the drop and the whirl
//! on the auxiliary bearings, counted by the test binaries' allocator wrapper (this thread only).

use crate::common;
use touchdown::config::MachineConfig;
use touchdown::emulator::record::{Event, ThermalSample};
use touchdown::emulator::{Emulator, Outbox};
use touchdown::scenario::Scenario;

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
    let before = common::allocations();
    for _ in 0..emulator.steps() {
        emulator.step(&mut tally).expect("step");
    }
    let during = common::allocations() - before;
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
