//! The real-time model's inner-race fatigue count (paper section 7, eq. 52-58): the per-ball
//! load table against the quasi-static ball it tabulates, the substeps against a finely
//! sampled count, and the symmetry and zero-load properties of the count.

use std::f64::consts::{PI, TAU};

use touchdown::config::MachineConfig;
use touchdown::model::ball_bearing::{Ball, BallBearing, Races};
use touchdown::model::fatigue::{InnerRaceFatigue, SnCurve};
use touchdown::sim::reduced_fatigue::{BearingLoad, FatigueSample, ReducedFatigue};

fn paper() -> MachineConfig {
    MachineConfig::paper().expect("paper machine")
}

fn bearing() -> BallBearing {
    BallBearing::from_config(paper().auxiliary_bearing.as_ref().expect("bearing"))
}

/// The table's load against the quasi-static ball itself, between its points and speeds.
#[test]
fn ball_load_table_matches_the_quasi_static_ball() {
    let b = bearing();
    let max_speed_rad_s = 2000.0;
    let table = b.ball_load_table(100e-6, 401, max_speed_rad_s, 17);
    let mut loaded = 0;
    for approach_um in [-7.3, 1.3, 4.1, 9.7, 18.35, 33.3, 61.1, 92.2] {
        for speed_rad_s in [0.0, 310.0, 1234.0, 2000.0] {
            let approach_m = approach_um * 1e-6;
            let races = Races {
                inner_xy_m: [approach_m, 0.0],
                cage_speed_rad_s: b.cage_ratio * speed_rad_s,
                ..Races::default()
            };
            let (_, contact) = b.equilibrium_ball(&races, 0, Ball::default());
            let direct_n = contact.inner_elastic_n.max(0.0);
            let tabled_n = table.inner_load_n(approach_m, speed_rad_s);
            // Linear interpolation over 0.5 µm and 125 rad/s: within 1% where balls carry the
            // drop (Q ∝ δ^1.5), within 3% where only their centrifugal wedging loads them
            // (Q ≈ ω^1.4, curved between rows at low speed).
            let tolerance_n = if direct_n > 200.0 {
                0.01 * direct_n
            } else {
                0.03 * direct_n + 0.5
            };
            assert!(
                (tabled_n - direct_n).abs() <= tolerance_n,
                "u = {approach_um} µm, ω = {speed_rad_s} rad/s: table {tabled_n} N, ball {direct_n} N"
            );
            loaded += usize::from(direct_n > 100.0);
        }
    }
    assert!(loaded >= 16, "only {loaded} cases carried load");
    // A ball the inner race moves away from carries nothing.
    assert_eq!(table.inner_load_n(-50e-6, 0.0), 0.0);
}

/// A synthetic touchdown: the inner race spinning up, its offset from the outer race turning
/// backward (a whirl) at a load that grows and falls, sampled every `dt_s` for `duration_s`.
fn synthetic_drop(counter: &mut ReducedFatigue, dt_s: f64, duration_s: f64, turn_rad: f64) {
    synthetic_drop_compacted(counter, dt_s, duration_s, turn_rad, None);
}

/// [`synthetic_drop`], compacting the count every `compact_every` samples.
fn synthetic_drop_compacted(
    counter: &mut ReducedFatigue,
    dt_s: f64,
    duration_s: f64,
    turn_rad: f64,
    compact_every: Option<u64>,
) {
    let cage_ratio = bearing().cage_ratio;
    let steps = (duration_s / dt_s).round() as u64;
    for k in 0..=steps {
        let t = k as f64 * dt_s;
        // ω_i = 600 + 8000 t rad/s, so θ_i = 600 t + 4000 t².
        let inner_speed_rad_s = 600.0 + 8000.0 * t;
        let inner_angle_rad = 600.0 * t + 4000.0 * t * t;
        let direction_rad = turn_rad - 40.0 * t;
        let magnitude_m = 25e-6 * (PI * t / duration_s).sin().max(0.0) + 2e-6;
        let at = BearingLoad {
            inner_angle_rad: (inner_angle_rad + turn_rad).rem_euclid(TAU),
            cage_angle_rad: (cage_ratio * inner_angle_rad + turn_rad).rem_euclid(TAU),
            inner_speed_rad_s,
            inner_offset_m: [
                magnitude_m * direction_rad.cos(),
                magnitude_m * direction_rad.sin(),
            ],
        };
        counter
            .push(&FatigueSample {
                time_s: t,
                bearings: [at, at],
            })
            .expect("finite sample");
        if compact_every.is_some_and(|n| k % n == 0) {
            counter.compact();
        }
    }
}

/// At the real-time step (100 µs, the balls turning up to 0.1 rad over the race per step, three
/// segments) the substeps catch every pass: the damage equals that of a count sampled every
/// microsecond, where no substep is needed (0.001 rad per sample, a thirtieth of a segment).
#[test]
fn substeps_reproduce_a_finely_sampled_count() {
    let config = paper();
    let mut coarse = ReducedFatigue::new(&config).expect("count");
    let mut fine = ReducedFatigue::new(&config).expect("count");
    synthetic_drop(&mut coarse, 1e-4, 0.05, 0.0);
    synthetic_drop(&mut fine, 1e-6, 0.05, 0.0);
    let (c, f) = (coarse.summaries(), fine.summaries());
    println!(
        "damage per drop: 10 kHz with substeps {:.4e}, 1 MHz {:.4e}; instants {} and {}",
        c[0].damage_per_drop,
        f[0].damage_per_drop,
        coarse.recorded(),
        fine.recorded()
    );
    assert!(f[0].damage_per_drop > 0.0);
    let ratio = c[0].damage_per_drop / f[0].damage_per_drop;
    // The substeps record each pass at most a quarter segment off the segment's centre, where
    // the load differs by under 1%: with damage ∝ Q^(m/3), m = 10, within 5%.
    assert!((ratio - 1.0).abs() < 0.05, "coarse/fine damage {ratio}");
    // Both bearings saw the same loads.
    assert_eq!(c[0], c[1]);
}

/// Compacting the count as it goes (the emulator does it every 100 ms of a touchdown) keeps
/// the damage.
#[test]
fn compacting_the_count_keeps_the_damage() {
    let config = paper();
    let mut whole = ReducedFatigue::new(&config).expect("count");
    synthetic_drop(&mut whole, 1e-4, 0.05, 0.0);
    let mut compacted = ReducedFatigue::new(&config).expect("count");
    synthetic_drop_compacted(&mut compacted, 1e-4, 0.05, 0.0, Some(37));
    let (a, b) = (
        whole.summaries()[0].clone(),
        compacted.summaries()[0].clone(),
    );
    assert!(a.damage_per_drop > 0.0);
    assert!(
        (a.damage_per_drop - b.damage_per_drop).abs() <= 1e-12 * a.damage_per_drop,
        "{} against {}",
        b.damage_per_drop,
        a.damage_per_drop
    );
    assert_eq!(a.weakest_segment, b.weakest_segment);
    assert!(b.weakest_cycles.is_empty() && !a.weakest_cycles.is_empty());
}

/// Turning the whole bearing (races, cage and the load's direction) by any angle moves the
/// load zone over the same race segments: the damage is unchanged.
#[test]
fn rotating_the_whole_bearing_changes_no_damage() {
    let config = paper();
    let mut reference = ReducedFatigue::new(&config).expect("count");
    synthetic_drop(&mut reference, 1e-4, 0.05, 0.0);
    let d0 = reference.summaries()[0].damage_per_drop;
    assert!(d0 > 0.0);
    for turn_rad in [0.3, 2.0, 4.7] {
        let mut turned = ReducedFatigue::new(&config).expect("count");
        synthetic_drop(&mut turned, 1e-4, 0.05, turn_rad);
        let d = turned.summaries()[0].damage_per_drop;
        assert!(
            (d - d0).abs() <= 1e-6 * d0,
            "turned by {turn_rad} rad: {d} against {d0}"
        );
    }
}

/// With no offset every ball carries the same load Q₀ (at speed the balls' centrifugal force
/// wedges them between the races, eq. 27), so each ball passing a segment is one full shear
/// cycle 0 → Δτ(Q₀) → 0 (eq. 56-57): the weakest segment's damage is its number of passes,
/// z (1 − c_r) ω T / 2π, times the damage of one such cycle. A reset forgets the drop before.
#[test]
fn a_uniform_load_damages_each_segment_once_per_ball_pass() {
    let config = paper();
    let ab = config.auxiliary_bearing.as_ref().expect("bearing");
    let b = bearing();
    let mut counter = ReducedFatigue::new(&config).expect("count");
    synthetic_drop(&mut counter, 1e-4, 0.02, 0.0);
    assert!(counter.summaries()[0].damage_per_drop > 0.0);
    counter.reset();
    assert_eq!(counter.summaries()[0].damage_per_drop, 0.0);

    let (speed_rad_s, duration_s, dt_s): (f64, f64, f64) = (1500.0, 0.14, 1e-4);
    for k in 0..=(duration_s / dt_s).round() as u64 {
        let t = k as f64 * dt_s;
        let at = BearingLoad {
            inner_angle_rad: (speed_rad_s * t).rem_euclid(TAU),
            cage_angle_rad: (b.cage_ratio * speed_rad_s * t).rem_euclid(TAU),
            inner_speed_rad_s: speed_rad_s,
            inner_offset_m: [0.0, 0.0],
        };
        counter
            .push(&FatigueSample {
                time_s: t,
                bearings: [at, at],
            })
            .expect("finite sample");
    }
    let races = Races {
        cage_speed_rad_s: b.cage_ratio * speed_rad_s,
        ..Races::default()
    };
    let load_n = b
        .equilibrium_ball(&races, 0, Ball::default())
        .1
        .inner_elastic_n;
    let race = InnerRaceFatigue::new(
        ab.fatigue_segments,
        b.ball_count,
        b.inner_ellipse,
        ab.bearing.young_modulus_pa,
        ab.bearing.poisson_ratio,
        ab.ball_race_friction,
        SnCurve::AISI_52100_SHEAR,
    )
    .expect("race");
    let per_pass = race.sn_curve().damage(race.shear_range_pa(load_n), 1.0);
    let passes = b.ball_count as f64 * (1.0 - b.cage_ratio) * speed_rad_s * duration_s / TAU;
    let damage = counter.summaries()[0].damage_per_drop;
    println!(
        "Q0 = {load_n:.1} N, {passes:.1} passes per segment: damage {damage:.4e}, \
         expected {:.4e}",
        passes * per_pass
    );
    assert!(passes > 150.0, "{passes}");
    // One pass either way at the ends, 1% in the tabled load (5% in damage ∝ Q^(m/3)).
    let (low, high) = ((passes - 1.0) * per_pass, (passes + 1.0) * per_pass);
    assert!(
        damage >= 0.95 * low && damage <= 1.05 * high,
        "damage {damage:.4e} outside [{low:.4e}, {high:.4e}]"
    );
}

/// A non-finite offset is refused with the quantity named.
#[test]
fn a_non_finite_load_is_refused() {
    let mut counter = ReducedFatigue::new(&paper()).expect("count");
    let at = BearingLoad {
        inner_offset_m: [f64::NAN, 0.0],
        ..BearingLoad::default()
    };
    let e = counter
        .push(&FatigueSample {
            time_s: 0.0,
            bearings: [at, at],
        })
        .expect_err("NaN load");
    assert!(e.to_string().contains("ball_inner_loads_n"), "{e}");
}
