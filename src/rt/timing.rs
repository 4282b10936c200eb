//! Allocation-free timing statistics: a 1 µs histogram up to a ceiling, logarithmic buckets
//! above it, and the exact maximum.

use serde::Serialize;

/// Resolution of the histogram.
const BUCKET_NS: u64 = 1_000;
/// Above the ceiling, each octave (a factor of two) is split into this many buckets of equal
/// width: the upper edge of a sample's bucket is within 1/64 (1.6 %) of the sample.
const SUB_BUCKETS_LOG2: u32 = 6;
/// Logarithmic buckets: every octave of a `u64`.
const LOG_BUCKETS: usize = 64 << SUB_BUCKETS_LOG2;

/// The logarithmic bucket of `ns` (at least `1 << SUB_BUCKETS_LOG2`): its octave, then its
/// sub-bucket in the octave.
fn log_bucket(ns: u64) -> usize {
    let octave = 63 - ns.leading_zeros();
    let sub = (ns >> (octave - SUB_BUCKETS_LOG2)) & ((1 << SUB_BUCKETS_LOG2) - 1);
    ((octave as usize) << SUB_BUCKETS_LOG2) + sub as usize
}

/// The largest value of logarithmic bucket `k`.
fn log_bucket_upper_ns(k: usize) -> u64 {
    let octave = (k >> SUB_BUCKETS_LOG2) as u32;
    let sub = (k & ((1 << SUB_BUCKETS_LOG2) - 1)) as u64;
    let width = 1u64 << (octave - SUB_BUCKETS_LOG2);
    ((1u64 << octave) + sub * width).saturating_add(width - 1)
}

/// Samples of one quantity (lateness, compute time, period) in nanoseconds. Percentiles are
/// exact to 1 µs below the ceiling and within 1.6 % above it (logarithmic buckets, as
/// HdrHistogram does), so an overrunning run's lateness percentiles stay apart; the maximum is
/// exact. Recording never allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    buckets: Vec<u32>,
    /// Samples at or above the ceiling, by [`log_bucket`].
    overflow: Vec<u32>,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
}

/// Percentiles of a [`Histogram`], in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Mean.
    pub mean_us: f64,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest sample.
    pub max_us: f64,
}

impl Histogram {
    /// A histogram with 1 µs buckets up to `ceiling_ns` (allocated once, here).
    pub fn new(ceiling_ns: u64) -> Self {
        let n = usize::try_from(ceiling_ns.div_ceil(BUCKET_NS))
            .unwrap_or(usize::MAX)
            .max(1);
        Self {
            buckets: vec![0; n],
            overflow: vec![0; LOG_BUCKETS],
            count: 0,
            sum_ns: 0,
            max_ns: 0,
        }
    }

    /// Adds one sample.
    pub fn record(&mut self, ns: u64) {
        let k = usize::try_from(ns / BUCKET_NS).unwrap_or(usize::MAX);
        let b = match self.buckets.get_mut(k) {
            Some(b) => b,
            // Past the linear buckets ns >= 1 µs, so its octave holds the sub-buckets.
            None => &mut self.overflow[log_bucket(ns.max(BUCKET_NS))],
        };
        *b = b.saturating_add(1);
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The value below which a fraction `q` of the samples lie (upper edge of its bucket, at
    /// most the maximum), nanoseconds.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (k, &c) in self.buckets.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return ((k as u64 + 1) * BUCKET_NS).min(self.max_ns);
            }
        }
        for (k, &c) in self.overflow.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return log_bucket_upper_ns(k).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// The summary figures.
    pub fn percentiles(&self) -> Percentiles {
        let us = |ns: u64| ns as f64 / 1e3;
        Percentiles {
            count: self.count,
            mean_us: if self.count > 0 {
                self.sum_ns as f64 / self.count as f64 / 1e3
            } else {
                0.0
            },
            p50_us: us(self.quantile_ns(0.5)),
            p99_us: us(self.quantile_ns(0.99)),
            p999_us: us(self.quantile_ns(0.999)),
            max_us: us(self.max_ns),
        }
    }
}

/// Timing of one solver step (nanoseconds of the loop's clock).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StepTiming {
    /// Step index.
    pub step: u64,
    /// The step's absolute deadline.
    pub deadline_ns: u64,
    /// Wake-up minus deadline.
    pub lateness_ns: u64,
    /// Time spent in the step.
    pub compute_ns: u64,
    /// Time since the previous wake-up (0 for the first step).
    pub period_ns: u64,
    /// Overruns counted so far.
    pub overruns: u64,
}

/// Most stretches of lost real time a run keeps apart: the default run had 7 to 30 a second on
/// this project's shared 2-core VM (a 1,000 s soak about 9 a second), so a run of 1,000 s at up
/// to 65 a second keeps them all, in 2 MiB; later ones join the last, which counts everything
/// after as lost.
const LOST_SPANS: usize = 65_536;

/// A stretch of steps woken later than the lateness bound, in simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LostSpan {
    /// Simulated time of its first late step.
    pub from_s: f64,
    /// Simulated time of its last late step.
    pub to_s: f64,
    /// Its largest lateness.
    pub max_lateness_us: f64,
    /// Late steps in it.
    pub steps: u64,
}

/// Where a fixed-step run lost real time: the stretches of steps woken later than a bound, and
/// the overruns, both counted after a start-up allowance. Recording never allocates.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LostTime {
    /// The lateness bound.
    pub max_lateness_us: f64,
    /// Simulated time at the start that is not counted.
    pub startup_allowance_s: f64,
    /// The stretches, in order (at most 65,536: a later one joins the last).
    pub spans: Vec<LostSpan>,
    /// Steps counted (after the allowance).
    pub steps: u64,
    /// Overruns among them.
    pub overruns: u64,
    /// Late steps closer than this in simulated time join one stretch.
    #[serde(skip)]
    join_s: f64,
    /// The loop's overrun count when counting started.
    #[serde(skip)]
    overruns_before: Option<u64>,
}

impl LostTime {
    /// A record of a run with steps of `step_s`, lateness bound `max_lateness_ns`, not counting
    /// the first `startup_allowance_s` (the stretches' storage is allocated here).
    pub fn new(max_lateness_ns: u64, startup_allowance_s: f64, step_s: f64) -> Self {
        Self {
            max_lateness_us: max_lateness_ns as f64 / 1e3,
            startup_allowance_s,
            spans: Vec::with_capacity(LOST_SPANS),
            steps: 0,
            overruns: 0,
            join_s: (10.0 * step_s).max(max_lateness_ns as f64 * 1e-9),
            overruns_before: None,
        }
    }

    /// Records a step at simulated time `sim_time_s`, woken `lateness_ns` late, with the loop's
    /// overrun count `overruns` so far.
    pub fn record(&mut self, sim_time_s: f64, lateness_ns: u64, overruns: u64) {
        if sim_time_s < self.startup_allowance_s {
            return;
        }
        let before = *self.overruns_before.get_or_insert(overruns);
        self.steps += 1;
        self.overruns = overruns - before.min(overruns);
        let lateness_us = lateness_ns as f64 / 1e3;
        if lateness_us <= self.max_lateness_us {
            return;
        }
        let joins = self.spans.len() == LOST_SPANS
            || self
                .spans
                .last()
                .is_some_and(|s| sim_time_s - s.to_s <= self.join_s);
        match self.spans.last_mut() {
            Some(s) if joins => {
                s.to_s = sim_time_s;
                s.max_lateness_us = s.max_lateness_us.max(lateness_us);
                s.steps += 1;
            }
            _ => self.spans.push(LostSpan {
                from_s: sim_time_s,
                to_s: sim_time_s,
                max_lateness_us: lateness_us,
                steps: 1,
            }),
        }
    }

    /// Overruns over the steps counted (0 when none were).
    pub fn overrun_fraction(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.overruns as f64 / self.steps as f64
        }
    }

    /// The stretch with the largest lateness that overlaps `from_s` to `to_s`, if any.
    pub fn worst_in(&self, from_s: f64, to_s: f64) -> Option<&LostSpan> {
        self.spans
            .iter()
            .filter(|s| s.to_s >= from_s && s.from_s <= to_s)
            .max_by(|a, b| a.max_lateness_us.total_cmp(&b.max_lateness_us))
    }
}
