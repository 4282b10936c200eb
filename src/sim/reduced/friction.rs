//! The Stribeck friction of the journal on its inner race (eq. 39-41), solved implicitly over
//! a substep.

use super::*;

/// Newton steps at most: a fixed bound on a substep's work. From the chord's start, to
/// [`TOLERANCE`], the paper's damper drop (`cargo bench --bench reduced`, whole drop) takes 2.3
/// evaluations of μ a solve on average, at most 3 in 98.5 % of solves and 13 at worst.
const MAX_ITERATIONS: usize = 16;

/// The solve stops when a Newton step is below this fraction of μ_s F_N (0.01 N at 20 kN): far
/// below what the substep's own error moves the force, and the work counted is that of the
/// force returned, so the energy balance does not depend on it. A tolerance of 1e-9 took 2.8
/// evaluations a solve.
const TOLERANCE: f64 = 1e-6;

/// Solves F = F_N μ(v₀ − c F) for the friction force (c = h/m_slip ≥ 0): F − F_N μ(v₀ − c F)
/// rises monotonically where μ' ≥ 0 and, for the paper's decay, wherever c F_N |μ'| < 1, so a
/// safeguarded Newton iteration in the bracket [−μ_s F_N, μ_s F_N] converges (a Newton step
/// onto the bracket's end is taken: the root can sit there).
pub(super) fn implicit_friction_n(
    law: &Stribeck,
    normal_n: f64,
    v0_m_s: f64,
    compliance_s_kg: f64,
) -> f64 {
    let bound = law.static_friction * normal_n;
    let (mut lo, mut hi) = (-bound, bound);
    // Start on the chord of μ from 0 to v₀, μ(v) ≈ v μ(v₀)/v₀: F = F_N s v₀/(1 + c F_N s). Near
    // stick it is the linearized solution; far from it, the explicit F_N μ(v₀).
    let explicit_n = normal_n * law.coefficient(v0_m_s);
    let chord = if v0_m_s != 0.0 {
        explicit_n / (1.0 + compliance_s_kg * explicit_n / v0_m_s)
    } else {
        0.0
    };
    let mut f = chord.clamp(lo, hi);
    let tolerance_n = TOLERANCE * bound.max(1e-12);
    for _ in 0..MAX_ITERATIONS {
        let v = v0_m_s - compliance_s_kg * f;
        let (mu, slope) = stribeck_with_slope(law, v);
        let residual = f - normal_n * mu;
        if residual > 0.0 {
            hi = f;
        } else {
            lo = f;
        }
        let slope = 1.0 + normal_n * compliance_s_kg * slope;
        let mut next = f - residual / slope;
        if !(next >= lo && next <= hi) || slope <= 0.0 {
            next = 0.5 * (lo + hi);
        }
        if (next - f).abs() <= tolerance_n || hi - lo <= tolerance_n {
            return next;
        }
        f = next;
    }
    f
}

/// μ(v) of eq. 39 and dμ/dv, sharing one arctangent.
fn stribeck_with_slope(law: &Stribeck, v: f64) -> (f64, f64) {
    let (mus, mud) = (law.static_friction, law.dynamic_friction);
    let (e, d) = (law.steepness_s_m, law.decay_s_m);
    let decay = 1.0 + d * v.abs();
    let shape = (mus - mud) / decay + mud;
    let shape_slope = -(mus - mud) * d * v.signum() / (decay * decay);
    let atan = (e * v).atan();
    let k = 2.0 / std::f64::consts::PI;
    (
        k * atan * shape,
        k * (e / (1.0 + e * e * v * v) * shape + atan * shape_slope),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared-arctangent form equals eq. 39, and its slope the central difference.
    #[test]
    fn stribeck_slope_matches_the_law() {
        let law = Stribeck {
            static_friction: 0.45,
            dynamic_friction: 0.35,
            steepness_s_m: 100.0,
            decay_s_m: 1.0,
        };
        for v in [-3.0, -0.02, -1e-4, 0.0, 3e-4, 0.01, 0.5, 40.0] {
            let (mu, slope) = stribeck_with_slope(&law, v);
            assert_eq!(mu.to_bits(), law.coefficient(v).to_bits(), "v = {v}");
            let h = 1e-7;
            let numeric = (law.coefficient(v + h) - law.coefficient(v - h)) / (2.0 * h);
            assert!(
                (slope - numeric).abs() <= 1e-5 * numeric.abs().max(1.0),
                "v = {v}"
            );
        }
    }

    /// The implicit friction force satisfies F = F_N μ(v₀ − cF) and stays within μ_s F_N.
    #[test]
    fn implicit_friction_solves_its_equation() {
        let law = Stribeck {
            static_friction: 0.45,
            dynamic_friction: 0.35,
            steepness_s_m: 100.0,
            decay_s_m: 1.0,
        };
        for (normal, v0, c) in [
            (2e4, 1e-3, 1e-6),
            (2e4, -0.3, 5e-6),
            (100.0, 80.0, 1e-4),
            (3e4, 0.0, 1e-5),
        ] {
            let f = implicit_friction_n(&law, normal, v0, c);
            let residual = f - normal * law.coefficient(v0 - c * f);
            assert!(
                residual.abs() <= 1e-6 * normal,
                "{normal} {v0} {c}: {residual}"
            );
            assert!(f.abs() <= law.static_friction * normal);
        }
    }
}
