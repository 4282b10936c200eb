//! Fatigue life of the auxiliary bearing's inner race (paper, section 7, eq. 52-58).
//!
//! The chain, per logged sample of a drop:
//!
//! 1. Each ball's inner-race load Q goes to the inner-race segment under it (eq. 56; the race is
//!    cut into `n` segments, 100 in the paper's Table 4); every other segment gets 0.
//! 2. Q becomes a shear stress through Hertz theory: the contact ellipse (a, b) (Harris &
//!    Kotzalas §6), the peak pressure σ_max = 3Q/(2πab) (eq. 53), the Lundberg–Palmgren
//!    subsurface orthogonal shear amplitude τ₀ (eq. 52, 54) and the surface shear
//!    τ_s = μ σ_max (eq. 55). See [`ContactStress::fatigue_shear_range_pa`] for the one value
//!    that is recorded.
//! 3. Each segment keeps only the reversals of its shear history ([`ReversalFilter`]), so a long
//!    drop costs two numbers per ball pass and segment.
//! 4. At the end, rainflow counting (ASTM E1049-85, [`rainflow`]) turns each history into cycles,
//!    Miner's rule (eq. 57) with an S-N power law for AISI 52100 in shear ([`SnCurve`]) into a
//!    damage per drop, and the weakest segment gives the life in drops (eq. 58).
//!
//! Everything here is pure: no threads, clocks or files.

use std::f64::consts::{PI, TAU};

use serde::Serialize;
use thiserror::Error;

use crate::model::contact::HertzEllipse;

/// The paper's number of inner-race segments (Table 4, eq. 56).
pub const DEFAULT_SEGMENTS: usize = 100;

/// What can be wrong with the inputs of the fatigue model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FatigueError {
    /// A parameter of the model is out of its range.
    #[error("{name} must be {requirement}, got {value}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Its admissible range, in words.
        requirement: &'static str,
        /// The value given.
        value: f64,
    },
    /// [`InnerRaceFatigue::record`] got a load slice whose length is not the ball count.
    #[error("expected one inner-race load per ball ({expected}), got {got}")]
    LoadCount {
        /// The number of balls.
        expected: usize,
        /// The number of loads given.
        got: usize,
    },
    /// A sample (angle or load) is NaN or infinite.
    #[error("{name} is not finite: {value}")]
    NonFinite {
        /// Which input.
        name: &'static str,
        /// The value given.
        value: f64,
    },
}

fn check_positive(name: &'static str, value: f64) -> Result<(), FatigueError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(FatigueError::InvalidParameter {
            name,
            requirement: "finite and > 0",
            value,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Hertz stresses (eq. 52-55)
// ---------------------------------------------------------------------------------------------

/// The auxiliary parameter t ≥ 1 of the Lundberg–Palmgren orthogonal shear stress for an axis
/// ratio b/a ∈ [0, 1]: the root of b/a = √((t²−1)(2t−1)) (paper eq. 54; Lundberg & Palmgren
/// 1947; Harris & Kotzalas, *Rolling Bearing Analysis*, §6 and §23), by bisection. The
/// left-hand side grows monotonically from 0 at t = 1, so the root is unique; b/a ≤ 0 (line
/// contact) gives t = 1, b/a = 1 (circle) t ≈ 1.2808.
pub fn auxiliary_parameter(axis_ratio_b_over_a: f64) -> f64 {
    let target = axis_ratio_b_over_a.max(0.0).powi(2);
    let g = |t: f64| (t * t - 1.0) * (2.0 * t - 1.0);
    if target.is_nan() || target <= 0.0 {
        return 1.0;
    }
    let (mut lo, mut hi) = (1.0_f64, 2.0_f64);
    // b/a ≤ 1 needs hi = 2 at most; grow for callers passing b/a > 1.
    for _ in 0..64 {
        if g(hi) >= target {
            break;
        }
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The ratio τ₀/σ_max of the maximum subsurface orthogonal shear stress amplitude to the peak
/// Hertz pressure, from 2τ₀/σ_max = √(2t−1)/(t(t+1)) (Lundberg & Palmgren 1947; Harris &
/// Kotzalas §6) with t from [`auxiliary_parameter`]. The paper prints the numerator of eq. 52 as
/// √(2(t−1)), which would vanish for line contact; the standard form used here gives 0.25 for
/// b/a → 0 and ≈ 0.2139 for a circle (b/a = 1).
pub fn orthogonal_shear_ratio(axis_ratio_b_over_a: f64) -> f64 {
    let t = auxiliary_parameter(axis_ratio_b_over_a);
    0.5 * (2.0 * t - 1.0).sqrt() / (t * (t + 1.0))
}

/// The stresses of one ball–race contact under one load.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactStress {
    /// Semi-major axis a of the contact ellipse.
    pub semi_major_m: f64,
    /// Semi-minor axis b.
    pub semi_minor_m: f64,
    /// Peak Hertz pressure σ_max = 3Q/(2πab) (eq. 53, here positive in compression).
    pub max_pressure_pa: f64,
    /// Subsurface orthogonal shear stress amplitude τ₀ (eq. 52, 54): the orthogonal shear
    /// below a race point goes +τ₀ → −τ₀ as a ball rolls over it.
    pub orthogonal_shear_pa: f64,
    /// Surface shear τ_s = μ σ_max (eq. 55): pulsating 0 → τ_s as a ball passes.
    pub surface_shear_pa: f64,
}

impl ContactStress {
    /// Hertz stresses of a contact with ellipse `ellipse` under the normal load `load_n`, both
    /// bodies of one material (E, ν), with ball–race friction coefficient μ (eq. 55; the paper
    /// takes 0.2). A load that is not positive gives all zeros.
    pub fn new(
        ellipse: &HertzEllipse,
        load_n: f64,
        young_modulus_pa: f64,
        poisson_ratio: f64,
        ball_race_friction: f64,
    ) -> Self {
        let (a, b) = ellipse.semi_axes_m(load_n, young_modulus_pa, poisson_ratio);
        if !(a > 0.0 && b > 0.0) {
            return Self {
                semi_major_m: 0.0,
                semi_minor_m: 0.0,
                max_pressure_pa: 0.0,
                orthogonal_shear_pa: 0.0,
                surface_shear_pa: 0.0,
            };
        }
        let sigma = 3.0 * load_n / (2.0 * PI * a * b);
        Self {
            semi_major_m: a,
            semi_minor_m: b,
            max_pressure_pa: sigma,
            orthogonal_shear_pa: orthogonal_shear_ratio(b / a) * sigma,
            surface_shear_pa: ball_race_friction * sigma,
        }
    }

    /// The shear *range* one ball pass causes, the quantity recorded for fatigue:
    /// Δτ = max(2τ₀, τ_s).
    ///
    /// Choice (the paper names both stresses but not how they combine): the orthogonal shear is
    /// fully reversed (±τ₀, range 2τ₀; Lundberg & Palmgren 1947; Harris & Kotzalas §23) at a
    /// depth of about 0.5 b, the surface shear pulsating (0 → μσ_max, range μσ_max, eq. 55) at
    /// the surface. They act at different points, so they are not added: the larger range
    /// governs. With μ = 0.2 the orthogonal shear always governs (2τ₀ ≥ 0.43 σ_max); the surface
    /// term takes over for μ above about 0.43–0.5. The segment history of eq. 56 holds one
    /// value per sample (0 between balls), so storing the range makes a pass 0 → Δτ → 0 count
    /// as one cycle of range Δτ, i.e. of amplitude τ₀ for the orthogonal shear.
    pub fn fatigue_shear_range_pa(&self) -> f64 {
        (2.0 * self.orthogonal_shear_pa).max(self.surface_shear_pa)
    }
}

// ---------------------------------------------------------------------------------------------
// Rainflow counting (ASTM E1049-85 §5.4.4)
// ---------------------------------------------------------------------------------------------

/// An incremental peak–valley compressor: takes samples one at a time and keeps only the first
/// sample, the reversals (points where the slope changes sign, plateaus merged) and the latest
/// sample, which stays tentative until the next one. Fed a series, its
/// [`reversals`](Self::reversals) are exactly the points ASTM E1049-85's rainflow counts, so
/// [`cycles`](Self::cycles) equals [`rainflow`] on the whole series, at a memory cost of the
/// reversals only.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReversalFilter {
    reversals: Vec<f64>,
    samples: usize,
}

impl ReversalFilter {
    /// An empty filter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample (finite values only; a NaN is kept but makes the counting meaningless).
    pub fn push(&mut self, sample: f64) {
        self.samples = self.samples.saturating_add(1);
        let n = self.reversals.len();
        if n == 0 {
            self.reversals.push(sample);
            return;
        }
        let last = self.reversals[n - 1];
        if sample == last {
            return; // a repeated sample: a plateau
        }
        if n >= 2 {
            let prev = self.reversals[n - 2];
            if (last - prev) * (sample - last) > 0.0 {
                // Same direction: the tentative end point moves on.
                self.reversals[n - 1] = sample;
                return;
            }
        }
        self.reversals.push(sample);
    }

    /// The reversals so far: first sample, turning points, latest sample (no two equal
    /// neighbours).
    pub fn reversals(&self) -> &[f64] {
        &self.reversals
    }

    /// How many samples were pushed (repeats and non-reversals included).
    pub fn sample_count(&self) -> usize {
        self.samples
    }

    /// Forgets everything, keeping the allocation.
    pub fn clear(&mut self) {
        self.reversals.clear();
        self.samples = 0;
    }

    /// The rainflow cycles of everything pushed so far, as [`rainflow`] would give them for the
    /// whole series.
    pub fn cycles(&self) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::new();
        let mut stack = Vec::new();
        self.for_each_cycle(&mut stack, |range, mean, count| {
            out.push((range, mean, count))
        });
        out
    }

    /// Calls `f(range, mean, count)` for each rainflow cycle, with `stack` as scratch (no other
    /// allocation). Applies [`rainflow`]'s convention that fewer than 3 samples give no cycle.
    fn for_each_cycle(&self, stack: &mut Vec<f64>, f: impl FnMut(f64, f64, f64)) {
        if self.samples < 3 {
            return;
        }
        count_reversals(&self.reversals, stack, f);
    }

    /// Calls `f(range, mean, count)` for each cycle the reversals so far have closed, and keeps
    /// only the rest (the residue of the count and the latest sample), so that memory stays
    /// bounded however long the series. Exact: the three-point count closes cycles in order and
    /// never reopens them, and its residue's ranges decrease, so counting the kept points again
    /// closes none; later samples and [`cycles`](Self::cycles) then give the cycles not yet
    /// reported.
    pub fn compact(&mut self, stack: &mut Vec<f64>, f: impl FnMut(f64, f64, f64)) {
        let n = self.reversals.len();
        if self.samples < 3 || n < 4 {
            return;
        }
        let latest = self.reversals[n - 1];
        close_cycles(&self.reversals[..n - 1], stack, f);
        self.reversals.clear();
        self.reversals.extend_from_slice(stack);
        self.reversals.push(latest);
    }
}

/// The ASTM E1049-85 §5.4.4 three-point rainflow count on a reversal sequence: X is the most
/// recent range, Y the one before it; while X ≥ Y, Y is counted — as a half cycle and its first
/// point dropped if it contains the start point, else as a full cycle and both its points
/// dropped; at the end every remaining range is a half cycle. Mean = (x₁ + x₂)/2.
fn count_reversals(reversals: &[f64], stack: &mut Vec<f64>, mut f: impl FnMut(f64, f64, f64)) {
    close_cycles(reversals, stack, &mut f);
    for pair in stack.windows(2) {
        f((pair[1] - pair[0]).abs(), 0.5 * (pair[0] + pair[1]), 0.5);
    }
}

/// The loop of [`count_reversals`]: the cycles `reversals` close, the residue left in `stack`.
fn close_cycles(reversals: &[f64], stack: &mut Vec<f64>, mut f: impl FnMut(f64, f64, f64)) {
    stack.clear();
    for &x in reversals {
        stack.push(x);
        while stack.len() >= 3 {
            let n = stack.len();
            let (x1, x2, x3) = (stack[n - 3], stack[n - 2], stack[n - 1]);
            let range_x = (x3 - x2).abs();
            let range_y = (x2 - x1).abs();
            if range_x < range_y {
                break;
            }
            if n == 3 {
                f(range_y, 0.5 * (x1 + x2), 0.5);
                stack.remove(0);
            } else {
                f(range_y, 0.5 * (x1 + x2), 1.0);
                stack.truncate(n - 3);
                stack.push(x3);
            }
        }
    }
}

/// Rainflow cycles `(range, mean, count)` of a series by the three-point method of ASTM
/// E1049-85 (2011) §5.4.4, count 1.0 for a full cycle and 0.5 for a half cycle, in the order
/// they close. Repeated samples and points that are not reversals are removed first; the end
/// points count as reversals.
///
/// Conventions shared with the Python `rainflow` package (3.x), the oracle of the tests: a
/// series of fewer than 3 samples gives no cycle (so `[1, 2]` gives none although `[1, 2, 2]`
/// gives a half cycle of range 1: the only case where a repeated sample matters); a constant
/// series gives no cycle (the package reports a half cycle of range 0, which does no damage).
pub fn rainflow(series: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut filter = ReversalFilter::new();
    for &x in series {
        filter.push(x);
    }
    filter.cycles()
}

/// Miner's cumulative damage D = Σ nᵢ/Nᵢ (paper eq. 57) of rainflow cycles `(range, mean,
/// count)`, with `cycles_to_failure(range)` the S-N curve written in cycle range. A cycle whose
/// life is infinite adds nothing.
pub fn miner_damage(cycles: &[(f64, f64, f64)], cycles_to_failure: impl Fn(f64) -> f64) -> f64 {
    cycles
        .iter()
        .map(|&(range, _, count)| {
            let life = cycles_to_failure(range);
            if life.is_infinite() {
                0.0
            } else {
                count / life
            }
        })
        .sum()
}

// ---------------------------------------------------------------------------------------------
// S-N curve (eq. 57-58)
// ---------------------------------------------------------------------------------------------

/// A power-law S-N curve in shear stress *amplitude*: N(τ_a) = N_ref (τ_ref/τ_a)^m, with
/// τ_a = Δτ/2 the half range of a rainflow cycle; the mean stress is ignored (the paper's
/// eq. 57-58 use the range histogram only).
///
/// The paper's curve (its Fig. 12, from Lee & Palazzolo, ref. \[5\], based on torsional fatigue
/// data) is not given numerically, so the default [`SnCurve::AISI_52100_SHEAR`] is a documented
/// stand-in; every field is a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnCurve {
    /// τ_ref: shear stress amplitude at which the life is `reference_cycles`.
    pub reference_shear_pa: f64,
    /// N_ref: cycles to failure at `reference_shear_pa`.
    pub reference_cycles: f64,
    /// m: the life–stress exponent.
    pub exponent: f64,
}

impl SnCurve {
    /// AISI 52100, through-hardened, in shear: τ_ref = 404.1 MPa at N_ref = 10⁶ cycles, m = 10.
    ///
    /// - m = 10: the middle of rolling-contact practice, 9 (industry: load–life exponent 3 on
    ///   Q ∝ σ³) to about 12 (tests on 52100, Parker & Zaretsky below).
    /// - The reference point follows the paper's statement that its curve rests on torsional
    ///   fatigue data: Shigley's estimate of the endurance limit of steels above 1400 MPa
    ///   ultimate strength, S'e = 700 MPa at 10⁶ cycles (hardened 52100 has ≈ 2000+ MPa), turned
    ///   into shear by von Mises, 700/√3 = 404.1 MPa (Budynas & Nisbett, *Shigley's Mechanical
    ///   Engineering Design*, §6-7 and §6-14). This is an estimate, not test data on 52100, and
    ///   conservative for rolling contact (no credit for its compressive hydrostatic stress).
    ///   A check against the paper's remark that contact pressures below 600 MPa lie far below
    ///   its failure line: τ₀ ≤ 0.25·600 = 150 MPa gives N ≥ 10⁶·(404/150)¹⁰ ≈ 2·10¹⁰ cycles.
    /// - How conservative: rolling-contact tests on 52100 balls at Hertz pressures of 4.5–6 GPa
    ///   (Parker & Zaretsky, NASA TN D-6745, 1972, the source of the exponent 12) run millions
    ///   of stress cycles, where this curve (τ₀ ≈ 1.0–1.5 GPa) gives 10⁰–10². Absolute drops to
    ///   failure are therefore pessimistic by orders of magnitude; ratios of lives between two
    ///   designs (the paper's use: supports, clearances) depend on m only, not on the reference
    ///   point. There is no endurance limit (ISO 281:2007 has one at a Hertz pressure of
    ///   1500 MPa, von Mises 900 MPa; contested by Zaretsky): every cycle adds damage.
    pub const AISI_52100_SHEAR: SnCurve = SnCurve {
        reference_shear_pa: 4.041e8,
        reference_cycles: 1.0e6,
        exponent: 10.0,
    };

    /// Checks that every field is finite and positive.
    pub fn validate(&self) -> Result<(), FatigueError> {
        check_positive("sn.reference_shear_pa", self.reference_shear_pa)?;
        check_positive("sn.reference_cycles", self.reference_cycles)?;
        check_positive("sn.exponent", self.exponent)
    }

    /// Cycles to failure N(τ_a) at a shear amplitude; infinite for τ_a ≤ 0.
    pub fn cycles_to_failure(&self, shear_amplitude_pa: f64) -> f64 {
        if shear_amplitude_pa.is_nan() || shear_amplitude_pa <= 0.0 {
            return f64::INFINITY;
        }
        self.reference_cycles * (self.reference_shear_pa / shear_amplitude_pa).powf(self.exponent)
    }

    /// Miner damage count/N(Δτ/2) of `count` cycles (0.5 for a half cycle) of shear range
    /// `range_pa`, computed as count·(τ_a/τ_ref)^m/N_ref so that small ranges underflow to 0
    /// instead of dividing by infinity.
    pub fn damage(&self, range_pa: f64, count: f64) -> f64 {
        let amplitude = 0.5 * range_pa;
        if amplitude.is_nan() || amplitude <= 0.0 {
            return 0.0;
        }
        count * (amplitude / self.reference_shear_pa).powf(self.exponent) / self.reference_cycles
    }

    /// Miner's sum (eq. 57) over rainflow cycles `(range, mean, count)` of shear in Pa.
    pub fn total_damage(&self, cycles: &[(f64, f64, f64)]) -> f64 {
        cycles
            .iter()
            .map(|&(range, _, count)| self.damage(range, count))
            .sum()
    }
}

impl Default for SnCurve {
    fn default() -> Self {
        Self::AISI_52100_SHEAR
    }
}

// ---------------------------------------------------------------------------------------------
// The segmented inner race (eq. 56-58)
// ---------------------------------------------------------------------------------------------

/// The result of [`InnerRaceFatigue::finish`] for one recorded drop.
///
/// Serialized with serde: `drops_to_failure` is `f64::INFINITY` when nothing loaded the race,
/// which `serde_json` writes as `null`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FatigueSummary {
    /// Life in drops, 1/D of the weakest segment (eq. 58); infinite if no segment was damaged.
    pub drops_to_failure: f64,
    /// Miner damage D of the weakest segment for one drop (eq. 57).
    pub damage_per_drop: f64,
    /// Index i of the weakest segment (centre at θ_i = 2πi/n on the race); `None` (null) if
    /// no segment was damaged.
    pub weakest_segment: Option<usize>,
    /// The weakest segment's rainflow histogram of the fatigue shear range
    /// ([`ContactStress::fatigue_shear_range_pa`]): `(range_pa, count)` by increasing range,
    /// equal ranges merged; empty if no segment was damaged or the count was compacted
    /// ([`InnerRaceFatigue::compact`]).
    pub weakest_cycles: Vec<(f64, f64)>,
}

/// The inner race cut into `n` segments, each with its own reversal-filtered shear history
/// (paper eq. 56): feed it every logged sample of a drop with [`record`](Self::record), then
/// [`finish`](Self::finish).
///
/// A segment only sees a ball while the ball is within ±π/n of its centre, so samples must be
/// close enough for every pass to be caught: the interval must stay below 2π/(n·|ω_IR − ω_cage|)
/// (at n = 100 and the 50 kHz log of `configs/paper.toml`, relative speeds up to 3142 rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct InnerRaceFatigue {
    histories: Vec<ReversalFilter>,
    ball_count: usize,
    /// Δτ = c·Q^(1/3): a, b ∝ Q^(1/3) so σ_max ∝ Q^(1/3), and the axis ratio is load-free.
    shear_range_per_cbrt_load: f64,
    sn: SnCurve,
    /// This sample's shear range on each segment (scratch, reused).
    current_pa: Vec<f64>,
    /// Miner damage of each segment's cycles counted by [`compact`](Self::compact).
    compacted_damage: Vec<f64>,
    /// Whether [`compact`](Self::compact) has run since the last [`clear`](Self::clear).
    compacted: bool,
    /// Scratch of the count.
    stack: Vec<f64>,
}

impl InnerRaceFatigue {
    /// A race of `segments` segments (the paper's 100: [`DEFAULT_SEGMENTS`]) with `ball_count`
    /// balls, the inner contact's Hertz ellipse, the race and ball material (E, ν, same for
    /// both), the ball–race friction μ of eq. 55, and the S-N curve.
    pub fn new(
        segments: usize,
        ball_count: usize,
        ellipse: HertzEllipse,
        young_modulus_pa: f64,
        poisson_ratio: f64,
        ball_race_friction: f64,
        sn: SnCurve,
    ) -> Result<Self, FatigueError> {
        if segments == 0 {
            return Err(FatigueError::InvalidParameter {
                name: "segments",
                requirement: "at least 1",
                value: 0.0,
            });
        }
        if ball_count == 0 {
            return Err(FatigueError::InvalidParameter {
                name: "ball_count",
                requirement: "at least 1",
                value: 0.0,
            });
        }
        check_positive("young_modulus_pa", young_modulus_pa)?;
        check_positive("curvature_sum_1_m", ellipse.curvature_sum_1_m)?;
        check_positive("ellipticity", ellipse.ellipticity)?;
        if !(poisson_ratio > -1.0 && poisson_ratio < 0.5) {
            return Err(FatigueError::InvalidParameter {
                name: "poisson_ratio",
                requirement: "in (-1, 0.5)",
                value: poisson_ratio,
            });
        }
        if !(ball_race_friction >= 0.0 && ball_race_friction.is_finite()) {
            return Err(FatigueError::InvalidParameter {
                name: "ball_race_friction",
                requirement: "finite and >= 0",
                value: ball_race_friction,
            });
        }
        sn.validate()?;
        let unit = ContactStress::new(
            &ellipse,
            1.0,
            young_modulus_pa,
            poisson_ratio,
            ball_race_friction,
        );
        Ok(Self {
            histories: vec![ReversalFilter::new(); segments],
            ball_count,
            shear_range_per_cbrt_load: unit.fatigue_shear_range_pa(),
            sn,
            current_pa: vec![0.0; segments],
            compacted_damage: vec![0.0; segments],
            compacted: false,
            stack: Vec::new(),
        })
    }

    /// The number of segments n.
    pub fn segment_count(&self) -> usize {
        self.histories.len()
    }

    /// The S-N curve in use.
    pub fn sn_curve(&self) -> SnCurve {
        self.sn
    }

    /// The fatigue shear range Δτ (Pa) of one pass under inner-race load `load_n`
    /// ([`ContactStress::fatigue_shear_range_pa`]); 0 for a load that is not positive.
    pub fn shear_range_pa(&self, load_n: f64) -> f64 {
        if load_n > 0.0 {
            self.shear_range_per_cbrt_load * load_n.cbrt()
        } else {
            0.0
        }
    }

    /// The segment ball `ball` loads (eq. 56): the i with |wrap(θ_IR + θ_i − α_cage − α_j)| ≤ π/n,
    /// θ_i = 2πi/n, α_j = 2πj/z, found directly as i = round(n(α_cage + α_j − θ_IR)/2π) mod n.
    /// On the boundary between two segments (measure zero) eq. 56 loads both; here the
    /// rounding picks one.
    pub fn segment_of_ball(
        &self,
        inner_race_angle_rad: f64,
        cage_angle_rad: f64,
        ball: usize,
    ) -> usize {
        let n = self.histories.len();
        let relative = (cage_angle_rad - inner_race_angle_rad).rem_euclid(TAU)
            + TAU * (ball % self.ball_count) as f64 / self.ball_count as f64;
        let index = (relative * n as f64 / TAU).round().rem_euclid(n as f64);
        // `index` is an integer in [0, n]; the float-to-int cast saturates.
        (index as usize) % n
    }

    /// Records one logged sample: the inner race's and the cage's rotation angles and every
    /// ball's inner-race load (ball j at α_cage + 2πj/z, as `BallBearing::azimuth_rad`). Each
    /// segment gets a sample: the shear range of the ball over it, or 0 (eq. 56). Should two
    /// balls fall on one segment (only possible with z ≥ n), the larger load counts.
    pub fn record(
        &mut self,
        inner_race_angle_rad: f64,
        cage_angle_rad: f64,
        ball_inner_loads_n: &[f64],
    ) -> Result<(), FatigueError> {
        if ball_inner_loads_n.len() != self.ball_count {
            return Err(FatigueError::LoadCount {
                expected: self.ball_count,
                got: ball_inner_loads_n.len(),
            });
        }
        if !inner_race_angle_rad.is_finite() {
            return Err(FatigueError::NonFinite {
                name: "inner_race_angle_rad",
                value: inner_race_angle_rad,
            });
        }
        if !cage_angle_rad.is_finite() {
            return Err(FatigueError::NonFinite {
                name: "cage_angle_rad",
                value: cage_angle_rad,
            });
        }
        if let Some(&bad) = ball_inner_loads_n.iter().find(|q| !q.is_finite()) {
            return Err(FatigueError::NonFinite {
                name: "ball_inner_loads_n",
                value: bad,
            });
        }
        self.current_pa.fill(0.0);
        for (j, &load) in ball_inner_loads_n.iter().enumerate() {
            let shear = self.shear_range_pa(load);
            if shear > 0.0 {
                let i = self.segment_of_ball(inner_race_angle_rad, cage_angle_rad, j);
                if let Some(slot) = self.current_pa.get_mut(i) {
                    *slot = slot.max(shear);
                }
            }
        }
        for (history, &shear) in self.histories.iter_mut().zip(&self.current_pa) {
            history.push(shear);
        }
        Ok(())
    }

    /// Forgets the recorded drop, keeping the histories' allocations.
    pub fn clear(&mut self) {
        for h in &mut self.histories {
            h.clear();
        }
        self.compacted_damage.fill(0.0);
        self.compacted = false;
    }

    /// Counts the cycles each segment's history has closed into its damage and keeps only what
    /// later samples can still pair ([`ReversalFilter::compact`]): the damage stays exact and
    /// the memory bounded, for a count that runs as long as a real-time run. After it,
    /// [`finish`](Self::finish) reports no cycle histogram.
    pub fn compact(&mut self) {
        let sn = self.sn;
        for (history, damage) in self.histories.iter_mut().zip(&mut self.compacted_damage) {
            history.compact(&mut self.stack, |range, _, count| {
                *damage += sn.damage(range, count)
            });
        }
        self.compacted = true;
    }

    /// The reversal-filtered fatigue shear-range history of segment `i`, if it exists.
    pub fn segment_history(&self, i: usize) -> Option<&ReversalFilter> {
        self.histories.get(i)
    }

    /// Miner damage of segment `i` for the recorded drop (0 for an unknown segment).
    pub fn segment_damage(&self, i: usize) -> f64 {
        let mut stack = Vec::new();
        self.histories.get(i).map_or(0.0, |h| {
            self.compacted_damage[i] + self.history_damage(h, &mut stack)
        })
    }

    fn history_damage(&self, history: &ReversalFilter, stack: &mut Vec<f64>) -> f64 {
        let mut damage = 0.0;
        history.for_each_cycle(stack, |range, _, count| {
            damage += self.sn.damage(range, count)
        });
        damage
    }

    /// Rainflow and Miner on every segment: the weakest segment's damage per drop, the life in
    /// drops 1/D (eq. 58) and its cycle histogram. The first segment wins a tie.
    pub fn finish(&self) -> FatigueSummary {
        let mut stack = Vec::new();
        let mut worst: Option<(usize, f64)> = None;
        for (i, history) in self.histories.iter().enumerate() {
            let damage = self.compacted_damage[i] + self.history_damage(history, &mut stack);
            if damage > 0.0 && worst.is_none_or(|(_, d)| damage > d) {
                worst = Some((i, damage));
            }
        }
        let Some((segment, damage)) = worst else {
            return FatigueSummary {
                drops_to_failure: f64::INFINITY,
                damage_per_drop: 0.0,
                weakest_segment: None,
                weakest_cycles: Vec::new(),
            };
        };
        let mut cycles: Vec<(f64, f64)> = Vec::new();
        if let Some(history) = self.histories.get(segment).filter(|_| !self.compacted) {
            history.for_each_cycle(&mut stack, |range, _, count| cycles.push((range, count)));
        }
        cycles.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(cycles.len());
        for (range, count) in cycles {
            match merged.last_mut() {
                Some(last) if last.0 == range => last.1 += count,
                _ => merged.push((range, count)),
            }
        }
        FatigueSummary {
            drops_to_failure: 1.0 / damage,
            damage_per_drop: damage,
            weakest_segment: Some(segment),
            weakest_cycles: merged,
        }
    }
}
