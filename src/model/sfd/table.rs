//! Real-time table of the full-film damper coefficients over the eccentricity ratio.
//!
//! A circumferentially uniform, non-rotating damper with a full film is, in the frame aligned
//! with the eccentricity (radial r along e, tangential t), linear in the squeeze velocity and
//! acceleration with coefficients that depend on ε = e/c alone, and diagonal there by the
//! film's symmetry about the eccentricity axis:
//!
//! F_r = F_s(ε) − C_rr(ε) v_r − M_rr(ε) a_r,  F_t = −C_tt(ε) v_t − M_tt(ε) a_t.
//!
//! The table samples C_rr, C_tt, M_rr, M_tt and F_s with the FE solver at uniformly spaced ε
//! (the outer race displaced along +x) and interpolates with a cubic (Catmull-Rom) Hermite
//! spline. The damping is tabulated as C·(1 − ε²)^1.5 and the added mass as M·(1 − ε²)^0.5,
//! which removes the short-damper singularity at ε → 1 (Vance; San Andrés' SFD notes:
//! C ∝ (1 − ε²)^−1.5) and leaves smooth functions to interpolate. Above the tabulated range the
//! scaled values are held at the last point, so the singular factor alone carries the growth.
//!
//! Feed holes (point supplies at fixed angles) break the circumferential uniformity the table
//! relies on; [`SfdTable::check`] then shows the error that costs. The table is built on its own
//! mesh (`[sfd.table.mesh]`, finer than the direct solver's: it is computed offline).

use serde::Serialize;

use super::{FilmCoefficients, FilmSolver, SfdError, SfdForce};
use crate::config::{SfdCavitation, SfdConfig};

/// Tabulated quantities at one ε: C_rr·s³, C_tt·s³, M_rr·s, M_tt·s, F_s with s = √(1 − ε²).
type Knot = [f64; 5];

/// The full-film coefficient table of one damper.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SfdTable {
    clearance_m: f64,
    step: f64,
    max_eccentricity_ratio: f64,
    knots: Vec<Knot>,
}

/// How far the table is from direct FE solves on random states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableCheck {
    /// Random states compared.
    pub samples: usize,
    /// Largest |F_table − F_FE| / |F_FE| of the squeeze (damping) force.
    pub max_damping_relative_error: f64,
    /// Largest |Λ_table a − Λ_FE a| / |Λ_FE a| of the inertia force.
    pub max_inertia_relative_error: f64,
    /// RMS of the damping-force relative errors.
    pub rms_damping_relative_error: f64,
}

impl SfdTable {
    /// Tabulates `points` ε values from 0 to `max_eccentricity_ratio` with full-film FE solves
    /// (the solver's cavitation setting is not used; its fluid-inertia switch is).
    pub fn build(
        solver: &mut FilmSolver,
        max_eccentricity_ratio: f64,
        points: usize,
    ) -> Result<Self, SfdError> {
        if !(max_eccentricity_ratio > 0.0 && max_eccentricity_ratio < 1.0) || points < 4 {
            return Err(SfdError::Config(crate::config::Invalid::new(
                "sfd.table",
                format!(
                    "need 0 < max_eccentricity_ratio < 1 and at least 4 points, got {max_eccentricity_ratio} and {points}"
                ),
            )));
        }
        let c = solver.clearance_m();
        let step = max_eccentricity_ratio / (points - 1) as f64;
        let mut knots = Vec::with_capacity(points);
        for k in 0..points {
            let eps = step * k as f64;
            let co = solver.coefficients([eps * c, 0.0])?;
            let s = (1.0 - eps * eps).sqrt();
            knots.push([
                co.damping_n_s_m[0][0] * s * s * s,
                co.damping_n_s_m[1][1] * s * s * s,
                co.added_mass_kg[0][0] * s,
                co.added_mass_kg[1][1] * s,
                co.static_force_n[0],
            ]);
        }
        Ok(Self {
            clearance_m: c,
            step,
            max_eccentricity_ratio,
            knots,
        })
    }

    /// Builds the table of a damper configuration on its `[sfd.table]` mesh and ε grid.
    /// Returns the table and the FE solver on that mesh (for [`check`](Self::check)).
    pub fn from_config(cfg: &SfdConfig) -> Result<(Self, FilmSolver), SfdError> {
        let mut table_cfg = cfg.clone();
        table_cfg.mesh = cfg.table.mesh.clone();
        table_cfg.cavitation = SfdCavitation::FullFilm;
        let mut solver = FilmSolver::new(&table_cfg)?;
        let table = Self::build(
            &mut solver,
            cfg.table.max_eccentricity_ratio,
            cfg.table.points,
        )?;
        Ok((table, solver))
    }

    /// Largest tabulated ε.
    pub fn max_eccentricity_ratio(&self) -> f64 {
        self.max_eccentricity_ratio
    }

    /// Cubic Hermite (Catmull-Rom) interpolation of the knots at ε (clamped to the range).
    fn interpolate(&self, eps: f64) -> Knot {
        let last = self.knots.len() - 1;
        let u = (eps / self.step).clamp(0.0, last as f64);
        // u ≥ 0, so the cast is its floor (`floor` is a libm call on baseline x86-64).
        let k = (u as usize).min(last - 1);
        let t = u - k as f64;
        let p1 = self.knots[k];
        let p2 = self.knots[k + 1];
        // Neighbours: mirror at ε = 0 (the coefficients are even in ε; the static force is
        // odd), linear extension at the top end.
        let p0 = if k == 0 {
            let mut mirror = self.knots[1];
            mirror[4] = -mirror[4];
            mirror
        } else {
            self.knots[k - 1]
        };
        let p3 = if k + 2 <= last {
            self.knots[k + 2]
        } else {
            std::array::from_fn(|q| 2.0 * p2[q] - p1[q])
        };
        // The Hermite basis, once for the five quantities.
        let t2 = t * t;
        let t3 = t2 * t;
        let (h00, h10, h01, h11) = (
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        );
        let mut out = [0.0; 5];
        for q in 0..5 {
            let m1 = 0.5 * (p2[q] - p0[q]);
            let m2 = 0.5 * (p3[q] - p1[q]);
            out[q] = h00 * p1[q] + h10 * m1 + h01 * p2[q] + h11 * m2;
        }
        out
    }

    /// The film's linear form F = F_s − C v − M a at an outer-race position, in the housing's x-y
    /// frame: C = R diag(C_rr, C_tt) Rᵀ, M = R diag(M_rr, M_tt) Rᵀ with R the rotation to the
    /// eccentricity direction. Allocation-free.
    pub fn coefficients(&self, position_m: [f64; 2]) -> Result<FilmCoefficients, SfdError> {
        let [x, y] = position_m;
        // Positions of micrometres to millimetres: far from where `hypot`'s rescaling matters.
        let e = (x * x + y * y).sqrt();
        let eps = e / self.clearance_m;
        if !eps.is_finite() {
            return Err(SfdError::NonFinite {
                what: "outer-race position",
            });
        }
        if eps >= 1.0 {
            return Err(SfdError::FilmCollapse {
                eccentricity_ratio: eps,
            });
        }
        let (cos, sin) = if e > 0.0 {
            let per_e = 1.0 / e;
            (x * per_e, y * per_e)
        } else {
            (1.0, 0.0)
        };
        let [gcr, gct, gmr, gmt, fs] = self.interpolate(eps);
        let inv_s = 1.0 / (1.0 - eps * eps).sqrt();
        let inv_s3 = inv_s * inv_s * inv_s;
        let rotate = |rr: f64, tt: f64| {
            let off = (rr - tt) * cos * sin;
            [
                [rr * cos * cos + tt * sin * sin, off],
                [off, rr * sin * sin + tt * cos * cos],
            ]
        };
        Ok(FilmCoefficients {
            damping_n_s_m: rotate(gcr * inv_s3, gct * inv_s3),
            added_mass_kg: rotate(gmr * inv_s, gmt * inv_s),
            static_force_n: [fs * cos, fs * sin],
        })
    }

    /// The force for an outer-race state in the housing's x-y frame, as the FE solver's
    /// [`FilmSolver::force`] returns it for a full film.
    pub fn force(
        &self,
        position_m: [f64; 2],
        velocity_m_s: [f64; 2],
    ) -> Result<SfdForce, SfdError> {
        if !(velocity_m_s[0].is_finite() && velocity_m_s[1].is_finite()) {
            return Err(SfdError::NonFinite {
                what: "outer-race velocity",
            });
        }
        let f = self.coefficients(position_m)?;
        let (c, m, v) = (f.damping_n_s_m, f.added_mass_kg, velocity_m_s);
        Ok(SfdForce {
            damping_force_n: [
                f.static_force_n[0] - (c[0][0] * v[0] + c[0][1] * v[1]),
                f.static_force_n[1] - (c[1][0] * v[0] + c[1][1] * v[1]),
            ],
            inertia_matrix_kg: [[-m[0][0], -m[0][1]], [-m[1][0], -m[1][1]]],
            cavitated_area_fraction: 0.0,
            solver_passes: 0,
        })
    }

    /// Compares the table with direct full-film FE solves at `samples` pseudo-random states
    /// (ε uniform over the tabulated range, any angle, random velocity and acceleration
    /// directions), deterministic for a given `seed`.
    pub fn check(
        &self,
        solver: &mut FilmSolver,
        samples: usize,
        seed: u64,
    ) -> Result<TableCheck, SfdError> {
        let mut rng = crate::rng::SplitMix64::new(seed);
        let c = self.clearance_m;
        let (mut max_d, mut max_i, mut sum_d2) = (0.0_f64, 0.0_f64, 0.0);
        for _ in 0..samples {
            let eps = self.max_eccentricity_ratio * rng.next_unit();
            let phi = std::f64::consts::TAU * rng.next_unit();
            let pos = [eps * c * phi.cos(), eps * c * phi.sin()];
            let dir_v = std::f64::consts::TAU * rng.next_unit();
            let dir_a = std::f64::consts::TAU * rng.next_unit();
            let vel = [dir_v.cos(), dir_v.sin()];
            let acc = [dir_a.cos(), dir_a.sin()];
            let fe = solver.coefficients(pos)?;
            let d = fe.damping_n_s_m;
            let m = fe.added_mass_kg;
            let fe_d = [
                fe.static_force_n[0] - d[0][0] * vel[0] - d[0][1] * vel[1],
                fe.static_force_n[1] - d[1][0] * vel[0] - d[1][1] * vel[1],
            ];
            let fe_i = [
                -m[0][0] * acc[0] - m[0][1] * acc[1],
                -m[1][0] * acc[0] - m[1][1] * acc[1],
            ];
            let tab = self.force(pos, vel)?;
            let tab_i = tab.inertia_force_n(acc);
            let rel = |a: [f64; 2], b: [f64; 2]| {
                let norm = b[0].hypot(b[1]);
                if norm > 0.0 {
                    (a[0] - b[0]).hypot(a[1] - b[1]) / norm
                } else {
                    (a[0] - b[0]).hypot(a[1] - b[1])
                }
            };
            let ed = rel(tab.damping_force_n, fe_d);
            let ei = rel(tab_i, fe_i);
            max_d = max_d.max(ed);
            max_i = max_i.max(ei);
            sum_d2 += ed * ed;
        }
        Ok(TableCheck {
            samples,
            max_damping_relative_error: max_d,
            max_inertia_relative_error: max_i,
            rms_damping_relative_error: if samples > 0 {
                (sum_d2 / samples as f64).sqrt()
            } else {
                0.0
            },
        })
    }
}
