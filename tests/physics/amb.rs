//! The magnetic bearing, its amplifier and bus, and the levitating loop.

use touchdown::config::AmbParams;
use touchdown::model::amb::{AxisInput, AxisState, Bus};

const MASS_KG: f64 = 40.0;
const G: f64 = 9.80665;

fn params() -> AmbParams {
    AmbParams {
        current_gain_n_a: 200.0,
        negative_stiffness_n_m: 1e6,
        coil_inductance_h: 0.01,
        coil_resistance_ohm: 1.0,
        current_bandwidth_hz: 2000.0,
        max_current_a: 20.0,
        kp_a_m: 15_000.0,
        kd_a_s_m: 45.0,
        ki_a_m_s: 0.0,
        bus_voltage_v: 150.0,
        bus_time_constant_s: 0.05,
        bus_undervoltage_v: 100.0,
    }
}

/// A point mass on one bearing axis: returns the position history at 10 kHz.
fn levitate(
    p: &AmbParams,
    x0_m: f64,
    external_n: f64,
    bias_a: f64,
    steps: usize,
    power_off_at: Option<usize>,
) -> (Vec<f64>, AxisState, Bus) {
    let dt = 1e-4;
    let (mut x, mut v) = (x0_m, 0.0);
    let mut state = AxisState::default();
    let mut bus = Bus::charged(p);
    let mut xs = Vec::with_capacity(steps);
    for k in 0..steps {
        if power_off_at == Some(k) {
            bus.powered = false;
        }
        bus.step(p, dt);
        let f = p.step_axis(
            &mut state,
            &AxisInput {
                position_m: x,
                velocity_m_s: v,
                amplifier_enabled: true,
            },
            &bus,
            bias_a,
            dt,
        );
        // Semi-implicit Euler for the mass (ω dt ≈ 0.02 here).
        v += (f + external_n) / MASS_KG * dt;
        x += v * dt;
        xs.push(x);
    }
    (xs, state, bus)
}

/// With the loop closed (no integrator), the bearing's static stiffness is k_i k_p − k_x
/// (Schweitzer & Maslen ch. 2): a constant 200 N load deflects the mass by
/// 200/(200·15000 − 1e6) = 0.1 mm, within 1%, once the 224 rad/s transient has died.
#[test]
fn closed_loop_static_stiffness() {
    let p = params();
    let (xs, _, _) = levitate(&p, 0.0, -200.0, 0.0, 20_000, None);
    let k_net = p.current_gain_n_a * p.kp_a_m - p.negative_stiffness_n_m;
    let expected = -200.0 / k_net;
    let last = *xs.last().unwrap();
    assert!(
        (last / expected - 1.0).abs() < 0.01,
        "{last} m vs {expected} m"
    );
}

/// Levitated from a 100 µm offset with the weight fed forward as bias current, the mass comes
/// to the centre; the linear loop's characteristic equation m s² + k_i k_d s + (k_i k_p − k_x)
/// has both roots in the left half-plane.
#[test]
fn levitation_is_stable_and_centres() {
    let p = params();
    let bias = MASS_KG * G / p.current_gain_n_a;
    let (xs, state, _) = levitate(&p, 100e-6, -MASS_KG * G, bias, 10_000, None);
    assert!(xs.last().unwrap().abs() < 1e-7, "{}", xs.last().unwrap());
    assert!((state.current_a - bias).abs() < 1e-3);
    let (a, b, c) = (
        MASS_KG,
        p.current_gain_n_a * p.kd_a_s_m,
        p.current_gain_n_a * p.kp_a_m - p.negative_stiffness_n_m,
    );
    assert!(
        b > 0.0 && c > 0.0 && a > 0.0,
        "Routh-Hurwitz for a quadratic"
    );
}

/// After power loss the bus discharges as V₀ e^(−t/τ); power-good drops at τ ln(V₀/V_uv).
#[test]
fn bus_discharge_and_power_good() {
    let p = params();
    let mut bus = Bus::charged(&p);
    bus.powered = false;
    let dt = 1e-4;
    let mut dropped_at = None;
    for k in 1..=2000 {
        bus.step(&p, dt);
        let t = k as f64 * dt;
        assert!((bus.voltage_v - 150.0 * (-t / 0.05f64).exp()).abs() < 1e-9);
        if dropped_at.is_none() && !bus.power_good(&p) {
            dropped_at = Some(t);
        }
    }
    let expected = 0.05 * (150.0f64 / 100.0).ln();
    assert!(
        (dropped_at.unwrap() - expected).abs() <= dt,
        "{dropped_at:?} vs {expected}"
    );
}

/// A disabled amplifier leaves the coil current to decay through L/R; an enabled one cannot
/// slew faster than V/L.
#[test]
fn coil_current_lag_and_slew() {
    let p = params();
    let bus = Bus::charged(&p);
    let mut s = AxisState {
        current_a: 10.0,
        ..AxisState::default()
    };
    let off = AxisInput {
        position_m: 0.0,
        velocity_m_s: 0.0,
        amplifier_enabled: false,
    };
    for _ in 0..100 {
        p.step_axis(&mut s, &off, &bus, 0.0, 1e-4);
    }
    assert!(
        (s.current_a - 10.0 * (-0.01f64 * 1.0 / 0.01).exp()).abs() < 1e-12,
        "{}",
        s.current_a
    );

    let mut s = AxisState::default();
    let on = AxisInput {
        position_m: -1e-3,
        velocity_m_s: 0.0,
        amplifier_enabled: true,
    };
    // Reference 15000 A/m × 1 mm = 15 A; V/L = 15000 A/s allows 1.5 A per 0.1 ms.
    p.step_axis(&mut s, &on, &bus, 0.0, 1e-4);
    assert!((s.current_a - 1.5).abs() < 1e-12, "{}", s.current_a);
}

/// Power lost while levitating: the bus falls, the amplifiers stop at undervoltage, the coil
/// current decays and the mass drops through the 0.3 mm gap.
#[test]
fn power_loss_drops_the_rotor() {
    let p = params();
    let bias = MASS_KG * G / p.current_gain_n_a;
    let (xs, state, bus) = levitate(&p, 0.0, -MASS_KG * G, bias, 2000, Some(0));
    assert!(!bus.power_good(&p));
    assert!(state.current_a < 0.2 * bias, "{}", state.current_a);
    let fell = xs
        .iter()
        .position(|&x| x < -0.3e-3)
        .expect("the mass reaches the auxiliary bearing");
    // Not before free fall would (7.8 ms): the bearing still pushes while the bus holds up.
    assert!(
        fell as f64 * 1e-4 > (2.0 * 0.3e-3 / G).sqrt(),
        "fell at step {fell}"
    );
}

/// The paper machine's `[amb]` constants levitate half the rotor's weight per bearing: started
/// 100 µm off centre with no bias current, the integrator takes the weight and the mass centres.
#[test]
fn paper_amb_constants_levitate() {
    let config = touchdown::config::MachineConfig::paper().unwrap();
    let p = config.amb.unwrap().params;
    let (xs, state, _) = levitate(&p, 100e-6, -MASS_KG * G, 0.0, 30_000, None);
    assert!(xs.last().unwrap().abs() < 1e-6, "{}", xs.last().unwrap());
    assert!((state.current_a * p.current_gain_n_a - MASS_KG * G).abs() < 0.01 * MASS_KG * G);
    assert!(
        xs.iter().all(|x| x.abs() < 0.3e-3),
        "stays clear of the 0.3 mm auxiliary gap"
    );
}

/// With the amplifier off, control and bias currents free-wheel through L/R together, so at a
/// fixed displacement the force b k_i i + b² k_x x falls as e^(−2tR/L) for the negative-stiffness
/// part (F ∝ (i_b ± i)², Schweitzer & Maslen ch. 2): no pull remains once the coils are empty.
#[test]
fn negative_stiffness_goes_with_the_bias() {
    let p = params();
    let bus = Bus::charged(&p);
    let mut s = AxisState::default();
    let off = AxisInput {
        position_m: 100e-6,
        velocity_m_s: 0.0,
        amplifier_enabled: false,
    };
    let f0 = p.force_n(0.0, off.position_m, 1.0);
    assert!((f0 - 100.0).abs() < 1e-9, "k_x x at full bias: {f0}");
    let dt = 1e-4;
    let mut f = 0.0;
    for _ in 0..200 {
        f = p.step_axis(&mut s, &off, &bus, 0.0, dt);
    }
    let t = 200.0 * dt;
    let expected = f0 * (-2.0 * t * p.coil_resistance_ohm / p.coil_inductance_h).exp();
    assert!((f - expected).abs() < 1e-9 * f0, "{f} vs {expected}");
    // Driving again restores the bias with the current loop's lag.
    let on = AxisInput {
        amplifier_enabled: true,
        ..off
    };
    for _ in 0..100 {
        p.step_axis(&mut s, &on, &bus, 0.0, dt);
    }
    assert!(s.bias_deficit < 1e-6, "{}", s.bias_deficit);
}

/// An outbox that keeps nothing.
struct Discard;

impl touchdown::emulator::Outbox for Discard {
    fn event(&mut self, _: touchdown::emulator::record::Event) {}
    fn thermal(&mut self, _: &touchdown::emulator::record::ThermalSample) {}
}

/// The unbalance response of a rotor on isotropic supports is a forward circular whirl at the
/// spin frequency (Friswell, Penny, Garvey and Lees, *Dynamics of Rotating Machines*, 2010, on
/// the response to unbalance): the levitated journals, held about the housing's centre by the
/// magnetic bearings, go round it once a turn, so their orbit turns (the log's `orbit_turns`)
/// keep pace with the spin's.
#[test]
fn a_levitated_unbalanced_rotor_whirls_forward_with_its_spin() {
    use touchdown::emulator::Emulator;
    let config = touchdown::config::MachineConfig::paper().expect("paper machine");
    let scenario = touchdown::scenario::Scenario::power_loss().expect("built-in scenario");
    let mut emulator = Emulator::new(&config, &scenario).expect("emulator");
    let steps_to = |t: f64| (t / emulator.step_s()).round() as u64;
    // From 0.05 s (past the levitation's start) to 0.15 s, before the power loss at 0.2 s.
    let (from, to) = (steps_to(0.05), steps_to(0.15));
    let mut at_from = None;
    for k in 1..=to {
        emulator.step(&mut Discard).expect("step");
        if k == from {
            at_from = Some(*emulator.sample());
        }
    }
    let (a, b) = (at_from.expect("sample at 0.05 s"), *emulator.sample());
    let spin_turns =
        0.5 * (a.spin_speed_rad_s + b.spin_speed_rad_s) * (b.sim_time_s - a.sim_time_s)
            / std::f64::consts::TAU;
    for bearing in 0..2 {
        let orbit_turns =
            (b.orbit_angle_rad[bearing] - a.orbit_angle_rad[bearing]) / std::f64::consts::TAU;
        assert!(
            (orbit_turns - spin_turns).abs() < 0.5,
            "bearing {bearing}: {orbit_turns:.2} orbit turns against {spin_turns:.2} spin turns"
        );
    }
    assert!(
        spin_turns > 30.0,
        "{spin_turns} turns in 0.1 s at 20,000 rpm"
    );
}
