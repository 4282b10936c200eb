//! Contact laws: Hertzian point contact of ball and race, Hertzian line contact of rotor and
//! inner race, the damping term, and the Stribeck friction law (paper, eq. 23-24 and 36-39).

use std::f64::consts::PI;

/// Harris's steel point-contact constant 2.15e5 N/mm^1.5 holds for E = 2.075e5 N/mm², ν = 0.3
/// (Harris & Kotzalas, *Rolling Bearing Analysis*, §6). Other materials scale with E/(1−ν²).
const HARRIS_STEEL_POINT_N_MM15: f64 = 2.15e5;
const HARRIS_STEEL_REDUCED_MODULUS_N_MM2: f64 = 2.075e5 / (1.0 - 0.3 * 0.3);
/// Palmgren's steel line contact δ = 3.84e-5 Q^0.9 / l^0.8 (δ in mm, Q in N, l in mm)
/// (Harris & Kotzalas §6, after Palmgren).
const PALMGREN_LINE_MM: f64 = 3.84e-5;

/// Exponent of the rotor–inner-race line contact, Q = K δ^(10/9) (eq. 36; Palmgren's δ ∝ Q^0.9).
pub const LINE_EXPONENT: f64 = 10.0 / 9.0;

/// Complete elliptic integrals K(m) and E(m) of parameter m = e² by the arithmetic-geometric
/// mean (Abramowitz & Stegun 17.6).
pub fn elliptic_ke(m: f64) -> (f64, f64) {
    let (mut a, mut b) = (1.0, (1.0 - m).sqrt());
    let mut c = m.sqrt();
    let mut sum = 0.5 * c * c;
    let mut power = 0.5;
    for _ in 0..40 {
        if c.abs() < 1e-16 {
            break;
        }
        let an = 0.5 * (a + b);
        c = 0.5 * (a - b);
        b = (a * b).sqrt();
        a = an;
        power *= 2.0;
        sum += power * c * c;
    }
    let k = PI / (2.0 * a);
    (k, k * (1.0 - sum))
}

/// The Hertz point-contact ellipse of a body pair with curvature sum Σρ and curvature difference
/// F(ρ) (Harris & Kotzalas §6): ellipticity κ = a/b, the integrals, and the dimensionless
/// deflection δ*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzEllipse {
    /// Curvature sum Σρ.
    pub curvature_sum_1_m: f64,
    /// Curvature difference F(ρ).
    pub curvature_difference: f64,
    /// κ = a/b.
    pub ellipticity: f64,
    /// K(e), e² = 1 − 1/κ².
    pub elliptic_k: f64,
    /// E(e).
    pub elliptic_e: f64,
    /// δ* = (2K/π)(π/(2κ²E))^(1/3).
    pub dimensionless_deflection: f64,
}

impl HertzEllipse {
    /// Solves F(ρ) = [(κ²+1)E − 2K]/[(κ²−1)E] for κ by bisection.
    pub fn new(curvature_sum_1_m: f64, curvature_difference: f64) -> Self {
        let f_of = |kappa: f64| {
            let (k, e) = elliptic_ke(1.0 - 1.0 / (kappa * kappa));
            ((kappa * kappa + 1.0) * e - 2.0 * k) / ((kappa * kappa - 1.0) * e)
        };
        let target = curvature_difference.clamp(1e-9, 1.0 - 1e-12);
        let (mut lo, mut hi): (f64, f64) = (1.0 + 1e-12, 1e4);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if f_of(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi / lo - 1.0 < 1e-14 {
                break;
            }
        }
        let kappa = 0.5 * (lo + hi);
        let (k, e) = elliptic_ke(1.0 - 1.0 / (kappa * kappa));
        let delta_star = (2.0 * k / PI) * (PI / (2.0 * kappa * kappa * e)).cbrt();
        Self {
            curvature_sum_1_m,
            curvature_difference,
            ellipticity: kappa,
            elliptic_k: k,
            elliptic_e: e,
            dimensionless_deflection: delta_star,
        }
    }

    /// Load–deflection constant K_p in Q = K_p δ^1.5 (SI: N/m^1.5) for two bodies of the same
    /// material: K_p = 2.15e5 Σρ^−½ δ*^−3/2 N/mm^1.5 for steel (Harris), scaled by E/(1−ν²).
    pub fn stiffness_n_m15(&self, young_modulus_pa: f64, poisson_ratio: f64) -> f64 {
        let sum_rho_1_mm = self.curvature_sum_1_m / 1000.0;
        let k_n_mm15 = HARRIS_STEEL_POINT_N_MM15
            / sum_rho_1_mm.sqrt()
            / self.dimensionless_deflection.powf(1.5);
        let modulus_ratio = young_modulus_pa
            / 1e6
            / (1.0 - poisson_ratio * poisson_ratio)
            / HARRIS_STEEL_REDUCED_MODULUS_N_MM2;
        // N/mm^1.5 → N/m^1.5: × 1000^1.5.
        k_n_mm15 * 1000f64.powf(1.5) * modulus_ratio
    }

    /// Semi-major and semi-minor axes (a, b) in m of the contact ellipse under a normal load
    /// `load_n`, for two bodies of the same material (Harris & Kotzalas, *Rolling Bearing
    /// Analysis*, §6): a = a*·[3Q/(2Σρ) · 2(1−ν²)/E]^(1/3), b = b*·[…]^(1/3), with
    /// a* = (2κ²E(e)/π)^(1/3) and b* = (2E(e)/(πκ))^(1/3). For steel (E = 2.075e5 N/mm²,
    /// ν = 0.3) this is Harris's a = 0.0236 a* (Q/Σρ)^(1/3) mm (Q in N, Σρ in 1/mm). A load that
    /// is not positive gives (0, 0).
    pub fn semi_axes_m(
        &self,
        load_n: f64,
        young_modulus_pa: f64,
        poisson_ratio: f64,
    ) -> (f64, f64) {
        if load_n.is_nan() || load_n <= 0.0 {
            return (0.0, 0.0);
        }
        let kappa = self.ellipticity;
        let a_star = (2.0 * kappa * kappa * self.elliptic_e / PI).cbrt();
        let b_star = (2.0 * self.elliptic_e / (PI * kappa)).cbrt();
        let scale =
            (1.5 * load_n / self.curvature_sum_1_m * 2.0 * (1.0 - poisson_ratio * poisson_ratio)
                / young_modulus_pa)
                .cbrt();
        (a_star * scale, b_star * scale)
    }
}

/// Curvature sum and difference of a ball on its inner race (`inner = true`) or outer race
/// (Harris & Kotzalas §2): γ = D cos α / d_m; inner Σρ = (4 − 1/f + 2γ/(1−γ))/D,
/// F = (1/f + 2γ/(1−γ))/(DΣρ); outer Σρ = (4 − 1/f − 2γ/(1+γ))/D, F = (1/f − 2γ/(1+γ))/(DΣρ).
pub fn ball_race_curvature(
    ball_diameter_m: f64,
    pitch_diameter_m: f64,
    contact_angle_rad: f64,
    conformity: f64,
    inner: bool,
) -> (f64, f64) {
    let gamma = ball_diameter_m * contact_angle_rad.cos() / pitch_diameter_m;
    let race = if inner {
        2.0 * gamma / (1.0 - gamma)
    } else {
        -2.0 * gamma / (1.0 + gamma)
    };
    let sum = (4.0 - 1.0 / conformity + race) / ball_diameter_m;
    let diff = (1.0 / conformity + race) / (ball_diameter_m * sum);
    (sum, diff)
}

/// Two Hertz contacts in series (inner and outer): K_n = [K_i^(−2/3) + K_o^(−2/3)]^(−3/2).
pub fn series_point_stiffness(k_inner: f64, k_outer: f64) -> f64 {
    (k_inner.powf(-2.0 / 3.0) + k_outer.powf(-2.0 / 3.0)).powf(-1.5)
}

/// Line-contact constant K_l in Q = K_l δ^(10/9) (SI: N/m^(10/9)) for steel on steel over a
/// contact length `length_m` (Palmgren: δ = 3.84e-5 Q^0.9 / l^0.8 in mm and N; paper eq. 36),
/// scaled by E/(1−ν²) relative to steel.
pub fn line_contact_stiffness(length_m: f64, young_modulus_pa: f64, poisson_ratio: f64) -> f64 {
    let l_mm = length_m * 1000.0;
    let k_n_mm = (l_mm.powf(0.8) / PALMGREN_LINE_MM).powf(10.0 / 9.0);
    let modulus_ratio = young_modulus_pa
        / 1e6
        / (1.0 - poisson_ratio * poisson_ratio)
        / HARRIS_STEEL_REDUCED_MODULUS_N_MM2;
    k_n_mm * 1000f64.powf(10.0 / 9.0) * modulus_ratio
}

/// Hertzian force with the paper's damping term (eq. 23, 36): Q = K δ^n (1 + 3/2 β δ̇) for
/// δ > 0, never tensile.
pub fn hertz_force_n(
    stiffness: f64,
    exponent: f64,
    penetration_m: f64,
    penetration_rate_m_s: f64,
    damping_s_m: f64,
) -> f64 {
    if penetration_m <= 0.0 {
        return 0.0;
    }
    (stiffness * penetration_m.powf(exponent) * (1.0 + 1.5 * damping_s_m * penetration_rate_m_s))
        .max(0.0)
}

/// The Stribeck friction law of eq. 39: μ(v) = (2/π) arctan(ε_f v) [(μ_s − μ_d)/(1 + δ_f|v|) + μ_d].
/// Odd in v, zero at v = 0, bounded by μ_s, tending to μ_d at large |v|. The friction force on the
/// body whose slip velocity is v is −μ(v) F_N (eq. 40).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stribeck {
    /// Static coefficient μ_s.
    pub static_friction: f64,
    /// Dynamic coefficient μ_d.
    pub dynamic_friction: f64,
    /// Steepness ε_f of the arctan.
    pub steepness_s_m: f64,
    /// Decay rate δ_f from static to dynamic.
    pub decay_s_m: f64,
}

impl Stribeck {
    /// Signed friction coefficient at slip velocity v.
    pub fn coefficient(&self, slip_m_s: f64) -> f64 {
        (2.0 / PI)
            * (self.steepness_s_m * slip_m_s).atan()
            * ((self.static_friction - self.dynamic_friction)
                / (1.0 + self.decay_s_m * slip_m_s.abs())
                + self.dynamic_friction)
    }
}
