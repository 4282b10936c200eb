//! The angular-contact ball bearing (paper, eq. 13-32): every ball's contacts with the inner
//! and outer race, contact angles that change under load, centrifugal force, cage angle and the
//! drag torques on the inner race's spin.
//!
//! Geometry (eq. 15-22) in each ball's frame (radial r outward, axial a): the inner groove's
//! centre of curvature lies outward of the ball centre by l_oi = r_i − D/2 along the unloaded
//! contact direction (cos α₀, sin α₀); the outer groove's lies inward by l_oe = r_e − D/2. A
//! contact penetrates by δ = |groove centre − ball centre| − l, and its force acts along that
//! line, so the contact angle follows the deformed geometry. Races are rigid rings that move in
//! the radial plane; the inner race is held axially by the rotor and the outer race by its
//! housing; balls have a radial and an axial degree of freedom and ride with the cage, whose
//! speed follows the inner race kinematically (outer race not turning). Thermal growth of races
//! and balls enters through [`ThermalGrowth`] (eq. 49-51).

use std::f64::consts::PI;

use crate::config::{AuxiliaryBearingConfig, DragAxialLoad};
use crate::model::contact::{HertzEllipse, ball_race_curvature, hertz_force_n};

/// Radial thermal growths of the races and balls (eq. 49-51); zero when cold.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ThermalGrowth {
    /// Inner-race raceway growth ε_i.
    pub inner_m: f64,
    /// Outer-race raceway growth ε_e.
    pub outer_m: f64,
    /// Ball radius growth ε_b.
    pub ball_m: f64,
}

/// Race positions and velocities in the bearing's radial plane (x, y), the cage and thermal state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Races {
    /// Inner-race centre displacement.
    pub inner_xy_m: [f64; 2],
    /// Inner-race centre velocity.
    pub inner_v_m_s: [f64; 2],
    /// Outer-race centre displacement.
    pub outer_xy_m: [f64; 2],
    /// Outer-race centre velocity.
    pub outer_v_m_s: [f64; 2],
    /// Cage angle (ball 0's azimuth from +x).
    pub cage_angle_rad: f64,
    /// Cage angular speed.
    pub cage_speed_rad_s: f64,
    /// Thermal growths.
    pub thermal: ThermalGrowth,
}

/// One ball's displacement from its unloaded position, in its own frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ball {
    /// Radial displacement (outward).
    pub radial_m: f64,
    /// Axial displacement.
    pub axial_m: f64,
    /// Radial velocity.
    pub radial_v_m_s: f64,
    /// Axial velocity.
    pub axial_v_m_s: f64,
}

/// The result of one ball's contacts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BallContact {
    /// Azimuth of the ball.
    pub azimuth_rad: f64,
    /// Inner-race contact load Q_i (eq. 23).
    pub inner_load_n: f64,
    /// Outer-race contact load Q_e (eq. 24).
    pub outer_load_n: f64,
    /// Elastic part of Q_i (without the damping term).
    pub inner_elastic_n: f64,
    /// Elastic part of Q_e.
    pub outer_elastic_n: f64,
    /// Penetration rate of the inner contact.
    pub inner_rate_m_s: f64,
    /// Penetration rate of the outer contact.
    pub outer_rate_m_s: f64,
    /// Inner contact angle α_i (eq. 17).
    pub inner_angle_rad: f64,
    /// Outer contact angle α_e (eq. 18).
    pub outer_angle_rad: f64,
    /// Net force on the ball (radial, axial) from contacts, without the centrifugal term.
    pub force_on_ball_n: [f64; 2],
    /// Force of this ball on the inner race (x, y).
    pub force_on_inner_n: [f64; 2],
    /// Force of this ball on the outer race (x, y).
    pub force_on_outer_n: [f64; 2],
}

/// The bearing's derived constants, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct BallBearing {
    /// Number of balls z.
    pub ball_count: usize,
    /// Ball diameter D.
    pub ball_diameter_m: f64,
    /// Ball mass.
    pub ball_mass_kg: f64,
    /// Pitch radius d_m/2 (ball-centre radius, unloaded).
    pub pitch_radius_m: f64,
    /// Unloaded contact angle α₀.
    pub contact_angle_rad: f64,
    /// l_oi = r_i − D/2 (eq. 15).
    pub inner_offset_m: f64,
    /// l_oe = r_e − D/2 (eq. 16).
    pub outer_offset_m: f64,
    /// Inner contact constant K_i of Q = K δ^1.5.
    pub inner_stiffness_n_m15: f64,
    /// Outer contact constant K_e.
    pub outer_stiffness_n_m15: f64,
    /// Hertzian damping factor β.
    pub damping_s_m: f64,
    /// Inner-race ring mass.
    pub inner_race_mass_kg: f64,
    /// Inner-race polar inertia I_bi (eq. 32).
    pub inner_race_inertia_kg_m2: f64,
    /// Outer-race ring mass.
    pub outer_race_mass_kg: f64,
    /// Bore radius R_bi (eq. 32).
    pub bore_radius_m: f64,
    /// Cage speed over inner-race speed, (1 − γ)/2 with the outer race still.
    pub cage_ratio: f64,
    /// Drag-torque constants (eq. 28-31).
    pub drag: DragTorque,
    /// Inner-contact Hertz ellipse at α₀ (stresses, eq. 52-54).
    pub inner_ellipse: HertzEllipse,
}

/// Palmgren's drag torques on the inner race (eq. 28-31, Harris & Kotzalas §11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragTorque {
    /// f₀ (Table 3).
    pub f0: f64,
    /// Lubricant kinematic viscosity ν₀ in cSt.
    pub viscosity_cst: f64,
    /// Pitch diameter d_m.
    pub pitch_diameter_m: f64,
    /// z of eq. 29 (Table 2).
    pub z_factor: f64,
    /// y of eq. 29 (Table 2).
    pub y_exponent: f64,
    /// Static load rating C_s.
    pub static_load_rating_n: f64,
    /// Contact angle α₀ for F_β.
    pub contact_angle_rad: f64,
    /// Which axial load F_a takes.
    pub axial_load: DragAxialLoad,
    /// The externally applied axial load, for [`DragAxialLoad::Applied`].
    pub applied_axial_load_n: f64,
}

/// Below this inner-race speed the drag torques fade linearly to zero, so the torque is
/// continuous through standstill.
const DRAG_FADE_RAD_S: f64 = 1.0;

impl DragTorque {
    /// Viscous torque T_dv (eq. 30-31): 1e-7 f₀ (ν₀ n)^(2/3) d_m³ N·mm for ν₀ n > 2000, else
    /// 160e-7 f₀ d_m³ (n in rpm, d_m in mm).
    pub fn viscous_n_m(&self, speed_rad_s: f64) -> f64 {
        let n_rpm = super::rad_s_to_rpm(speed_rad_s.abs());
        let dm_mm = self.pitch_diameter_m * 1000.0;
        let vn = self.viscosity_cst * n_rpm;
        let t_n_mm = if vn > 2000.0 {
            1e-7 * self.f0 * vn.powf(2.0 / 3.0) * dm_mm.powi(3)
        } else {
            160e-7 * self.f0 * dm_mm.powi(3)
        };
        t_n_mm / 1000.0
    }

    /// The axial load F_a of eq. 28-29: the applied load, or the ball set's
    /// `ball_set_axial_n` = Σ Q_i sin α_i, as `axial_load` says.
    pub fn axial_load_n(&self, ball_set_axial_n: f64) -> f64 {
        match self.axial_load {
            DragAxialLoad::Applied => self.applied_axial_load_n,
            DragAxialLoad::BallSet => ball_set_axial_n,
        }
    }

    /// Load torque T_dl = f₁ F_β d_m (eq. 28-29), f₁ = z (F_s/C_s)^y,
    /// F_β = max(0.9 F_a cot α − 0.1 F_r, F_r), F_s = max(F_r, 0.5 F_r + 0.33 F_a) (ISO 76 for
    /// α = 30°), with F_a from [`Self::axial_load_n`].
    pub fn load_n_m(&self, radial_load_n: f64, ball_set_axial_n: f64) -> f64 {
        let (fr, fa) = (
            radial_load_n.abs(),
            self.axial_load_n(ball_set_axial_n).abs(),
        );
        let f_beta = (0.9 * fa / self.contact_angle_rad.tan().max(1e-9) - 0.1 * fr).max(fr);
        let f_s = fr.max(0.5 * fr + 0.33 * fa);
        let f1 = self.z_factor * (f_s / self.static_load_rating_n).powf(self.y_exponent);
        f1 * f_beta * self.pitch_diameter_m
    }

    /// Total drag torque opposing the inner race's spin (signed against ω).
    pub fn total_n_m(&self, speed_rad_s: f64, radial_load_n: f64, ball_set_axial_n: f64) -> f64 {
        let fade = (speed_rad_s / DRAG_FADE_RAD_S).clamp(-1.0, 1.0);
        -fade * (self.viscous_n_m(speed_rad_s) + self.load_n_m(radial_load_n, ball_set_axial_n))
    }
}

/// Mass and polar inertia of a rigid ring.
fn ring(density_kg_m3: f64, inner_d_m: f64, outer_d_m: f64, width_m: f64) -> (f64, f64) {
    let m = density_kg_m3 * PI / 4.0 * (outer_d_m.powi(2) - inner_d_m.powi(2)) * width_m;
    (m, m * (outer_d_m.powi(2) + inner_d_m.powi(2)) / 8.0)
}

impl BallBearing {
    /// Derived constants from a validated configuration. The rings are modelled as plain
    /// annuli from the bore to d_m − D/2 (inner) and from d_m + D/2 to the outer diameter
    /// (outer); the curvatures and stiffnesses are taken at α₀.
    pub fn from_config(config: &AuxiliaryBearingConfig) -> Self {
        let b = &config.bearing;
        let alpha = b.contact_angle_deg.to_radians();
        let d = b.ball_diameter_m;
        let (si, fi) = ball_race_curvature(d, b.pitch_diameter_m, alpha, b.inner_conformity, true);
        let (so, fo) = ball_race_curvature(d, b.pitch_diameter_m, alpha, b.outer_conformity, false);
        let inner_ellipse = HertzEllipse::new(si, fi);
        let outer_ellipse = HertzEllipse::new(so, fo);
        let (inner_race_mass_kg, inner_race_inertia_kg_m2) = ring(
            b.density_kg_m3,
            b.bore_diameter_m,
            b.pitch_diameter_m - d / 2.0,
            b.width_m,
        );
        let (outer_race_mass_kg, _) = ring(
            b.density_kg_m3,
            b.pitch_diameter_m + d / 2.0,
            b.outer_diameter_m,
            b.width_m,
        );
        let gamma = d * alpha.cos() / b.pitch_diameter_m;
        // Harris Table 2 of the paper: (z, y) = (0.0007, 0.55) deep groove, (0.001, 0.33) angular contact.
        let (z_factor, y_exponent) = if b.contact_angle_deg < 10.0 {
            (0.0007, 0.55)
        } else {
            (0.001, 0.33)
        };
        Self {
            ball_count: b.ball_count,
            ball_diameter_m: d,
            ball_mass_kg: b.density_kg_m3 * PI / 6.0 * d.powi(3),
            pitch_radius_m: b.pitch_diameter_m / 2.0,
            contact_angle_rad: alpha,
            inner_offset_m: (b.inner_conformity - 0.5) * d,
            outer_offset_m: (b.outer_conformity - 0.5) * d,
            inner_stiffness_n_m15: inner_ellipse
                .stiffness_n_m15(b.young_modulus_pa, b.poisson_ratio),
            outer_stiffness_n_m15: outer_ellipse
                .stiffness_n_m15(b.young_modulus_pa, b.poisson_ratio),
            damping_s_m: config.contact_damping_s_m,
            inner_race_mass_kg,
            inner_race_inertia_kg_m2,
            outer_race_mass_kg,
            bore_radius_m: b.bore_diameter_m / 2.0,
            cage_ratio: (1.0 - gamma) / 2.0,
            drag: DragTorque {
                f0: config.drag_factor_f0,
                viscosity_cst: config.lubricant_viscosity_cst,
                pitch_diameter_m: b.pitch_diameter_m,
                z_factor,
                y_exponent,
                static_load_rating_n: config.static_load_rating_n,
                contact_angle_rad: alpha,
                axial_load: config.drag_axial_load,
                applied_axial_load_n: config.applied_axial_load_n,
            },
            inner_ellipse,
        }
    }

    /// Azimuth of ball j.
    pub fn azimuth_rad(&self, races: &Races, j: usize) -> f64 {
        races.cage_angle_rad + 2.0 * PI * j as f64 / self.ball_count as f64
    }

    /// Contacts of ball j: penetrations, loads with damping, contact angles and the forces on
    /// the ball and both races (eq. 17-24).
    pub fn ball_contact(&self, races: &Races, j: usize, ball: &Ball) -> BallContact {
        let phi = self.azimuth_rad(races, j);
        let (s, c) = phi.sin_cos();
        let w = races.cage_speed_rad_s;
        // Race centre displacement projected on the ball's radial direction, and its rate in the
        // rotating frame: d/dt (x cos φ + y sin φ) = ẋ cos φ + ẏ sin φ + φ̇ (−x sin φ + y cos φ).
        let project = |p: [f64; 2], v: [f64; 2]| {
            (
                p[0] * c + p[1] * s,
                v[0] * c + v[1] * s + w * (-p[0] * s + p[1] * c),
            )
        };
        let (u_r, u_r_dot) = project(races.inner_xy_m, races.inner_v_m_s);
        let (w_r, w_r_dot) = project(races.outer_xy_m, races.outer_v_m_s);
        let (sa, ca) = self.contact_angle_rad.sin_cos();
        let g = &races.thermal;
        // Inner groove centre minus ball centre (radial, axial), and its rate.
        let di = [
            self.inner_offset_m * ca + u_r + g.inner_m - ball.radial_m,
            self.inner_offset_m * sa - ball.axial_m,
        ];
        let di_dot = [u_r_dot - ball.radial_v_m_s, -ball.axial_v_m_s];
        // Outer groove centre minus ball centre.
        let de = [
            -self.outer_offset_m * ca + w_r + g.outer_m - ball.radial_m,
            -self.outer_offset_m * sa - ball.axial_m,
        ];
        let de_dot = [w_r_dot - ball.radial_v_m_s, -ball.axial_v_m_s];
        let contact = |d: [f64; 2], d_dot: [f64; 2], offset: f64, k: f64| {
            let len = d[0].hypot(d[1]);
            let n = if len > 0.0 {
                [d[0] / len, d[1] / len]
            } else {
                [1.0, 0.0]
            };
            let pen = len + g.ball_m - offset;
            let rate = n[0] * d_dot[0] + n[1] * d_dot[1];
            let elastic = hertz_force_n(k, 1.5, pen, 0.0, 0.0);
            (
                hertz_force_n(k, 1.5, pen, rate, self.damping_s_m),
                n,
                elastic,
                rate,
            )
        };
        let (qi, ni, qi_el, rate_i) =
            contact(di, di_dot, self.inner_offset_m, self.inner_stiffness_n_m15);
        let (qe, ne, qe_el, rate_e) =
            contact(de, de_dot, self.outer_offset_m, self.outer_stiffness_n_m15);
        // The ball is pushed toward each groove centre; each race gets the reaction.
        let on_ball = [qi * ni[0] + qe * ne[0], qi * ni[1] + qe * ne[1]];
        let (fir, fer) = (-qi * ni[0], -qe * ne[0]);
        BallContact {
            azimuth_rad: phi,
            inner_load_n: qi,
            outer_load_n: qe,
            inner_elastic_n: qi_el,
            outer_elastic_n: qe_el,
            inner_rate_m_s: rate_i,
            outer_rate_m_s: rate_e,
            inner_angle_rad: ni[1].atan2(ni[0]),
            outer_angle_rad: (-ne[1]).atan2(-ne[0]),
            force_on_ball_n: on_ball,
            force_on_inner_n: [fir * c, fir * s],
            force_on_outer_n: [fer * c, fer * s],
        }
    }

    /// Ball j's acceleration (radial, axial) in the cage frame: contact forces plus the
    /// centrifugal term m (r₀ + v_r) ω_c² (eq. 27).
    pub fn ball_acceleration(&self, races: &Races, ball: &Ball, contact: &BallContact) -> [f64; 2] {
        let r = self.pitch_radius_m + ball.radial_m;
        [
            contact.force_on_ball_n[0] / self.ball_mass_kg + r * races.cage_speed_rad_s.powi(2),
            contact.force_on_ball_n[1] / self.ball_mass_kg,
        ]
    }

    /// Quasi-static ball: the (radial, axial) displacement at which contacts and centrifugal
    /// force balance, by damped Newton iteration from `guess`. Used by the reduced model and by
    /// tests of load sharing. Returns the ball and its contact.
    pub fn equilibrium_ball(&self, races: &Races, j: usize, guess: Ball) -> (Ball, BallContact) {
        self.balance_ball(races, j, at_rest(guess), 1e-10, 400)
    }

    /// Ball j's contact forces and centrifugal force (radial, axial), with its contact.
    fn net_force_on_ball_n(&self, races: &Races, j: usize, ball: &Ball) -> ([f64; 2], BallContact) {
        let c = self.ball_contact(races, j, ball);
        let a = self.ball_acceleration(races, ball, &c);
        ([a[0] * self.ball_mass_kg, a[1] * self.ball_mass_kg], c)
    }

    /// Ball j moved from `guess`, at `guess`'s velocity, to where its contacts (damping
    /// included) and centrifugal force balance, to a residual force below `relative_tolerance`
    /// times the larger contact load in at most `iterations` Newton steps (from a guess at
    /// rest: [`equilibrium_ball`](Self::equilibrium_ball)).
    fn balance_ball(
        &self,
        races: &Races,
        j: usize,
        guess: Ball,
        relative_tolerance: f64,
        iterations: usize,
    ) -> (Ball, BallContact) {
        let residual = |b: &Ball| self.net_force_on_ball_n(races, j, b);
        let mut ball = guess;
        let (mut f, mut contact) = residual(&ball);
        let h = 1e-9;
        for _ in 0..iterations {
            let scale = contact.inner_load_n.max(contact.outer_load_n).max(1e-3);
            if f[0].abs().max(f[1].abs()) < relative_tolerance * scale {
                break;
            }
            let (fr, _) = residual(&Ball {
                radial_m: ball.radial_m + h,
                ..ball
            });
            let (fa, _) = residual(&Ball {
                axial_m: ball.axial_m + h,
                ..ball
            });
            let j11 = (fr[0] - f[0]) / h;
            let j21 = (fr[1] - f[1]) / h;
            let j12 = (fa[0] - f[0]) / h;
            let j22 = (fa[1] - f[1]) / h;
            let det = j11 * j22 - j12 * j21;
            let (mut dr, mut da) = if det.abs() > 1e-30 {
                (
                    (-f[0] * j22 + f[1] * j12) / det,
                    (-j11 * f[1] + j21 * f[0]) / det,
                )
            } else {
                // No contact stiffness yet: move along the net force until a contact closes.
                (f[0].signum() * 1e-7, f[1].signum() * 1e-7)
            };
            let step = dr.hypot(da);
            let max_step = 1e-5;
            if step > max_step {
                dr *= max_step / step;
                da *= max_step / step;
            }
            // Halve the step until the residual falls (robust across the δ^1.5 kink at contact).
            let norm = |r: [f64; 2]| r[0].hypot(r[1]);
            let mut trial = Ball {
                radial_m: ball.radial_m + dr,
                axial_m: ball.axial_m + da,
                ..ball
            };
            let mut next = residual(&trial);
            for _ in 0..30 {
                if norm(next.0) < norm(f) {
                    break;
                }
                dr *= 0.5;
                da *= 0.5;
                trial = Ball {
                    radial_m: ball.radial_m + dr,
                    axial_m: ball.axial_m + da,
                    ..ball
                };
                next = residual(&trial);
            }
            ball = trial;
            (f, contact) = next;
        }
        (ball, contact)
    }

    /// A massless ball that moves with the races: at the velocity with which its elastic balance
    /// moves as the races and the cage do (the races held still, its contacts' elastic loads
    /// balance its centrifugal force, [`equilibrium_ball`](Self::equilibrium_ball);
    /// implicit function theorem, ḃ = −J⁻¹ ∂R/∂t with J = ∂R/∂b; least squares where one contact
    /// alone fixes the ball, J of rank one), and displaced from that balance until its contacts'
    /// damping at their rates along that motion balances too. A massless ball carries no net
    /// force, so the two races' damping through it is equal and opposite and only dissipates;
    /// undisplaced, the damping of a ball that rides a whirling race would do work on the races.
    /// The displacement is the ball's lag behind its balance, over a time c/k = β δ (eq. 23-24:
    /// a few microseconds), as the reduced model's ball set neglects it (`ball_set_table`).
    pub fn quasi_static_ball(
        &self,
        races: &Races,
        j: usize,
        guess: Ball,
        relative_tolerance: f64,
        iterations: usize,
    ) -> (Ball, BallContact) {
        let still = Races {
            inner_v_m_s: [0.0; 2],
            outer_v_m_s: [0.0; 2],
            ..*races
        };
        let (ball, _) =
            self.balance_ball(&still, j, at_rest(guess), relative_tolerance, iterations);
        let residual = |r: &Races, b: &Ball| self.net_force_on_ball_n(r, j, b).0;
        let h = 1e-9;
        let f = residual(&still, &ball);
        let fr = residual(
            &still,
            &Ball {
                radial_m: ball.radial_m + h,
                ..ball
            },
        );
        let fa = residual(
            &still,
            &Ball {
                axial_m: ball.axial_m + h,
                ..ball
            },
        );
        // The races and the cage moved on for τ (a nanometre at 1 m/s).
        let tau = 1e-9;
        let moved = Races {
            inner_xy_m: [
                races.inner_xy_m[0] + tau * races.inner_v_m_s[0],
                races.inner_xy_m[1] + tau * races.inner_v_m_s[1],
            ],
            outer_xy_m: [
                races.outer_xy_m[0] + tau * races.outer_v_m_s[0],
                races.outer_xy_m[1] + tau * races.outer_v_m_s[1],
            ],
            cage_angle_rad: races.cage_angle_rad + tau * races.cage_speed_rad_s,
            ..still
        };
        let ft = residual(&moved, &ball);
        let jac = [
            [(fr[0] - f[0]) / h, (fa[0] - f[0]) / h],
            [(fr[1] - f[1]) / h, (fa[1] - f[1]) / h],
        ];
        let rate = [(ft[0] - f[0]) / tau, (ft[1] - f[1]) / tau];
        // (JᵀJ + λI) ḃ = −Jᵀ Ṙ, λ a trace's 1e-9: J⁻¹ where J is regular.
        let mut a = [[0.0; 2]; 2];
        let mut rhs = [0.0; 2];
        for r in 0..2 {
            for c in 0..2 {
                a[r][c] = jac[0][r] * jac[0][c] + jac[1][r] * jac[1][c];
            }
            rhs[r] = -(jac[0][r] * rate[0] + jac[1][r] * rate[1]);
        }
        let lambda = 1e-9 * (a[0][0] + a[1][1]);
        a[0][0] += lambda;
        a[1][1] += lambda;
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let velocity = if det > 0.0 {
            [
                (a[1][1] * rhs[0] - a[0][1] * rhs[1]) / det,
                (a[0][0] * rhs[1] - a[1][0] * rhs[0]) / det,
            ]
        } else {
            [0.0; 2]
        };
        let moving = Ball {
            radial_v_m_s: velocity[0],
            axial_v_m_s: velocity[1],
            ..ball
        };
        self.balance_ball(races, j, moving, relative_tolerance, iterations)
    }
}

/// The ball set as a quasi-static radial spring, for the real-time model: the radial load the
/// balls carry for an inner-race displacement relative to the outer race (cage still, no
/// thermal growth), averaged over the cage angle across one ball pitch.
#[derive(Debug, Clone, PartialEq)]
pub struct BallSetTable {
    step_m: f64,
    force_n: Vec<f64>,
    rolling_damping_n_m_s: Vec<f64>,
    radial_damping_n_s_m: Vec<f64>,
    axial_n: Vec<f64>,
}

impl BallBearing {
    /// Tabulates the ball set's radial load at `points` displacements up to `max_deflection_m`,
    /// each averaged over `cage_samples` cage angles in one ball pitch (quasi-static balls,
    /// [`BallBearing::equilibrium_ball`]), with the inner race spinning at `inner_speed_rad_s`
    /// (the cage at its kinematic ratio, the balls' centrifugal force in the balance, eq. 27).
    pub fn ball_set_table(
        &self,
        max_deflection_m: f64,
        points: usize,
        cage_samples: usize,
        inner_speed_rad_s: f64,
    ) -> BallSetTable {
        let points = points.max(2);
        let samples = cage_samples.max(1);
        let step_m = max_deflection_m / (points - 1) as f64;
        let pitch = 2.0 * PI / self.ball_count as f64;
        // Per point: the radial load, the rolling damping H = 1.5 β Σ_j Q_j (∂δ_j/∂ψ)² over
        // both contacts of every ball (eq. 23-24's damping term as the load zone turns against
        // the balls at ψ̇: power H ψ̇²) and the radial damping 1.5 β Σ_j Q_j (∂δ_j/∂d)² (the same
        // term as the inner race moves along the load at ḋ: power ∝ ḋ²), each averaged over the
        // cage angles.
        let (dpsi, dd) = (1e-4, 1e-4 * step_m);
        // And the axial load the inner race carries, Σ Q_i sin α_i (the drag torque's F_a,
        // eq. 28-29: the balls' centrifugal wedging loads the angular contacts even unloaded).
        let rows: Vec<(f64, f64, f64, f64)> = (0..points)
            .map(|k| {
                let d = k as f64 * step_m;
                let mut force = 0.0;
                let mut rolling = 0.0;
                let mut radial = 0.0;
                let mut axial = 0.0;
                for c in 0..samples {
                    let at = |offset: f64, angle: f64| Races {
                        inner_xy_m: [offset, 0.0],
                        cage_angle_rad: angle,
                        cage_speed_rad_s: self.cage_ratio * inner_speed_rad_s,
                        ..Races::default()
                    };
                    let angle = pitch * c as f64 / samples as f64;
                    let here = at(d, angle);
                    let (turned, pushed) = (at(d, angle + dpsi), at(d + dd, angle));
                    for j in 0..self.ball_count {
                        let (ball, a) = self.equilibrium_ball(&here, j, Ball::default());
                        let (_, b) = self.equilibrium_ball(&turned, j, ball);
                        let (_, e) = self.equilibrium_ball(&pushed, j, ball);
                        force -= a.force_on_inner_n[0];
                        axial += a.inner_elastic_n.max(0.0) * a.inner_angle_rad.sin();
                        let deflection = |q: f64, k: f64| (q.max(0.0) / k).powf(2.0 / 3.0);
                        for (qa, qb, qe, k) in [
                            (
                                a.inner_elastic_n,
                                b.inner_elastic_n,
                                e.inner_elastic_n,
                                self.inner_stiffness_n_m15,
                            ),
                            (
                                a.outer_elastic_n,
                                b.outer_elastic_n,
                                e.outer_elastic_n,
                                self.outer_stiffness_n_m15,
                            ),
                        ] {
                            let turning = (deflection(qb, k) - deflection(qa, k)) / dpsi;
                            let pushing = (deflection(qe, k) - deflection(qa, k)) / dd;
                            rolling += 1.5 * self.damping_s_m * qa * turning * turning;
                            radial += 1.5 * self.damping_s_m * qa * pushing * pushing;
                        }
                    }
                }
                let n = samples as f64;
                (force / n, rolling / n, radial / n, axial / n)
            })
            .collect();
        BallSetTable {
            step_m,
            force_n: rows.iter().map(|r| r.0).collect(),
            rolling_damping_n_m_s: rows.iter().map(|r| r.1).collect(),
            radial_damping_n_s_m: rows.iter().map(|r| r.2).collect(),
            axial_n: rows.iter().map(|r| r.3).collect(),
        }
    }
}

/// [`BallSetTable`]'s quantities at one radial displacement.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BallSetSample {
    /// Radial load ([`BallSetTable::force_n`]).
    pub force_n: f64,
    /// Its slope ([`BallSetTable::stiffness_n_m`]).
    pub stiffness_n_m: f64,
    /// Radial damping ([`BallSetTable::radial_damping_n_s_m`]).
    pub radial_damping_n_s_m: f64,
    /// Rolling damping ([`BallSetTable::rolling_damping_n_m_s`]).
    pub rolling_damping_n_m_s: f64,
    /// Axial load on the inner race ([`BallSetTable::axial_n`]).
    pub axial_n: f64,
}

impl BallSetTable {
    /// The spacing of the table's points.
    pub fn step_m(&self) -> f64 {
        self.step_m
    }

    /// The table's points, each [radial load, rolling damping, radial damping, axial load].
    pub fn points(&self) -> impl Iterator<Item = [f64; 4]> + '_ {
        (0..self.force_n.len()).map(|k| {
            [
                self.force_n[k],
                self.rolling_damping_n_m_s[k],
                self.radial_damping_n_s_m[k],
                self.axial_n[k],
            ]
        })
    }

    /// Every quantity at a radial displacement, the interval found once (the real-time
    /// model's lookup). Allocation-free.
    pub fn sample(&self, deflection_m: f64) -> BallSetSample {
        match self.interval(deflection_m) {
            Ok((k, f)) if deflection_m > 0.0 => BallSetSample {
                force_n: lerp(&self.force_n, k, f),
                stiffness_n_m: (self.force_n[k + 1] - self.force_n[k]) / self.step_m,
                radial_damping_n_s_m: lerp(&self.radial_damping_n_s_m, k, f),
                rolling_damping_n_m_s: lerp(&self.rolling_damping_n_m_s, k, f),
                axial_n: lerp(&self.axial_n, k, f),
            },
            _ => BallSetSample {
                force_n: self.force_n(deflection_m),
                stiffness_n_m: self.stiffness_n_m(deflection_m),
                radial_damping_n_s_m: self.radial_damping_n_s_m(deflection_m),
                rolling_damping_n_m_s: self.rolling_damping_n_m_s(deflection_m),
                axial_n: self.axial_n(deflection_m),
            },
        }
    }

    /// Where a displacement (at least 0) falls in the table: `Ok((k, f))` between points k
    /// and k + 1 at fraction f, or `Err(x / last)` past the last point, x in table steps.
    fn interval(&self, deflection_m: f64) -> Result<(usize, f64), f64> {
        let x = deflection_m.max(0.0) / self.step_m;
        let last = (self.force_n.len() - 1) as f64;
        if x >= last {
            return Err(x / last);
        }
        let k = x as usize;
        Ok((k, x - k as f64))
    }

    /// Rolling damping H at a radial displacement: the balls' contact damping (eq. 23-24) as
    /// the load direction turns against the cage at ψ̇ dissipates H ψ̇² (linear between points;
    /// beyond the table ∝ δ^3.5, from Q ∝ δ^1.5 and (∂δ/∂ψ)² ∝ δ²).
    pub fn rolling_damping_n_m_s(&self, deflection_m: f64) -> f64 {
        if deflection_m <= 0.0 {
            return 0.0;
        }
        let v = &self.rolling_damping_n_m_s;
        match self.interval(deflection_m) {
            Ok((k, f)) => lerp(v, k, f),
            Err(ratio) => v[v.len() - 1] * ratio.powf(3.5),
        }
    }

    /// Radial damping at a radial displacement: the balls' contact damping (eq. 23-24) as the
    /// inner race moves along the load at ḋ is this times ḋ (linear between points; beyond the
    /// table ∝ δ^1.5, from Q ∝ δ^1.5 with ∂δ_j/∂d of order one).
    pub fn radial_damping_n_s_m(&self, deflection_m: f64) -> f64 {
        if deflection_m <= 0.0 {
            return 0.0;
        }
        let v = &self.radial_damping_n_s_m;
        match self.interval(deflection_m) {
            Ok((k, f)) => lerp(v, k, f),
            Err(ratio) => v[v.len() - 1] * ratio.powf(1.5),
        }
    }

    /// Radial load for a radial displacement (linear between points; beyond the table the
    /// Hertzian δ^1.5 law from its last point; zero for none). Allocation-free.
    pub fn force_n(&self, deflection_m: f64) -> f64 {
        if deflection_m <= 0.0 {
            return 0.0;
        }
        let v = &self.force_n;
        match self.interval(deflection_m) {
            Ok((k, f)) => lerp(v, k, f),
            Err(ratio) => v[v.len() - 1] * ratio.powf(1.5),
        }
    }

    /// Axial load Σ Q_i sin α_i the balls put on the inner race at a radial displacement
    /// (linear between points; beyond the table in proportion to the radial load).
    pub fn axial_n(&self, deflection_m: f64) -> f64 {
        match self.interval(deflection_m) {
            Ok((k, f)) => lerp(&self.axial_n, k, f),
            Err(_) => {
                let (axial_n, radial_n) = (
                    self.axial_n[self.axial_n.len() - 1],
                    self.force_n[self.force_n.len() - 1],
                );
                if radial_n > 0.0 {
                    axial_n * self.force_n(deflection_m) / radial_n
                } else {
                    axial_n
                }
            }
        }
    }

    /// Slope dF/dδ of [`BallSetTable::force_n`] (its interval's, or the δ^1.5 law's beyond).
    pub fn stiffness_n_m(&self, deflection_m: f64) -> f64 {
        if deflection_m <= 0.0 {
            return 0.0;
        }
        match self.interval(deflection_m) {
            Ok((k, _)) => (self.force_n[k + 1] - self.force_n[k]) / self.step_m,
            Err(_) => 1.5 * self.force_n(deflection_m) / deflection_m,
        }
    }
}

/// Linear interpolation between `v[k]` and `v[k + 1]` at fraction `f`.
fn lerp(v: &[f64], k: usize, f: f64) -> f64 {
    v[k] * (1.0 - f) + v[k + 1] * f
}

/// One ball's inner-race contact load Q_i (eq. 23, elastic part) against the inner race's
/// radial approach toward it, u = (inner-race offset from the outer race) · (ball's radial
/// direction), quasi-static ([`BallBearing::equilibrium_ball`]) with the cage at its kinematic
/// speed, at evenly spaced inner-race speeds (the balls' centrifugal force, eq. 27, wedges them
/// between the angular-contact races and loads the inner contact even with no approach, about
/// as ω^1.4 for the paper's bearing): the real-time model's ball loads for the
/// inner-race fatigue count (eq. 56), as the quasi-static ball set of
/// [`BallSetTable`] does not carry each ball's load.
#[derive(Debug, Clone, PartialEq)]
pub struct BallLoadTable {
    max_approach_m: f64,
    approach_step_m: f64,
    speed_step_rad_s: f64,
    /// Per speed, the loads at approaches −max … max.
    rows: Vec<Vec<f64>>,
}

impl BallBearing {
    /// Tabulates one ball's inner-race load at `points` approaches in ±`max_approach_m`, for
    /// `speeds` inner-race speeds from 0 to `max_speed_rad_s`.
    pub fn ball_load_table(
        &self,
        max_approach_m: f64,
        points: usize,
        max_speed_rad_s: f64,
        speeds: usize,
    ) -> BallLoadTable {
        let points = points.max(3);
        let speeds = speeds.max(2);
        let approach_step_m = 2.0 * max_approach_m / (points - 1) as f64;
        let speed_step_rad_s = max_speed_rad_s.max(0.0) / (speeds - 1) as f64;
        let rows = (0..speeds)
            .map(|k| {
                let cage_speed_rad_s = self.cage_ratio * k as f64 * speed_step_rad_s;
                let mut guess = Ball::default();
                (0..points)
                    .map(|i| {
                        // Ball 0 at azimuth 0: its approach is the inner race's x offset.
                        let races = Races {
                            inner_xy_m: [-max_approach_m + i as f64 * approach_step_m, 0.0],
                            cage_speed_rad_s,
                            ..Races::default()
                        };
                        let (ball, contact) = self.equilibrium_ball(&races, 0, guess);
                        guess = ball;
                        contact.inner_elastic_n.max(0.0)
                    })
                    .collect()
            })
            .collect();
        BallLoadTable {
            max_approach_m,
            approach_step_m,
            speed_step_rad_s,
            rows,
        }
    }
}

impl BallLoadTable {
    /// Inner-race load of a ball the inner race approaches by `approach_m` (linear between
    /// points and speeds; beyond the table the Hertzian δ^1.5 law from its last point, the
    /// speed held beyond the fastest row; NaN for a NaN input). Allocation-free.
    pub fn inner_load_n(&self, approach_m: f64, inner_speed_rad_s: f64) -> f64 {
        let last_row = self.rows.len() - 1;
        let s = if self.speed_step_rad_s > 0.0 {
            (inner_speed_rad_s.abs() / self.speed_step_rad_s).min(last_row as f64)
        } else {
            0.0
        };
        let k = (s as usize).min(last_row - 1);
        let f = s - k as f64;
        let a = self.row_load_n(&self.rows[k], approach_m);
        let b = self.row_load_n(&self.rows[k + 1], approach_m);
        a + (b - a) * f
    }

    fn row_load_n(&self, row: &[f64], approach_m: f64) -> f64 {
        let last = row.len() - 1;
        let x = (approach_m + self.max_approach_m) / self.approach_step_m;
        if x.is_nan() {
            return f64::NAN;
        }
        if x <= 0.0 {
            return row[0];
        }
        if x >= last as f64 {
            return row[last] * (approach_m / self.max_approach_m).powf(1.5);
        }
        let i = x as usize;
        let f = x - i as f64;
        row[i] + (row[i + 1] - row[i]) * f
    }
}

/// `ball` where it is, at rest relative to the housing.
fn at_rest(ball: Ball) -> Ball {
    Ball {
        radial_v_m_s: 0.0,
        axial_v_m_s: 0.0,
        ..ball
    }
}
