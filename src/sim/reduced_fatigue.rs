//! Inner-race fatigue of the real-time model (paper section 7, eq. 52-58): the reduced model's
//! quasi-static ball set gives each ball's inner-race load from the inner race's offset, and
//! the segmented race of [`InnerRaceFatigue`] counts the shear cycles as the balls pass.
//!
//! The model steps at kHz rates, coarser than the ball passes over a segment of the race, so
//! each step is cut into substeps of at most half a segment of the balls' travel over the race,
//! the angles, offset and speed linear across the step: every pass of every ball over every
//! segment is seen (the sampling condition of [`InnerRaceFatigue`]). Pure: no threads or I/O;
//! the emulator runs it off the solver thread, as its histories grow with the drop.

use std::f64::consts::{PI, TAU};

use crate::config::MachineConfig;
use crate::model::ball_bearing::{BallBearing, BallLoadTable};
use crate::model::fatigue::{FatigueError, FatigueSummary, InnerRaceFatigue, SnCurve};
use crate::sim::reduced::{BEARINGS, Outputs, State, top_inner_speed_rad_s};
use crate::sim::trace::{DropPhase, phase_damage};

/// Approach range of the ball-load table: the ball set's deflection in a drop stays within
/// tens of micrometres; beyond, the table extrapolates by Hertz.
const MAX_APPROACH_M: f64 = 100e-6;

/// Approach points of the table (0.5 µm apart).
const APPROACH_POINTS: usize = 401;

/// Inner-race speeds of the table (the balls' centrifugal wedging loads the inner contacts).
const SPEED_ROWS: usize = 17;

/// What the fatigue count needs of one bearing after a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BearingLoad {
    /// Inner-race angle, wrapped to [0, 2π).
    pub inner_angle_rad: f64,
    /// Cage angle, wrapped to [0, 2π).
    pub cage_angle_rad: f64,
    /// Inner-race spin speed.
    pub inner_speed_rad_s: f64,
    /// The inner race's centre from the outer race's (the ball set's deflection).
    pub inner_offset_m: [f64; 2],
}

/// What the fatigue count needs of a step: both bearings at the step's end.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FatigueSample {
    /// Simulated time.
    pub time_s: f64,
    /// Each auxiliary bearing.
    pub bearings: [BearingLoad; BEARINGS],
}

impl FatigueSample {
    /// The sample of a state and its step's outputs.
    pub fn of(state: &State, out: &Outputs) -> Self {
        Self {
            time_s: state.time_s,
            bearings: std::array::from_fn(|b| BearingLoad {
                inner_angle_rad: state.bearings[b].inner_angle_rad,
                cage_angle_rad: state.bearings[b].cage_angle_rad,
                inner_speed_rad_s: state.bearings[b].inner_speed_rad_s,
                inner_offset_m: out.bearings[b].inner_offset_m,
            }),
        }
    }
}

/// Errors of setting the count up.
#[derive(Debug, thiserror::Error)]
pub enum ReducedFatigueError {
    /// The configuration lacks the auxiliary bearing.
    #[error("the configuration has no [auxiliary_bearing] section, which the fatigue count needs")]
    MissingBearing,
    /// The fatigue model refused a parameter.
    #[error("auxiliary_bearing: {0}")]
    Fatigue(#[from] FatigueError),
}

/// The inner-race fatigue count of both bearings over one drop: [`push`](Self::push) every
/// step's sample, read [`summaries`](Self::summaries) at any time, [`reset`](Self::reset) for
/// the next drop.
#[derive(Debug, Clone)]
pub struct ReducedFatigue {
    counters: [InnerRaceFatigue; BEARINGS],
    /// Each bearing's count split by phase, when asked for ([`split_by_phase`](Self::split_by_phase)).
    phase_counters: Option<[[InnerRaceFatigue; 3]; BEARINGS]>,
    /// The phase each bearing is in ([`push_in`](Self::push_in)).
    phases: [DropPhase; BEARINGS],
    loads: BallLoadTable,
    ball_count: usize,
    /// Largest turn of the balls over the race between two recorded instants: half a segment.
    max_relative_step_rad: f64,
    previous: Option<FatigueSample>,
    /// Whether the previous recorded instant loaded no ball (then an unloaded one adds nothing).
    previous_unloaded: [bool; BEARINGS],
    ball_loads_n: Vec<f64>,
    recorded: u64,
}

impl ReducedFatigue {
    /// The count of the configuration's bearing: its segments, Hertz ellipse, material, ball–race
    /// friction and the S-N curve of [`SnCurve::AISI_52100_SHEAR`], as the high-fidelity drop's.
    pub fn new(config: &MachineConfig) -> Result<Self, ReducedFatigueError> {
        let ab = config
            .auxiliary_bearing
            .as_ref()
            .ok_or(ReducedFatigueError::MissingBearing)?;
        let bearing = BallBearing::from_config(ab);
        let b = &ab.bearing;
        let counter = InnerRaceFatigue::new(
            ab.fatigue_segments,
            bearing.ball_count,
            bearing.inner_ellipse,
            b.young_modulus_pa,
            b.poisson_ratio,
            ab.ball_race_friction,
            SnCurve::AISI_52100_SHEAR,
        )?;
        let top_speed_rad_s = top_inner_speed_rad_s(config, ab, &bearing);
        Ok(Self {
            max_relative_step_rad: PI / counter.segment_count() as f64,
            phase_counters: None,
            phases: [DropPhase::Impact; BEARINGS],
            counters: std::array::from_fn(|_| counter.clone()),
            loads: bearing.ball_load_table(
                MAX_APPROACH_M,
                APPROACH_POINTS,
                top_speed_rad_s,
                SPEED_ROWS,
            ),
            ball_count: bearing.ball_count,
            previous: None,
            previous_unloaded: [true; BEARINGS],
            ball_loads_n: vec![0.0; bearing.ball_count],
            recorded: 0,
        })
    }

    /// The same count, also split by the drop's phase ([`push_in`](Self::push_in),
    /// [`phased_summaries`](Self::phased_summaries)); not for [`compact`](Self::compact).
    pub fn split_by_phase(mut self) -> Self {
        self.phase_counters = Some(std::array::from_fn(|b| {
            std::array::from_fn(|_| self.counters[b].clone())
        }));
        self
    }

    /// [`push`](Self::push) of a step that ends with each bearing in `phases`: the step's
    /// instants count in those phases.
    pub fn push_in(
        &mut self,
        sample: &FatigueSample,
        phases: [DropPhase; BEARINGS],
    ) -> Result<(), FatigueError> {
        self.phases = phases;
        self.push(sample)
    }

    /// Counts a step: the instants between the previous sample and this one, at most half a
    /// segment of ball travel apart. Samples must come every step: the angles may turn by less
    /// than π between two of them.
    pub fn push(&mut self, sample: &FatigueSample) -> Result<(), FatigueError> {
        let Some(previous) = self.previous.replace(*sample) else {
            for b in 0..BEARINGS {
                self.record(b, &sample.bearings[b])?;
            }
            return Ok(());
        };
        for b in 0..BEARINGS {
            let (p, c) = (previous.bearings[b], sample.bearings[b]);
            let turn = |from: f64, to: f64| (to - from + PI).rem_euclid(TAU) - PI;
            let inner_turn_rad = turn(p.inner_angle_rad, c.inner_angle_rad);
            let cage_turn_rad = turn(p.cage_angle_rad, c.cage_angle_rad);
            let relative_rad = (cage_turn_rad - inner_turn_rad).abs();
            // At most one per half segment: bounded by 2n, as |relative| ≤ 2π.
            let instants = (relative_rad / self.max_relative_step_rad).ceil().max(1.0) as usize;
            for k in 1..=instants {
                let f = k as f64 / instants as f64;
                let mix = |a: f64, z: f64| a + (z - a) * f;
                let at = BearingLoad {
                    inner_angle_rad: p.inner_angle_rad + f * inner_turn_rad,
                    cage_angle_rad: p.cage_angle_rad + f * cage_turn_rad,
                    inner_speed_rad_s: mix(p.inner_speed_rad_s, c.inner_speed_rad_s),
                    inner_offset_m: [
                        mix(p.inner_offset_m[0], c.inner_offset_m[0]),
                        mix(p.inner_offset_m[1], c.inner_offset_m[1]),
                    ],
                };
                self.record(b, &at)?;
            }
        }
        Ok(())
    }

    /// Records one instant of bearing `b`: ball j at α_cage + 2πj/z carries the load of its
    /// approach, the offset projected on its direction.
    fn record(&mut self, b: usize, at: &BearingLoad) -> Result<(), FatigueError> {
        let pitch_rad = TAU / self.ball_count as f64;
        let mut unloaded = true;
        for (j, load) in self.ball_loads_n.iter_mut().enumerate() {
            let (sin, cos) = (at.cage_angle_rad + pitch_rad * j as f64).sin_cos();
            let approach_m = at.inner_offset_m[0] * cos + at.inner_offset_m[1] * sin;
            *load = self.loads.inner_load_n(approach_m, at.inner_speed_rad_s);
            unloaded &= *load == 0.0;
        }
        // An unloaded race after an unloaded race adds no reversal (a NaN load is not
        // unloaded: the count refuses it).
        if unloaded && self.previous_unloaded[b] {
            return Ok(());
        }
        self.previous_unloaded[b] = unloaded;
        self.recorded += 1;
        if let Some(split) = &mut self.phase_counters {
            split[b][self.phases[b] as usize].record(
                at.inner_angle_rad,
                at.cage_angle_rad,
                &self.ball_loads_n,
            )?;
        }
        self.counters[b].record(at.inner_angle_rad, at.cage_angle_rad, &self.ball_loads_n)
    }

    /// Each bearing's count so far (eq. 57-58: the weakest segment's damage, life in drops).
    pub fn summaries(&self) -> [FatigueSummary; BEARINGS] {
        std::array::from_fn(|b| self.counters[b].finish())
    }

    /// Each bearing's count with the damage of each phase to its weakest segment (zeros when
    /// the count is not [split](Self::split_by_phase)).
    pub fn phased_summaries(&self) -> [(FatigueSummary, [f64; 3]); BEARINGS] {
        std::array::from_fn(|b| {
            let whole = self.counters[b].finish();
            let by_phase = self
                .phase_counters
                .as_ref()
                .map_or([0.0; 3], |split| phase_damage(&whole, &split[b]));
            (whole, by_phase)
        })
    }

    /// Counts the cycles closed so far into each segment's damage and drops their history
    /// ([`InnerRaceFatigue::compact`]): exact, and memory stays bounded over a long touchdown.
    pub fn compact(&mut self) {
        for c in &mut self.counters {
            c.compact();
        }
    }

    /// Instants recorded so far, over both bearings.
    pub fn recorded(&self) -> u64 {
        self.recorded
    }

    /// Forgets the drop: fresh histories for the next one.
    pub fn reset(&mut self) {
        for c in self
            .counters
            .iter_mut()
            .chain(self.phase_counters.iter_mut().flatten().flatten())
        {
            c.clear();
        }
        self.phases = [DropPhase::Impact; BEARINGS];
        self.previous = None;
        self.previous_unloaded = [true; BEARINGS];
        self.recorded = 0;
    }
}
