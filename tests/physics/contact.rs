//! Contact laws against Harris & Kotzalas, Palmgren and the paper's Stribeck law.

use touchdown::model::contact::{
    HertzEllipse, Stribeck, ball_race_curvature, elliptic_ke, hertz_force_n,
    line_contact_stiffness, series_point_stiffness,
};

/// Abramowitz & Stegun Table 17.1: K(0.5) = 1.8540746773, E(0.5) = 1.3506438810; K(0) = E(0) = π/2.
#[test]
fn complete_elliptic_integrals() {
    let (k, e) = elliptic_ke(0.0);
    assert!(
        (k - std::f64::consts::FRAC_PI_2).abs() < 1e-14
            && (e - std::f64::consts::FRAC_PI_2).abs() < 1e-14
    );
    let (k, e) = elliptic_ke(0.5);
    assert!((k - 1.854_074_677_3).abs() < 1e-9, "{k}");
    assert!((e - 1.350_643_881_0).abs() < 1e-9, "{e}");
}

/// Harris's 209 deep-groove bearing, inner contact (D = 12.7 mm, d_m = 65 mm, f = 0.52,
/// α = 0): Σρ = 0.20178 /mm, F(ρ) = 0.93996, κ = 9.2849, δ* = 0.6032, K_p = 1.0216e6 N/mm^1.5
/// (Harris & Kotzalas, Rolling Bearing Analysis, examples of ch. 6; exact elliptic integrals).
#[test]
fn harris_209_inner_contact() {
    let (sum, diff) = ball_race_curvature(0.0127, 0.065, 0.0, 0.52, true);
    assert!(
        (sum / 1000.0 - 0.20178).abs() < 5e-5,
        "Σρ = {} /mm",
        sum / 1000.0
    );
    assert!((diff - 0.93996).abs() < 5e-5, "F(ρ) = {diff}");
    let ellipse = HertzEllipse::new(sum, diff);
    assert!(
        (ellipse.ellipticity - 9.2849).abs() < 5e-3,
        "κ = {}",
        ellipse.ellipticity
    );
    assert!(
        (ellipse.dimensionless_deflection - 0.6032).abs() < 5e-4,
        "δ* = {}",
        ellipse.dimensionless_deflection
    );
    // Harris's constant is for E = 2.075e5 N/mm², ν = 0.3.
    let k_n_mm15 = ellipse.stiffness_n_m15(207.5e9, 0.3) / 1000f64.powf(1.5);
    assert!(
        (k_n_mm15 / 1.0216e6 - 1.0).abs() < 2e-3,
        "K_p = {k_n_mm15} N/mm^1.5"
    );
    // A stiffer material carries more load at the same deflection, in proportion to E/(1-ν²).
    let ratio = ellipse.stiffness_n_m15(2.0 * 207.5e9, 0.3) / ellipse.stiffness_n_m15(207.5e9, 0.3);
    assert!((ratio - 2.0).abs() < 1e-12);
}

/// Inner and outer contacts in series: the same load gives the sum of the two deflections.
#[test]
fn series_stiffness_adds_deflections() {
    let (ki, ko) = (1.0e10, 2.5e10);
    let kn = series_point_stiffness(ki, ko);
    let q: f64 = 3000.0;
    let d = (q / ki).powf(2.0 / 3.0) + (q / ko).powf(2.0 / 3.0);
    assert!((kn * d.powf(1.5) / q - 1.0).abs() < 1e-12);
}

/// Palmgren's line contact δ = 3.84e-5 Q^0.9 / l^0.8 (mm, N): the stiffness inverts it.
#[test]
fn line_contact_inverts_palmgren() {
    let k = line_contact_stiffness(0.022, 207.5e9, 0.3);
    for q in [10.0, 1000.0, 50_000.0] {
        let delta_mm = 3.84e-5 * f64::powf(q, 0.9) / f64::powf(22.0, 0.8);
        let got = hertz_force_n(k, 10.0 / 9.0, delta_mm / 1000.0, 0.0, 0.0);
        assert!((got / q - 1.0).abs() < 1e-9, "{q} N: {got}");
    }
}

/// Hertzian force with the damping term of eq. 23/36: zero without penetration, never tensile,
/// raised by a closing rate.
#[test]
fn hertz_force_damping_term() {
    assert_eq!(hertz_force_n(1e10, 1.5, -1e-6, 5.0, 0.2), 0.0);
    let still = hertz_force_n(1e10, 1.5, 1e-5, 0.0, 0.2);
    assert!((still - 1e10 * 1e-5f64.powf(1.5)).abs() < 1e-9);
    assert!((hertz_force_n(1e10, 1.5, 1e-5, 0.1, 0.2) / still - 1.03).abs() < 1e-12);
    assert_eq!(hertz_force_n(1e10, 1.5, 1e-5, -100.0, 0.2), 0.0);
}

/// The paper's eq. 39 with its Fig. 7 parameters (ε_f = 10000, δ_f = 1, μ_s = 0.2, μ_d = 0.15):
/// odd, zero at zero slip, bounded by μ_s, tending to μ_d.
#[test]
fn stribeck_law_limits() {
    let law = Stribeck {
        static_friction: 0.2,
        dynamic_friction: 0.15,
        steepness_s_m: 10_000.0,
        decay_s_m: 1.0,
    };
    assert_eq!(law.coefficient(0.0), 0.0);
    let mut peak: f64 = 0.0;
    for i in 1..20_000 {
        let v = 1e-6 * 1.001f64.powi(i);
        let m = law.coefficient(v);
        assert!((m + law.coefficient(-v)).abs() < 1e-15, "odd at {v}");
        assert!(m > 0.0 && m < 0.2, "{v}: {m}");
        peak = peak.max(m);
    }
    assert!(peak > 0.19, "approaches μ_s near zero slip: {peak}");
    assert!((law.coefficient(1e6) - 0.15).abs() < 1e-5);
}
