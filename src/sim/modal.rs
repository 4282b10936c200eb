//! Damped natural frequencies, whirl directions, critical speeds and Campbell tables of a rotor on
//! linear supports, from the first-order form of eq. 42:
//! ż = A z, z = [q, q̇], A = [[0, I], [−M⁻¹K, −M⁻¹(C + ΩG)]].

use faer::Mat;
use nalgebra::DMatrix;
use serde::Serialize;

use crate::model::rotor::{Dof, LinearSupports, Rotor, dof};
use crate::model::{rad_s_to_rpm, rpm_to_rad_s};

/// Eigenvalues with a damped frequency below this are rigid-body or overdamped, not modes.
const MIN_FREQUENCY_RAD_S: f64 = 1e-2;
/// |whirl measure| below this is reported as planar (no preferred direction).
const PLANAR_WHIRL: f64 = 0.05;

/// Errors of the modal analysis.
#[derive(Debug, thiserror::Error)]
pub enum ModalError {
    /// M is not positive definite (a node with no mass, or bad input).
    #[error("the mass matrix is not positive definite: every node needs mass and inertia")]
    MassNotPositiveDefinite,
    /// The eigenvalue iteration did not converge.
    #[error("the eigenvalue solver did not converge at {speed_rpm} rpm")]
    NoConvergence {
        /// Spin speed of the failed solve.
        speed_rpm: f64,
    },
}

/// Direction of a mode's whirl relative to the spin (+z).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Whirl {
    /// Orbits turn with the spin.
    Forward,
    /// Orbits turn against the spin.
    Backward,
    /// Straight-line orbits, and every mode at standstill (where a degenerate pair's orbits
    /// are any combination of the two).
    Planar,
}

impl Whirl {
    /// Short label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Whirl::Forward => "forward",
            Whirl::Backward => "backward",
            Whirl::Planar => "planar",
        }
    }
}

/// One damped mode at a spin speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mode {
    /// Damped natural frequency ω_d = Im λ.
    pub damped_frequency_rad_s: f64,
    /// ω_d / 2π.
    pub frequency_hz: f64,
    /// Damping ratio ζ = −Re λ / |λ|.
    pub damping_ratio: f64,
    /// Mean whirl measure over the nodes, +1 circular forward, −1 circular backward.
    pub whirl_measure: f64,
    /// Forward, backward or planar by the sign of `whirl_measure`.
    pub whirl: Whirl,
}

/// A synchronous critical speed: a damped natural frequency equal to the spin speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalSpeed {
    /// Spin speed of the crossing.
    pub speed_rpm: f64,
    /// Whirl of the mode that crosses.
    pub whirl: Whirl,
}

/// The rotor on its supports, ready for eigenvalue solves at any spin speed.
pub struct ModalModel {
    minv_k: DMatrix<f64>,
    minv_c: DMatrix<f64>,
    minv_g: DMatrix<f64>,
    /// (x, y) DOF pairs whose orbits decide the whirl direction.
    orbit_dofs: Vec<(usize, usize)>,
}

impl ModalModel {
    /// Factor M once; each speed then needs one eigenvalue solve.
    pub fn new(rotor: &Rotor, supports: &LinearSupports) -> Result<Self, ModalError> {
        let orbit_dofs = (0..rotor.node_count())
            .map(|n| (dof(n, Dof::X), dof(n, Dof::Y)))
            .collect();
        Self::from_matrices(
            &rotor.mass,
            &(&rotor.stiffness + &supports.stiffness),
            &supports.damping,
            &rotor.gyroscopic,
            orbit_dofs,
        )
    }

    /// Any second-order system M q̈ + (C + ΩG) q̇ + K q = 0 (a reduced rotor, say), with the
    /// (x, y) DOF pairs whose orbits decide the whirl direction.
    pub fn from_matrices(
        mass: &DMatrix<f64>,
        stiffness: &DMatrix<f64>,
        damping: &DMatrix<f64>,
        gyroscopic: &DMatrix<f64>,
        orbit_dofs: Vec<(usize, usize)>,
    ) -> Result<Self, ModalError> {
        let chol = mass
            .clone()
            .cholesky()
            .ok_or(ModalError::MassNotPositiveDefinite)?;
        Ok(Self {
            minv_k: chol.solve(stiffness),
            minv_c: chol.solve(damping),
            minv_g: chol.solve(gyroscopic),
            orbit_dofs,
        })
    }

    /// All modes at a spin speed, ascending in damped frequency.
    pub fn modes(&self, speed_rad_s: f64) -> Result<Vec<Mode>, ModalError> {
        let n = self.minv_k.nrows();
        let a = Mat::<f64>::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => 0.0,
            (true, false) => f64::from(u8::from(j - n == i)),
            (false, true) => -self.minv_k[(i - n, j)],
            (false, false) => {
                -(self.minv_c[(i - n, j - n)] + speed_rad_s * self.minv_g[(i - n, j - n)])
            }
        });
        let evd = a.eigen().map_err(|_| ModalError::NoConvergence {
            speed_rpm: rad_s_to_rpm(speed_rad_s),
        })?;
        let (values, vectors) = (evd.S().column_vector(), evd.U());
        let mut modes: Vec<Mode> = (0..2 * n)
            .filter(|&k| values[k].im > MIN_FREQUENCY_RAD_S)
            .map(|k| {
                let lambda = values[k];
                let magnitude = lambda.re.hypot(lambda.im);
                // Whirl of a node: X = u_x, Y = u_y of e^{λt}; −2 Im(X̄ Y)/(|X|² + |Y|²) is +1 for a
                // circular orbit turning from x toward y (with the spin) and −1 against it.
                let (mut signed, mut total) = (0.0, 0.0);
                for &(xd, yd) in &self.orbit_dofs {
                    let x = vectors[(xd, k)];
                    let y = vectors[(yd, k)];
                    signed += -2.0 * (x.re * y.im - x.im * y.re);
                    total += x.re * x.re + x.im * x.im + y.re * y.re + y.im * y.im;
                }
                let whirl_measure = if total > 0.0 { signed / total } else { 0.0 };
                // At standstill nothing tells the two orbits of a degenerate pair apart: the
                // solver's choice of eigenvectors, not the rotor, would set their direction.
                let whirl = if speed_rad_s == 0.0 {
                    Whirl::Planar
                } else if whirl_measure > PLANAR_WHIRL {
                    Whirl::Forward
                } else if whirl_measure < -PLANAR_WHIRL {
                    Whirl::Backward
                } else {
                    Whirl::Planar
                };
                Mode {
                    damped_frequency_rad_s: lambda.im,
                    frequency_hz: lambda.im / (2.0 * std::f64::consts::PI),
                    damping_ratio: -lambda.re / magnitude,
                    whirl_measure,
                    whirl,
                }
            })
            .collect();
        modes.sort_by(|a, b| {
            a.damped_frequency_rad_s
                .total_cmp(&b.damped_frequency_rad_s)
        });
        Ok(modes)
    }

    /// Synchronous critical speeds up to `max_speed_rad_s`: every crossing of a damped natural
    /// frequency with the spin speed, found on a grid of `grid` steps and refined by bisection.
    pub fn critical_speeds(
        &self,
        max_speed_rad_s: f64,
        grid: usize,
    ) -> Result<Vec<CriticalSpeed>, ModalError> {
        let grid = grid.max(2);
        let speeds: Vec<f64> = (0..=grid)
            .map(|i| max_speed_rad_s * i as f64 / grid as f64)
            .collect();
        let freqs = speeds
            .iter()
            .map(|&w| {
                Ok(self
                    .modes(w)?
                    .iter()
                    .map(|m| m.damped_frequency_rad_s)
                    .collect::<Vec<_>>())
            })
            .collect::<Result<Vec<_>, ModalError>>()?;
        let mut out = Vec::new();
        for i in 0..grid {
            for (k, (f0, f1)) in freqs[i].iter().zip(&freqs[i + 1]).enumerate() {
                let (g0, g1) = (f0 - speeds[i], f1 - speeds[i + 1]);
                if g0 > 0.0 && g1 <= 0.0 {
                    let speed = self.bisect_crossing(k, speeds[i], speeds[i + 1])?;
                    let modes = self.modes(speed)?;
                    let whirl = modes
                        .iter()
                        .min_by(|a, b| {
                            (a.damped_frequency_rad_s - speed)
                                .abs()
                                .total_cmp(&(b.damped_frequency_rad_s - speed).abs())
                        })
                        .map_or(Whirl::Planar, |m| m.whirl);
                    out.push(CriticalSpeed {
                        speed_rpm: rad_s_to_rpm(speed),
                        whirl,
                    });
                }
            }
        }
        out.sort_by(|a, b| a.speed_rpm.total_cmp(&b.speed_rpm));
        Ok(out)
    }

    /// Root of ω_k(Ω) − Ω in [lo, hi], k the index in ascending order.
    fn bisect_crossing(&self, k: usize, mut lo: f64, mut hi: f64) -> Result<f64, ModalError> {
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let f = self
                .modes(mid)?
                .get(k)
                .map_or(f64::NEG_INFINITY, |m| m.damped_frequency_rad_s)
                - mid;
            if f > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-9 * hi.max(1.0) {
                break;
            }
        }
        Ok(0.5 * (lo + hi))
    }
}

/// A Campbell table: modes at each speed of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Campbell {
    /// Spin speeds of the rows.
    pub speeds_rpm: Vec<f64>,
    /// For each speed, the lowest modes in ascending frequency.
    pub modes: Vec<Vec<Mode>>,
}

impl ModalModel {
    /// The lowest `mode_count` modes at each speed.
    pub fn campbell(&self, speeds_rpm: &[f64], mode_count: usize) -> Result<Campbell, ModalError> {
        let modes = speeds_rpm
            .iter()
            .map(|&s| {
                Ok(self
                    .modes(rpm_to_rad_s(s))?
                    .into_iter()
                    .take(mode_count)
                    .collect())
            })
            .collect::<Result<Vec<_>, ModalError>>()?;
        Ok(Campbell {
            speeds_rpm: speeds_rpm.to_vec(),
            modes,
        })
    }
}
