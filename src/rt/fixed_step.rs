//! The fixed-step loop: absolute deadlines start + k·period, per-step lateness, compute time and
//! period, and an explicit overrun policy (the names follow tokio's `MissedTickBehavior`, whose
//! interval is not a kHz clock: this loop runs on its own thread).

use serde::{Deserialize, Serialize};

use super::clock::Clock;
use super::timing::{Histogram, Percentiles};

/// What to do when a step ends after the next step's deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "limit")]
pub enum OverrunPolicy {
    /// Run the missed steps back to back until the loop is on time again: model time stays
    /// tied to the wall clock, steps come in a burst.
    CatchUp,
    /// Drop the missed ticks and wait for the next deadline still ahead: steps stay evenly
    /// spaced, model time falls behind the wall clock by the skipped ticks.
    Skip,
    /// Like `CatchUp`, but stop with an error at this many overruns.
    AbortAfter(u64),
}

/// Whether the loop goes on after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    /// Keep stepping.
    Continue,
    /// Stop after this step.
    Stop,
}

/// What the loop tells a step about itself.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepInfo {
    /// Index of the step (0, 1, ...), counting executed steps.
    pub index: u64,
    /// Its absolute deadline on the loop's clock.
    pub deadline_ns: u64,
    /// When it woke.
    pub wake_ns: u64,
    /// Wake-up minus deadline.
    pub lateness_ns: u64,
    /// Time since the previous wake-up (0 for the first step).
    pub period_ns: u64,
    /// Overruns before this step.
    pub overruns: u64,
}

/// Errors of the loop.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoopError {
    /// The abort-after-N policy fired.
    #[error(
        "aborted at step {step}: {overruns} overruns reached the limit of the abort-after-{limit} policy"
    )]
    TooManyOverruns {
        /// Index of the step that overran last.
        step: u64,
        /// Overruns counted.
        overruns: u64,
        /// The policy's limit.
        limit: u64,
    },
}

/// Timing of a loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopTiming {
    /// Wake-up minus deadline of each step.
    pub lateness: Histogram,
    /// Time spent in each step.
    pub compute: Histogram,
    /// Time between successive wake-ups.
    pub period: Histogram,
    /// Steps that ended after the next deadline.
    pub overruns: u64,
    /// Ticks dropped by the skip policy.
    pub skipped_ticks: u64,
    /// Steps run.
    pub steps: u64,
}

/// The figures of a loop run, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingReport {
    /// Nominal period.
    pub period_us: f64,
    /// Lateness percentiles.
    pub lateness: Percentiles,
    /// Compute-time percentiles.
    pub compute: Percentiles,
    /// Measured periods.
    pub measured_period: Percentiles,
    /// Overruns.
    pub overruns: u64,
    /// Skipped ticks.
    pub skipped_ticks: u64,
    /// Steps run.
    pub steps: u64,
}

/// A fixed-step loop with its preallocated statistics.
#[derive(Debug, Clone)]
pub struct FixedStepLoop {
    period_ns: u64,
    policy: OverrunPolicy,
    timing: LoopTiming,
}

impl FixedStepLoop {
    /// A loop of `period_ns` (at least 1) under `policy`; the histograms resolve 1 µs up to 100
    /// periods (and at least 10 ms).
    pub fn new(period_ns: u64, policy: OverrunPolicy) -> Self {
        let period_ns = period_ns.max(1);
        let ceiling = (100 * period_ns).max(10_000_000);
        Self {
            period_ns,
            policy,
            timing: LoopTiming {
                lateness: Histogram::new(ceiling),
                compute: Histogram::new(ceiling),
                period: Histogram::new(ceiling),
                overruns: 0,
                skipped_ticks: 0,
                steps: 0,
            },
        }
    }

    /// The statistics so far.
    pub fn timing(&self) -> &LoopTiming {
        &self.timing
    }

    /// The statistics as figures.
    pub fn report(&self) -> TimingReport {
        let t = &self.timing;
        TimingReport {
            period_us: self.period_ns as f64 / 1e3,
            lateness: t.lateness.percentiles(),
            compute: t.compute.percentiles(),
            measured_period: t.period.percentiles(),
            overruns: t.overruns,
            skipped_ticks: t.skipped_ticks,
            steps: t.steps,
        }
    }

    /// Runs up to `steps` steps, step k waking at start + k·period (plus skipped ticks);
    /// `step(clock, info)` does the work. Returns the steps run. Allocation-free.
    pub fn run<C: Clock, F: FnMut(&mut C, &StepInfo) -> StepOutcome>(
        &mut self,
        clock: &mut C,
        steps: u64,
        mut step: F,
    ) -> Result<u64, LoopError> {
        let start = clock.now_ns();
        let mut tick: u64 = 0;
        let mut last_wake: Option<u64> = None;
        let mut executed: u64 = 0;
        while executed < steps {
            let deadline = start.saturating_add(tick.saturating_mul(self.period_ns));
            clock.wait_until_ns(deadline);
            let wake = clock.now_ns();
            let lateness_ns = wake.saturating_sub(deadline);
            self.timing.lateness.record(lateness_ns);
            let period_ns = last_wake.map_or(0, |prev| wake.saturating_sub(prev));
            if last_wake.is_some() {
                self.timing.period.record(period_ns);
            }
            last_wake = Some(wake);
            let info = StepInfo {
                index: executed,
                deadline_ns: deadline,
                wake_ns: wake,
                lateness_ns,
                period_ns,
                overruns: self.timing.overruns,
            };
            let outcome = step(clock, &info);
            let end = clock.now_ns();
            self.timing.compute.record(end.saturating_sub(wake));
            executed += 1;
            self.timing.steps += 1;
            tick += 1;
            let next = start.saturating_add(tick.saturating_mul(self.period_ns));
            if end > next {
                self.timing.overruns += 1;
                match self.policy {
                    OverrunPolicy::CatchUp => {}
                    OverrunPolicy::Skip => {
                        let missed = (end - next) / self.period_ns + 1;
                        tick += missed;
                        self.timing.skipped_ticks += missed;
                    }
                    OverrunPolicy::AbortAfter(limit) => {
                        if self.timing.overruns >= limit {
                            return Err(LoopError::TooManyOverruns {
                                step: executed - 1,
                                overruns: self.timing.overruns,
                                limit,
                            });
                        }
                    }
                }
            }
            if outcome == StepOutcome::Stop {
                break;
            }
        }
        Ok(executed)
    }
}
