//! Closed-form force coefficients of a plain damper land, the limits the FE film of a grooved
//! damper lies between (the paper's Fig. 4): Vance, *Rotordynamics of Turbomachinery*, and San
//! Andrés, *Squeeze Film Dampers* notes, for a centred circular orbit with a full film.

use std::f64::consts::PI;

use serde::Serialize;

use crate::config::{SfdConfig, SfdEndCondition};

/// Damping and added mass of a film.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClosedForm {
    /// Direct damping C.
    pub damping_n_s_m: f64,
    /// Direct added mass M.
    pub added_mass_kg: f64,
}

/// One land of `length_m` of the damper `cfg`: the finite-length formula for open ends,
/// C = 12πμR³L/c³·[1 − (2R/L) tanh(L/2R)] and M = πρR³L/c·[same], and for sealed ends the
/// long-damper one, without the bracket.
pub fn land(cfg: &SfdConfig, length_m: f64, sealed: bool) -> ClosedForm {
    let r = cfg.radius_m();
    let c = cfg.radial_clearance_m;
    let bracket = if sealed {
        1.0
    } else {
        1.0 - (2.0 * r / length_m) * (length_m / (2.0 * r)).tanh()
    };
    ClosedForm {
        damping_n_s_m: 12.0 * PI * cfg.viscosity_pa_s * r.powi(3) * length_m / c.powi(3) * bracket,
        added_mass_kg: PI * cfg.density_kg_m3 * r.powi(3) * length_m / c * bracket,
    }
}

/// The uniform damper over the whole length, as if it had no groove (the limit of a groove as
/// shallow as the lands), with its end condition.
pub fn uniform_damper(cfg: &SfdConfig) -> ClosedForm {
    land(
        cfg,
        cfg.length_m,
        cfg.end_condition == SfdEndCondition::Sealed,
    )
}

/// The two lands as isolated open-ended dampers (the limit of a groove deep enough to hold the
/// supply pressure).
pub fn lands_alone(cfg: &SfdConfig) -> ClosedForm {
    let one = land(cfg, cfg.land_length_m(), false);
    ClosedForm {
        damping_n_s_m: 2.0 * one.damping_n_s_m,
        added_mass_kg: 2.0 * one.added_mass_kg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The long-damper bracket tends to 1 − 2R/L·tanh(L/2R) → 1 as L/R grows, and the short
    /// limit of the finite formula is C → πμRL³/c³ (short-bearing theory: the bracket ≈
    /// (L/2R)²/3 for L ≪ R), checked at L/R = 0.02.
    #[test]
    fn the_finite_formula_meets_the_short_and_long_limits() {
        let mut cfg = crate::config::MachineConfig::paper()
            .expect("paper machine")
            .sfd
            .expect("[sfd]");
        let r = cfg.radius_m();
        let short = land(&cfg, 0.02 * r, false);
        let l = 0.02 * r;
        let short_bearing =
            PI * cfg.viscosity_pa_s * r * l.powi(3) / cfg.radial_clearance_m.powi(3);
        assert!((short.damping_n_s_m / short_bearing - 1.0).abs() < 1e-3);
        cfg.length_m = 1e4 * r;
        let long = land(&cfg, cfg.length_m, false);
        let sealed = land(&cfg, cfg.length_m, true);
        assert!((long.damping_n_s_m / sealed.damping_n_s_m - 1.0).abs() < 1e-3);
    }
}
