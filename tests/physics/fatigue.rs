//! The inner-race fatigue model (paper section 7, eq. 52-58) against ASTM E1049-85, the
//! independent Python `rainflow` package, Harris & Kotzalas and Lundberg–Palmgren.

use crate::common;

use std::f64::consts::{PI, TAU};
use std::io::Write;
use std::process::{Command, Stdio};

use proptest::prelude::*;
use touchdown::model::contact::{HertzEllipse, ball_race_curvature};
use touchdown::model::fatigue::{
    ContactStress, DEFAULT_SEGMENTS, FatigueError, InnerRaceFatigue, ReversalFilter, SnCurve,
    auxiliary_parameter, miner_damage, orthogonal_shear_ratio, rainflow,
};
use touchdown::sim::trace::{DropPhase, PhasedFatigue};

const ASTM_SERIES: [f64; 9] = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];

/// Cycles merged by exactly equal range and sorted by range, as `rainflow.count_cycles` does.
fn histogram(cycles: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    let mut pairs: Vec<(f64, f64)> = cycles.iter().map(|&(r, _, c)| (r, c)).collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (r, c) in pairs {
        match out.last_mut() {
            Some(last) if last.0 == r => last.1 += c,
            _ => out.push((r, c)),
        }
    }
    out
}

/// Harris's 209 deep-groove bearing, inner contact (D = 12.7 mm, d_m = 65 mm, f = 0.52, α = 0).
fn harris_209_ellipse() -> HertzEllipse {
    let (sum, diff) = ball_race_curvature(0.0127, 0.065, 0.0, 0.52, true);
    HertzEllipse::new(sum, diff)
}

/// ASTM E1049-85 (2011) §5.4.4 and its Fig. 6 example, also the first case of the Python
/// `rainflow` package's tests: −2, 1, −3, 5, −1, 3, −4, 4, −2 → (range, count) (3, 0.5),
/// (4, 1.5), (6, 0.5), (8, 1.0), (9, 0.5); in closing order with means as `rainflow 3.2`'s
/// `extract_cycles`.
#[test]
fn astm_example() {
    let cycles = rainflow(&ASTM_SERIES);
    assert_eq!(
        histogram(&cycles),
        vec![(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]
    );
    assert_eq!(
        cycles,
        vec![
            (3.0, -0.5, 0.5),
            (4.0, -1.0, 0.5),
            (4.0, 1.0, 1.0),
            (8.0, 1.0, 0.5),
            (9.0, 0.5, 0.5),
            (8.0, 0.0, 0.5),
            (6.0, 1.0, 0.5),
        ]
    );
}

/// Miner's rule (paper eq. 57) on the ASTM example with N(S) = S^−3 (S the range):
/// D = 0.5·27 + 1.5·64 + 0.5·216 + 1·512 + 0.5·729 = 1094; the same through [`SnCurve`] in
/// amplitude S/2: N = N_ref (τ_ref/(S/2))^m with m = 3, τ_ref = 1, N_ref = 1/8.
#[test]
fn miner_sum_on_astm_example() {
    let cycles = rainflow(&ASTM_SERIES);
    let d = miner_damage(&cycles, |s| s.powi(-3));
    assert!((d - 1094.0).abs() < 1e-9, "{d}");
    let sn = SnCurve {
        reference_shear_pa: 1.0,
        reference_cycles: 0.125,
        exponent: 3.0,
    };
    assert!((sn.total_damage(&cycles) - 1094.0).abs() < 1e-9);
    assert!((miner_damage(&cycles, |s| sn.cycles_to_failure(s / 2.0)) - 1094.0).abs() < 1e-9);
}

/// ASTM E1049-85 / Python `rainflow` convention: series of length ≤ 2 give no cycles, nor does
/// a constant series.
#[test]
fn short_and_constant_series_give_no_cycles() {
    for s in [
        &[][..],
        &[1.0],
        &[1.0, 2.0],
        &[3.0, 3.0],
        &[3.0, 3.0, 3.0, 3.0],
    ] {
        assert!(rainflow(s).is_empty(), "{s:?}");
    }
    // The package's end-point rule: three samples are enough for one half cycle.
    assert_eq!(rainflow(&[1.0, 2.0, 2.0]), vec![(1.0, 1.5, 0.5)]);
}

/// ASTM E1049-85 §5.4.4 counts reversals only: repeating samples and inserting points that are
/// not reversals (on a rising or falling stretch) change nothing.
#[test]
fn repeats_and_non_reversals_change_nothing() {
    let reference = rainflow(&ASTM_SERIES);
    let mut padded = Vec::new();
    for (k, pair) in ASTM_SERIES.windows(2).enumerate() {
        for _ in 0..=(k % 3) {
            padded.push(pair[0]);
        }
        padded.push(pair[0] + 0.25 * (pair[1] - pair[0]));
        padded.push(pair[0] + 0.75 * (pair[1] - pair[0]));
    }
    padded.extend([-2.0, -2.0, -2.0]);
    assert_eq!(rainflow(&padded), reference);
}

/// An S-N power law (Basquin form) returns its reference point and scales as τ^−m;
/// zero stress does no damage.
#[test]
fn sn_curve_power_law() {
    let sn = SnCurve::default();
    assert_eq!(sn, SnCurve::AISI_52100_SHEAR);
    let n_ref = sn.cycles_to_failure(sn.reference_shear_pa);
    assert!((n_ref / sn.reference_cycles - 1.0).abs() < 1e-12);
    let n2 = sn.cycles_to_failure(2.0 * sn.reference_shear_pa);
    assert!((n_ref / n2 / 2f64.powf(sn.exponent) - 1.0).abs() < 1e-12);
    // Damage uses the amplitude: a range of 2τ_ref is one cycle at τ_ref.
    assert!(
        (sn.damage(2.0 * sn.reference_shear_pa, 1.0) * sn.reference_cycles - 1.0).abs() < 1e-12
    );
    assert_eq!(sn.damage(0.0, 1.0), 0.0);
    assert!(sn.cycles_to_failure(0.0).is_infinite());
    assert!(
        SnCurve {
            exponent: 0.0,
            ..sn
        }
        .validate()
        .is_err()
    );
}

/// Harris & Kotzalas §6: a = a*·[3Q/(2Σρ)·2(1−ν²)/E]^(1/3) is, for steel (E = 2.075e5 N/mm²,
/// ν = 0.3), a = 0.0236 a* (Q/Σρ)^(1/3) mm and b = 0.0236 b* (Q/Σρ)^(1/3) mm (Q in N, Σρ in
/// 1/mm), on Harris's 209 inner contact (Σρ = 0.20178 /mm, κ = 9.2849).
#[test]
fn hertz_semi_axes_harris_steel_form() {
    let ellipse = harris_209_ellipse();
    let sum_rho_1_mm = ellipse.curvature_sum_1_m / 1000.0;
    let kappa = ellipse.ellipticity;
    let a_star = (2.0 * kappa * kappa * ellipse.elliptic_e / PI).cbrt();
    let b_star = (2.0 * ellipse.elliptic_e / (PI * kappa)).cbrt();
    for q in [100.0, 1000.0, 4536.0, 20000.0] {
        let (a, b) = ellipse.semi_axes_m(q, 2.075e11, 0.3);
        let a_harris_mm = 0.0236 * a_star * (q / sum_rho_1_mm).cbrt();
        let b_harris_mm = 0.0236 * b_star * (q / sum_rho_1_mm).cbrt();
        // 0.0236 is Harris's rounding of 0.023608.
        assert!(
            (a * 1000.0 / a_harris_mm - 1.0).abs() < 5e-4,
            "a = {a} at {q} N"
        );
        assert!(
            (b * 1000.0 / b_harris_mm - 1.0).abs() < 5e-4,
            "b = {b} at {q} N"
        );
        assert!((a / b / kappa - 1.0).abs() < 1e-9);
    }
    assert_eq!(ellipse.semi_axes_m(0.0, 2.075e11, 0.3), (0.0, 0.0));
    // Peak pressure, eq. 53: σ_max = 3Q/(2πab).
    let s = ContactStress::new(&ellipse, 4536.0, 2.075e11, 0.3, 0.2);
    let expected = 3.0 * 4536.0 / (2.0 * PI * s.semi_major_m * s.semi_minor_m);
    assert!((s.max_pressure_pa / expected - 1.0).abs() < 1e-12);
    assert!((s.surface_shear_pa / s.max_pressure_pa - 0.2).abs() < 1e-12);
}

/// Lundberg–Palmgren orthogonal shear (paper eq. 52, 54 in the standard form
/// 2τ₀/σ_max = √(2t−1)/(t(t+1)), b/a = √((t²−1)(2t−1))): line contact (b/a → 0, t → 1) gives
/// τ₀/σ_max → 0.25; a circle (b/a = 1) t ≈ 1.2808, τ₀/σ_max ≈ 0.2139 (Harris & Kotzalas §6,
/// their figure of τ₀/σ_max against b/a); the ratio falls monotonically in between.
#[test]
fn orthogonal_shear_limits() {
    assert_eq!(auxiliary_parameter(0.0), 1.0);
    assert!((orthogonal_shear_ratio(0.0) - 0.25).abs() < 1e-15);
    assert!((orthogonal_shear_ratio(1e-6) - 0.25).abs() < 1e-6);
    let t = auxiliary_parameter(1.0);
    assert!(
        ((t * t - 1.0) * (2.0 * t - 1.0) - 1.0).abs() < 1e-12,
        "t = {t}"
    );
    assert!((t - 1.2808).abs() < 1e-4, "t = {t}");
    let r = orthogonal_shear_ratio(1.0);
    assert!((2.0 * r - (2.0 * t - 1.0).sqrt() / (t * (t + 1.0))).abs() < 1e-15);
    assert!((r - 0.2139).abs() < 1e-4, "τ₀/σ = {r}");
    let mut last = 0.25;
    for k in 1..=100 {
        let ratio = k as f64 / 100.0;
        let t = auxiliary_parameter(ratio);
        assert!(((t * t - 1.0) * (2.0 * t - 1.0)).sqrt() / ratio - 1.0 < 1e-12);
        let r = orthogonal_shear_ratio(ratio);
        assert!(r < last, "not decreasing at b/a = {ratio}");
        last = r;
    }
    // The fatigue shear range is 2τ₀ (fully reversed) unless friction exceeds it.
    let ellipse = harris_209_ellipse();
    let s = ContactStress::new(&ellipse, 1000.0, 2.08e11, 0.3, 0.2);
    assert_eq!(s.fatigue_shear_range_pa(), 2.0 * s.orthogonal_shear_pa);
    let s = ContactStress::new(&ellipse, 1000.0, 2.08e11, 0.3, 0.6);
    assert_eq!(s.fatigue_shear_range_pa(), s.surface_shear_pa);
}

fn race(segments: usize, balls: usize) -> InnerRaceFatigue {
    InnerRaceFatigue::new(
        segments,
        balls,
        harris_209_ellipse(),
        2.08e11,
        0.3,
        0.2,
        SnCurve::default(),
    )
    .expect("valid parameters")
}

/// Paper eq. 56: a ball over a segment's centre loads exactly that segment; when the inner race
/// turns by 2π/n relative to the cage the load moves to the neighbouring segment (i − 1 for a
/// forward turn of the race); within ±π/n it stays.
#[test]
fn segment_assignment_eq56() {
    let n = DEFAULT_SEGMENTS;
    let mut ir = race(n, 10);
    for j in 0..10 {
        assert_eq!(ir.segment_of_ball(0.0, 0.0, j), 10 * j);
        assert_eq!(ir.segment_of_ball(1.0, 1.0, j), 10 * j);
    }
    let step = TAU / n as f64;
    assert_eq!(ir.segment_of_ball(0.49 * step, 0.0, 0), 0);
    assert_eq!(ir.segment_of_ball(-0.49 * step, 0.0, 0), 0);
    assert_eq!(ir.segment_of_ball(step, 0.0, 0), n - 1);
    assert_eq!(ir.segment_of_ball(-step, 0.0, 0), 1);
    assert_eq!(ir.segment_of_ball(step, 0.0, 3), 29);
    assert_eq!(ir.segment_of_ball(0.0, 5.0 * step, 0), 5);

    let q = 2000.0;
    let mut loads = [0.0; 10];
    loads[0] = q;
    ir.record(0.0, 0.0, &loads).expect("record");
    ir.record(step, 0.0, &loads).expect("record");
    let tau = ir.shear_range_pa(q);
    assert!(tau > 0.0);
    let history = |i: usize| ir.segment_history(i).expect("segment").reversals().to_vec();
    assert_eq!(history(0), vec![tau, 0.0]);
    assert_eq!(history(n - 1), vec![0.0, tau]);
    for i in 1..n - 1 {
        assert_eq!(history(i), vec![0.0], "segment {i}");
    }
    assert!(matches!(
        ir.record(0.0, 0.0, &[1.0; 3]),
        Err(FatigueError::LoadCount {
            expected: 10,
            got: 3
        })
    ));
    assert!(matches!(
        ir.record(f64::NAN, 0.0, &loads),
        Err(FatigueError::NonFinite { .. })
    ));
}

/// A synthetic drop: the inner race turns relative to the cage with a constant load on some
/// balls, sampled three times per segment transit. Life scales with the S-N exponent: Δτ ∝ Q^(1/3)
/// (Hertz), so 8× the loads doubles every shear range and divides the life by 2^m, and 2× the
/// loads divides it by 2^(m/3) (paper eq. 57-58 with N = N_ref(τ_ref/τ)^m).
#[test]
fn life_scales_with_the_sn_exponent() {
    let run = |scale: f64| {
        let mut ir = race(DEFAULT_SEGMENTS, 10);
        let step = TAU / (3.0 * DEFAULT_SEGMENTS as f64);
        let mut loads = [0.0; 10];
        for k in 0..3000 {
            let t = k as f64;
            loads[0] = scale * 3000.0;
            loads[1] = scale * 1500.0;
            loads[9] = scale * (1000.0 + 500.0 * (0.01 * t).sin());
            ir.record(1.37 * step * t, 0.37 * step * t, &loads)
                .expect("record");
        }
        ir.finish()
    };
    let base = run(1.0);
    let m = SnCurve::default().exponent;
    assert!(base.drops_to_failure.is_finite() && base.damage_per_drop > 0.0);
    assert!((base.drops_to_failure * base.damage_per_drop - 1.0).abs() < 1e-12);
    let sn = SnCurve::default();
    let from_histogram: f64 = base
        .weakest_cycles
        .iter()
        .map(|&(r, c)| sn.damage(r, c))
        .sum();
    assert!((from_histogram / base.damage_per_drop - 1.0).abs() < 1e-9);
    let double_shear = run(8.0);
    let ratio = base.drops_to_failure / double_shear.drops_to_failure;
    assert!((ratio / 2f64.powf(m) - 1.0).abs() < 1e-9, "ratio {ratio}");
    let double_load = run(2.0);
    let ratio = base.drops_to_failure / double_load.drops_to_failure;
    assert!(
        (ratio / 2f64.powf(m / 3.0) - 1.0).abs() < 1e-9,
        "ratio {ratio}"
    );
    assert_eq!(base.weakest_segment, double_shear.weakest_segment);
}

/// No load, no damage: the life is infinite and serializes (serde_json) as null.
#[test]
fn unloaded_race_lives_forever() {
    let mut ir = race(DEFAULT_SEGMENTS, 10);
    for k in 0..100 {
        ir.record(0.01 * k as f64, 0.004 * k as f64, &[0.0; 10])
            .expect("record");
    }
    let summary = ir.finish();
    assert!(summary.drops_to_failure.is_infinite());
    assert_eq!(summary.weakest_segment, None);
    let json = serde_json::to_value(&summary).expect("serializes");
    assert!(json["drops_to_failure"].is_null());
    assert!(json["weakest_segment"].is_null());
    assert_eq!(json["damage_per_drop"], 0.0);
}

/// Invalid parameters are errors, not panics.
#[test]
fn invalid_parameters_are_rejected() {
    let e = harris_209_ellipse();
    let sn = SnCurve::default();
    assert!(InnerRaceFatigue::new(0, 10, e, 2.08e11, 0.3, 0.2, sn).is_err());
    assert!(InnerRaceFatigue::new(100, 0, e, 2.08e11, 0.3, 0.2, sn).is_err());
    assert!(InnerRaceFatigue::new(100, 10, e, -1.0, 0.3, 0.2, sn).is_err());
    assert!(InnerRaceFatigue::new(100, 10, e, 2.08e11, 0.6, 0.2, sn).is_err());
    assert!(InnerRaceFatigue::new(100, 10, e, 2.08e11, 0.3, -0.1, sn).is_err());
}

/// Random series: integers on a small grid (repeats, ties X = Y), continuous values, or both.
fn series_strategy() -> impl Strategy<Value = Vec<f64>> {
    let grid = (-3i32..=3).prop_map(f64::from);
    let continuous = -1.0e3..1.0e3f64;
    let mixed = prop_oneof![(-3i32..=3).prop_map(f64::from), -1.0e3..1.0e3f64];
    prop_oneof![
        prop::collection::vec(grid, 3..60),
        prop::collection::vec(continuous, 3..60),
        prop::collection::vec(mixed, 3..60),
    ]
}

/// Runs `scripts/rainflow_oracle.py` (Python `rainflow` 3.x) on a batch of series.
fn oracle(batch: &[Vec<f64>]) -> Vec<serde_json::Value> {
    let mut child = Command::new(common::oracle_python())
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scripts/rainflow_oracle.py"
        ))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python runs");
    let input = serde_json::to_vec(batch).expect("json");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(&input)
        .expect("write batch");
    let out = child.wait_with_output().expect("oracle finishes");
    assert!(
        out.status.success(),
        "rainflow oracle failed (run scripts/setup.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("oracle prints JSON")
}

fn as_rows(value: &serde_json::Value) -> Vec<Vec<f64>> {
    value
        .as_array()
        .expect("list")
        .iter()
        .map(|row| {
            row.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect::<Vec<f64>>()
        })
        // The package reports a constant series as a half cycle of range 0; this crate as none.
        .filter(|row| row[0] != 0.0)
        .collect()
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4, ..ProptestConfig::default() })]

    /// Against the independent Python `rainflow` package (ASTM E1049-85, `rainflow>=3.2,<4`):
    /// per series, the (range, count) histogram of `count_cycles` and the ordered
    /// (range, mean, count) list of `extract_cycles` agree within 1e-9; 200 series per oracle
    /// call.
    #[test]
    fn rainflow_matches_python_package(batch in prop::collection::vec(series_strategy(), 200)) {
        let expected = oracle(&batch);
        prop_assert_eq!(expected.len(), batch.len());
        for (series, want) in batch.iter().zip(&expected) {
            let cycles = rainflow(series);
            let hist: Vec<Vec<f64>> = histogram(&cycles).iter().map(|&(r, c)| vec![r, c]).collect();
            let want_hist = as_rows(&want["count_cycles"]);
            prop_assert!(
                hist.len() == want_hist.len() && hist.iter().zip(&want_hist).all(|(a, b)| close(a, b)),
                "count_cycles of {:?}: {:?} vs {:?}", series, hist, want_hist
            );
            let ordered: Vec<Vec<f64>> = cycles.iter().map(|&(r, m, c)| vec![r, m, c]).collect();
            let want_ordered = as_rows(&want["extract_cycles"]);
            prop_assert!(
                ordered.len() == want_ordered.len()
                    && ordered.iter().zip(&want_ordered).all(|(a, b)| close(a, b)),
                "extract_cycles of {:?}: {:?} vs {:?}", series, ordered, want_ordered
            );
        }
    }
}

proptest! {
    /// The incremental ReversalFilter keeps alternating reversals only, and its cycles equal
    /// rainflow on the full series (ASTM E1049-85 §5.4.4 counts reversals only).
    #[test]
    fn reversal_filter_equals_full_rainflow(series in series_strategy()) {
        let mut filter = ReversalFilter::new();
        for &x in &series {
            filter.push(x);
        }
        prop_assert_eq!(filter.sample_count(), series.len());
        prop_assert_eq!(filter.cycles(), rainflow(&series));
        let r = filter.reversals();
        for w in r.windows(3) {
            prop_assert!((w[1] - w[0]) * (w[2] - w[1]) < 0.0, "not alternating: {:?}", r);
        }
        for w in r.windows(2) {
            prop_assert!(w[0] != w[1]);
        }
    }

    /// Compacting the history at any points (the real-time count does it every 100 ms) loses
    /// and repeats nothing: the cycles it reports plus those of the rest are the full series'
    /// rainflow cycles, in order.
    #[test]
    fn compacting_changes_no_cycle(
        series in series_strategy(),
        every in 1usize..12,
    ) {
        let mut filter = ReversalFilter::new();
        let mut stack = Vec::new();
        let mut cycles = Vec::new();
        for (k, &x) in series.iter().enumerate() {
            filter.push(x);
            if k % every == every - 1 {
                filter.compact(&mut stack, |r, m, c| cycles.push((r, m, c)));
            }
        }
        cycles.extend(filter.cycles());
        prop_assert_eq!(cycles, rainflow(&series));
    }

    /// Paper eq. 56 literally: the segment chosen for a ball satisfies
    /// |wrap(θ_IR + θ_i − α_cage − α_j)| ≤ π/n.
    #[test]
    fn segment_choice_satisfies_eq56(
        theta in -1.0e3..1.0e3f64,
        cage in -1.0e3..1.0e3f64,
        ball in 0usize..10,
    ) {
        let n = DEFAULT_SEGMENTS;
        let ir = race(n, 10);
        let i = ir.segment_of_ball(theta, cage, ball);
        prop_assert!(i < n);
        let d = theta + TAU * i as f64 / n as f64 - cage - TAU * ball as f64 / 10.0;
        let wrapped = (d + PI).rem_euclid(TAU) - PI;
        prop_assert!(wrapped.abs() <= PI / n as f64 + 1e-9, "{}", wrapped);
    }
}

/// Issue 20, 4: the race's count split by the drop's phase ([`PhasedFatigue`]). A pass of one
/// ball over a segment is one cycle of Δτ(Q) (eq. 55-56), so each phase's passes damage the
/// life-setting segment as Miner's rule gives for that phase's load alone (eq. 57): turns ×
/// (Δτ/2 / τ_ref)^m / N_ref, but for the half cycle at each end of a phase's own history; and
/// the phases add up to the whole count but for the cycles that straddle a boundary.
#[test]
fn damage_split_by_phase_is_each_phases_miner_sum() {
    let segments = 20;
    let counter = race(segments, 1);
    let mut split = PhasedFatigue::new(&counter);
    let phases = [
        (DropPhase::Impact, 3_000.0, 3),
        (DropPhase::SpinUp, 8_000.0, 40),
        (DropPhase::Sustained, 1_500.0, 60),
    ];
    // The inner race turns back one segment a sample: the ball moves on one segment each time
    // and loads every segment once per turn.
    let mut inner_rad = 0.0;
    for (phase, load_n, turns) in phases {
        for _ in 0..turns * segments {
            split
                .record(phase, inner_rad, 0.0, &[load_n])
                .expect("finite");
            inner_rad -= TAU / segments as f64;
        }
    }
    let (whole, by_phase) = split.finish();
    assert!(whole.weakest_segment.is_some());
    let sn = counter.sn_curve();
    let pass = |load_n: f64| sn.damage(counter.shear_range_pa(load_n), 1.0);
    for ((phase, load_n, turns), damage) in phases.iter().zip(by_phase) {
        let expected = *turns as f64 * pass(*load_n);
        assert!(
            (damage - expected).abs() <= 0.5 * pass(*load_n) + 1e-12 * expected,
            "{phase:?}: {damage:e} against {expected:e}"
        );
    }
    let sum: f64 = by_phase.iter().sum();
    assert!(
        (whole.damage_per_drop - sum).abs() <= pass(8_000.0),
        "{sum:e} against the whole {:e}",
        whole.damage_per_drop
    );
    // The spin-up's load does nearly all of it: (8000/3000)^(10/3) = 26 a pass over the impact's.
    assert!(by_phase[1] / whole.damage_per_drop > 0.97, "{by_phase:?}");
}
