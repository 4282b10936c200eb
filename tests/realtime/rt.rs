//! The fixed-step loop in virtual time: absolute deadlines, the overrun policies, and the
//! timing statistics; and on the wall clock, a lower bound only (iceoryx2's rule: timing tests
//! assert "at least", never a maximum).

use crate::common;

use touchdown::rt::clock::{Clock, MonotonicClock, VirtualClock};
use touchdown::rt::fixed_step::{FixedStepLoop, LoopError, OverrunPolicy, StepInfo, StepOutcome};
use touchdown::rt::timing::Histogram;

const PERIOD_NS: u64 = 100_000; // 10 kHz

/// Steps costing up to 90% of the period wake exactly on start + k·period: no drift however the
/// cost varies.
#[test]
fn deadlines_are_absolute() {
    let _one = common::serial();
    let mut clock = VirtualClock::new();
    clock.advance_ns(12_345);
    let mut lp = FixedStepLoop::new(PERIOD_NS, OverrunPolicy::CatchUp);
    let mut wakes = Vec::new();
    let mut seed = 7u64;
    let ran = lp
        .run(&mut clock, 10_000, |c, _| {
            wakes.push(c.now_ns());
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            c.advance_ns((seed >> 33) % (PERIOD_NS * 9 / 10));
            StepOutcome::Continue
        })
        .unwrap();
    assert_eq!(ran, 10_000);
    for (k, w) in wakes.iter().enumerate() {
        assert_eq!(*w, 12_345 + k as u64 * PERIOD_NS, "step {k}");
    }
    let t = lp.timing();
    assert_eq!(
        (t.overruns, t.skipped_ticks, t.lateness.quantile_ns(1.0)),
        (0, 0, 0)
    );
    assert_eq!(lp.report().measured_period.p50_us, 100.0);
}

/// Every 10th step costs 3.5 periods. Catch-up runs the late steps back to back and is on time
/// again after them; skip drops the 3 ticks each slow step covers.
#[test]
fn overrun_policies_catch_up_and_skip() {
    let _one = common::serial();
    let slow = |c: &mut VirtualClock, info: &StepInfo| {
        let k = info.index;
        c.advance_ns(if k % 10 == 9 { 350_000 } else { 10_000 });
        StepOutcome::Continue
    };
    let mut clock = VirtualClock::new();
    let mut catch_up = FixedStepLoop::new(PERIOD_NS, OverrunPolicy::CatchUp);
    assert_eq!(catch_up.run(&mut clock, 1000, slow).unwrap(), 1000);
    let t = catch_up.timing();
    assert_eq!(t.skipped_ticks, 0);
    // The slow step overruns; the next two still end late (catching up), then it is on time.
    // The 100th slow step is the last step, with no catch-up after it.
    assert_eq!(t.overruns, 99 * 3 + 1, "slow step and two catch-up steps");
    // 1000 steps, each on its own tick, finish near 1000 periods.
    assert!(
        clock.now_ns() <= 1000 * PERIOD_NS + 350_000,
        "{}",
        clock.now_ns()
    );

    let mut clock = VirtualClock::new();
    let mut skip = FixedStepLoop::new(PERIOD_NS, OverrunPolicy::Skip);
    assert_eq!(skip.run(&mut clock, 1000, slow).unwrap(), 1000);
    let t = skip.timing();
    assert_eq!(t.overruns, 100);
    assert_eq!(
        t.skipped_ticks, 300,
        "a 350 us step covers 3 more deadlines"
    );
    assert_eq!(
        t.lateness.quantile_ns(1.0),
        0,
        "after a skip the loop waits for a future deadline"
    );
    assert!(clock.now_ns() >= 1300 * PERIOD_NS - PERIOD_NS);
}

/// Abort-after-N stops at the Nth overrun and names the step.
#[test]
fn abort_after_n_overruns() {
    let _one = common::serial();
    let mut clock = VirtualClock::new();
    let mut lp = FixedStepLoop::new(PERIOD_NS, OverrunPolicy::AbortAfter(3));
    let mut ran = 0;
    let err = lp
        .run(&mut clock, 1000, |c, info| {
            let k = info.index;
            ran += 1;
            c.advance_ns(if k % 50 == 49 { 150_000 } else { 1_000 });
            StepOutcome::Continue
        })
        .unwrap_err();
    assert_eq!(
        err,
        LoopError::TooManyOverruns {
            step: 149,
            overruns: 3,
            limit: 3
        }
    );
    assert_eq!(ran, 150);
}

/// A step can stop the loop.
#[test]
fn step_can_stop() {
    let _one = common::serial();
    let mut clock = VirtualClock::new();
    let mut lp = FixedStepLoop::new(PERIOD_NS, OverrunPolicy::CatchUp);
    let ran = lp
        .run(&mut clock, 100, |_, info| {
            if info.index == 41 {
                StepOutcome::Stop
            } else {
                StepOutcome::Continue
            }
        })
        .unwrap();
    assert_eq!(ran, 42);
}

/// Histogram quantiles: exact to the 1 µs bucket, overflow keeps the exact maximum.
#[test]
fn histogram_quantiles() {
    let _one = common::serial();
    let mut h = Histogram::new(1_000_000);
    for us in 1..=1000u64 {
        h.record(us * 1000 - 500);
    }
    let p = h.percentiles();
    assert_eq!(p.count, 1000);
    assert_eq!(p.p50_us, 500.0);
    assert_eq!(p.p99_us, 990.0);
    assert_eq!(p.p999_us, 999.0);
    assert!((p.mean_us - 500.0).abs() < 1e-9);
    h.record(5_000_000_000);
    assert_eq!(h.percentiles().max_us, 5_000_000.0);
    assert_eq!(h.quantile_ns(1.0), 5_000_000_000);
}

/// Issue 22, 4: above the histogram's ceiling, percentiles still separate: a run whose every
/// step is late by more than the ceiling (a catch-up backlog growing to 2.1 s) gets each
/// percentile within 1/64 of the exact order statistic, never above it, instead of the maximum
/// for all of them.
#[test]
fn histogram_percentiles_above_the_ceiling_stay_apart() {
    let _one = common::serial();
    let mut h = Histogram::new(10_000_000);
    // Lateness growing by 1.0647 ms a step over 2,000 steps: 1.06 ms to 2.129 s.
    let samples: Vec<u64> = (1..=2000u64).map(|k| k * 1_064_770).collect();
    for &ns in &samples {
        h.record(ns);
    }
    for q in [0.5, 0.9, 0.99, 0.999] {
        let exact = samples[(q * 2000.0_f64).ceil() as usize - 1];
        let got = h.quantile_ns(q);
        assert!(
            got >= exact && (got - exact) as f64 <= exact as f64 / 64.0,
            "q {q}: {got} ns against the exact {exact} ns"
        );
    }
    let p = h.percentiles();
    assert!(p.p50_us < 0.51 * p.max_us && p.p99_us < p.max_us, "{p:?}");
    assert_eq!(p.max_us, 2_129_540.0);
}

/// On the wall clock, 200 steps of 1 ms take at least 199 ms (deadlines are honoured, never
/// early).
#[test]
fn wall_clock_waits_at_least_until_deadlines() {
    let _one = common::serial();
    let mut clock = MonotonicClock::new(50_000);
    let mut lp = FixedStepLoop::new(1_000_000, OverrunPolicy::CatchUp);
    let start = clock.now_ns();
    let mut wakes = Vec::with_capacity(200);
    lp.run(&mut clock, 200, |c, _| {
        wakes.push(c.now_ns());
        StepOutcome::Continue
    })
    .unwrap();
    assert!(wakes.last().unwrap() - start >= 199_000_000);
    for (k, w) in wakes.iter().enumerate() {
        assert!(*w >= start + k as u64 * 1_000_000, "step {k} woke early");
    }
}
