//! The high-fidelity rotor drop (paper, sections 3-5 and 8): the flexible rotor falls off its
//! magnetic bearings onto the auxiliary ball bearings, whose outer races are fixed, on squirrel
//! cages, or on squirrel cages in squeeze film dampers.
//!
//! State (a flat vector, integrated by RK4): the rotor's lateral DOFs and velocities (eq. 42),
//! its spin angle and speed; for each bearing the inner race (x, y, spin angle and speed, eq.
//! 25 and 32), the outer race (x, y, eq. 26 or 12), the cage angle and every ball's radial and
//! axial displacement and velocity (eq. 27); and four energy accumulators (friction, contact
//! damping, drag, damper film) for the energy balance. With `[drop] balls = "quasi_static"`
//! the balls' entries stay put: each ball is solved to its equilibrium at every evaluation
//! instead, and its mass moves with the outer race.
//!
//! The damper film is refreshed at its own, slower rate (multirate): at each refresh the FE
//! Reynolds solution at the outer race's position gives the film's damping and added-mass
//! matrices, which then hold until the next refresh (see [`SqueezeFilm`]).

use nalgebra::{DMatrix, DVector};

use crate::config::{AuxiliaryBearingConfig, BallDynamics, DropConfig, MachineConfig, SupportKind};
use crate::model::ball_bearing::{Ball, BallBearing, BallContact, Races};
use crate::model::contact::{LINE_EXPONENT, Stribeck, hertz_force_n, line_contact_stiffness};
use crate::model::fatigue::{FatigueError, InnerRaceFatigue, SnCurve};
use crate::model::rotor::{Dof, Rotor, dof};
use crate::model::sfd::{FilmCoefficients, MAX_FILM_ECCENTRICITY, SfdError};
use crate::model::thermal::{BALLS, FilmPath, HeatSources, LUMPS, LumpMasses, ThermalNetwork};
use crate::sim::integrator::{OdeSystem, Rk4};
use crate::sim::trace::{
    BEARING_ENERGY_TERMS, BearingEnergy, BearingSample, DropEvent, DropSample, DropSummary,
    ENERGY_TERMS, EnergyBalance, EnergyTerms, PhasedFatigue, WhirlTracker,
};

/// Errors of the drop set-up and run.
#[derive(Debug, thiserror::Error)]
pub enum DropError {
    /// The configuration lacks a section the drop needs.
    #[error("the configuration has no [{0}] section, which the drop needs")]
    MissingSection(&'static str),
    /// The levitated static deflection could not be solved.
    #[error(
        "cannot solve the levitated static deflection: the rotor pinned at drop.levitation_positions_m is singular"
    )]
    Levitation,
    /// The mass matrix is singular.
    #[error("the rotor's mass matrix is not positive definite")]
    Mass,
    /// The state blew up.
    #[error(
        "the state became non-finite at t = {time_s:.6} s ({quantity}); the time step may be too long"
    )]
    NonFinite {
        /// Simulated time.
        time_s: f64,
        /// Which quantity.
        quantity: String,
    },
    /// The damper film model failed.
    #[error("squeeze film damper: {0}")]
    Film(#[from] SfdError),
    /// The fatigue count failed.
    #[error("fatigue at t = {time_s:.6} s: {cause}")]
    Fatigue {
        /// Simulated time.
        time_s: f64,
        /// What the fatigue model said.
        cause: FatigueError,
    },
}

/// What the drop needs of a squeeze film damper: its linear form F = F_s − C v − M a (eq. 9-12)
/// at an outer-race position and velocity (the velocity matters only where the film cavitates).
pub trait SqueezeFilm {
    /// Coefficients at the given film shape.
    fn coefficients(
        &mut self,
        position_m: [f64; 2],
        velocity_m_s: [f64; 2],
    ) -> Result<FilmCoefficients, SfdError>;
}

/// The levitated rotor at the drop speed, as (q, q̇): its static deflection under gravity with
/// the levitation nodes pinned, plus the orbit of its geometric centre about the mass centre.
pub fn levitated_full_state(
    config: &MachineConfig,
    drop: &DropConfig,
    rotor: &Rotor,
) -> Result<(Vec<f64>, Vec<f64>), DropError> {
    let n = rotor.dof_count();
    let pinned: Vec<usize> = drop
        .levitation_positions_m
        .iter()
        .flat_map(|&z| {
            let node = rotor.nearest_node(z);
            [dof(node, Dof::X), dof(node, Dof::Y)]
        })
        .collect();
    let free: Vec<usize> = (0..n).filter(|d| !pinned.contains(d)).collect();
    let k = DMatrix::from_fn(free.len(), free.len(), |i, j| {
        rotor.stiffness[(free[i], free[j])]
    });
    let fg = rotor.gravity_force_n();
    let f = DVector::from_fn(free.len(), |i, _| fg[free[i]]);
    let q_free = k.lu().solve(&f).ok_or(DropError::Levitation)?;
    let mut q = vec![0.0; n];
    let mut qd = vec![0.0; n];
    for (i, &d) in free.iter().enumerate() {
        q[d] = q_free[i];
    }
    // A levitated rotor spins about its mass centre: the geometric centre orbits it at
    // e = U/m (static unbalance), x = −e cos ψ, y = −e sin ψ, ψ = Ωt + φ. Starting on that orbit
    // keeps the released mass centre from drifting.
    let omega = crate::model::rpm_to_rad_s(config.rotor.drop_speed_rpm);
    let mass = rotor.mass_kg();
    for u in &rotor.unbalances {
        let e = u.magnitude_kg_m / mass;
        let (s, c) = u.phase_rad.sin_cos();
        for node in 0..rotor.node_count() {
            q[dof(node, Dof::X)] -= e * c;
            q[dof(node, Dof::Y)] -= e * s;
            qd[dof(node, Dof::X)] += e * omega * s;
            qd[dof(node, Dof::Y)] -= e * omega * c;
        }
    }
    Ok((q, qd))
}

/// The bearing's thermal network (eq. 43-48), with the damper film between outer race and
/// housing when the support is the damper.
pub(crate) fn thermal_network(
    config: &MachineConfig,
    ab: &AuxiliaryBearingConfig,
    bearing: &BallBearing,
    support: SupportKind,
) -> ThermalNetwork {
    let film_path = match (support, &config.sfd) {
        (SupportKind::Sfd, Some(f)) => Some(FilmPath {
            radius_m: f.radius_m(),
            land_clearance_m: f.radial_clearance_m,
            land_length_m: 2.0 * f.land_length_m(),
            groove_clearance_m: f.radial_clearance_m * f.groove_clearance_ratio,
            groove_length_m: f.groove_length_m,
        }),
        _ => None,
    };
    let half_ball = bearing.ball_diameter_m / 2.0;
    ThermalNetwork::new(
        &ab.thermal,
        ab.ambient_temperature_c,
        ab.bearing.poisson_ratio,
        LumpMasses {
            inner_kg: bearing.inner_race_mass_kg,
            balls_kg: bearing.ball_mass_kg * bearing.ball_count as f64,
            outer_kg: bearing.outer_race_mass_kg,
        },
        [
            bearing.pitch_radius_m - half_ball,
            bearing.pitch_radius_m + half_ball,
            ab.thermal.housing_radius_m,
            half_ball,
        ],
        film_path,
    )
}

impl DropSystem {
    /// The outer race meeting the damper housing when it travels past the film clearance: the
    /// steel line contact of eq. 36 over the damper length, with its damping term. Adds its
    /// dissipation to `damping_power_w`.
    fn housing_contact_n(
        &self,
        xy_m: [f64; 2],
        v_m_s: [f64; 2],
        damping_power_w: &mut f64,
    ) -> [f64; 2] {
        let r = xy_m[0].hypot(xy_m[1]);
        let penetration = r - self.sfd_clearance_m;
        if penetration <= 0.0 {
            return [0.0, 0.0];
        }
        let n = [xy_m[0] / r, xy_m[1] / r];
        let rate = n[0] * v_m_s[0] + n[1] * v_m_s[1];
        let force = hertz_force_n(
            self.housing_stiffness,
            LINE_EXPONENT,
            penetration,
            rate,
            self.damping_s_m,
        );
        *damping_power_w +=
            (force - self.housing_stiffness * penetration.powf(LINE_EXPONENT)) * rate;
        [-force * n[0], -force * n[1]]
    }
}

/// The film's force at zero acceleration, F_s − C v (the inertia part is on the left of eq. 12).
fn film_damping_force_n(film: &FilmCoefficients, v: [f64; 2]) -> [f64; 2] {
    let c = &film.damping_n_s_m;
    [
        film.static_force_n[0] - (c[0][0] * v[0] + c[0][1] * v[1]),
        film.static_force_n[1] - (c[1][0] * v[0] + c[1][1] * v[1]),
    ]
}

/// Constants of one auxiliary bearing station.
#[derive(Debug, Clone)]
struct Station {
    node: usize,
    /// Journal radius R_r (eq. 35).
    journal_radius_m: f64,
    /// M⁻¹ columns of the journal node's x and y DOFs.
    minv_x: DVector<f64>,
    minv_y: DVector<f64>,
}

/// Where each block of the state lives.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    balls: usize,
    stations: usize,
}

impl Layout {
    /// Races, cage and the thermal lumps (the balls follow).
    const RACE: usize = 11 + LUMPS;
    fn q(&self) -> usize {
        0
    }
    fn qd(&self) -> usize {
        self.n
    }
    fn spin_angle(&self) -> usize {
        2 * self.n
    }
    fn spin_speed(&self) -> usize {
        2 * self.n + 1
    }
    fn station(&self, b: usize) -> usize {
        2 * self.n + 2 + b * (Self::RACE + 4 * self.balls)
    }
    fn ball(&self, b: usize, j: usize) -> usize {
        self.station(b) + Self::RACE + 4 * j
    }
    fn energy(&self) -> usize {
        self.station(self.stations)
    }
    fn bearing_energy(&self, b: usize) -> usize {
        self.energy() + ENERGY_TERMS + b * BEARING_ENERGY_TERMS
    }
    fn len(&self) -> usize {
        self.bearing_energy(self.stations)
    }
}

/// The assembled drop: constants, the film model and preallocated scratch.
pub struct DropSystem {
    layout: Layout,
    support: SupportKind,
    minv_k: DMatrix<f64>,
    minv_g: DMatrix<f64>,
    gravity_accel: DVector<f64>,
    gravity_m_s2: f64,
    rotor: Rotor,
    unbalance_cols: Vec<(DVector<f64>, DVector<f64>)>,
    polar_inertia_kg_m2: f64,
    stations: Vec<Station>,
    bearing: BallBearing,
    clearance_m: f64,
    line_stiffness: f64,
    damping_s_m: f64,
    friction: Stribeck,
    cage_stiffness_n_m: f64,
    /// Damper land clearance: the outer race's travel before it meets the housing.
    sfd_clearance_m: f64,
    /// Line-contact constant of the outer race on the housing over the damper length.
    housing_stiffness: f64,
    outer_mass_kg: f64,
    film: Option<Box<dyn SqueezeFilm>>,
    film_state: Vec<FilmCoefficients>,
    thermal: ThermalNetwork,
    fatigue_segments: usize,
    bearing_modulus_pa: f64,
    ball_race_friction: f64,
    /// Mass added to each outer race so that its film relaxation stays resolved by the step.
    film_mass_scaling_kg: Vec<f64>,
    /// The largest such addition so far.
    max_film_mass_scaling_kg: f64,
    time_step_s: f64,
    initial: Vec<f64>,
    acc: DVector<f64>,
    /// Where the balls are quasi-static ([`BallDynamics::QuasiStatic`]): each ball's last
    /// equilibrium (bearing-major), the warm start of its next.
    settled_balls: Option<Vec<Ball>>,
}

/// Rotor–inner-race contact at one station (eq. 33-41).
#[derive(Debug, Clone, Copy, Default)]
struct RotorContact {
    normal_n: f64,
    friction_n: f64,
    slip_m_s: f64,
    on_rotor_n: [f64; 2],
    torque_on_rotor_n_m: f64,
    torque_on_inner_n_m: f64,
    friction_power_w: f64,
    /// The friction's power on the journal's motion relative to the race (the whirl's drive).
    whirl_power_w: f64,
    damping_power_w: f64,
}

impl DropSystem {
    /// Builds the drop of a validated configuration; `film` is required for the SFD support.
    pub fn new(
        config: &MachineConfig,
        options: &DropConfig,
        film: Option<Box<dyn SqueezeFilm>>,
    ) -> Result<Self, DropError> {
        let ab = config
            .auxiliary_bearing
            .as_ref()
            .ok_or(DropError::MissingSection("auxiliary_bearing"))?;
        let drop = config
            .drop
            .as_ref()
            .ok_or(DropError::MissingSection("drop"))?;
        let rotor = Rotor::from_config(&config.rotor);
        let n = rotor.dof_count();
        let chol = rotor.mass.clone().cholesky().ok_or(DropError::Mass)?;
        let minv = chol.inverse();
        let col = |d: usize| minv.column(d).into_owned();
        let stations: Vec<Station> = ab
            .positions_m
            .iter()
            .map(|&z| {
                let node = rotor.nearest_node(z);
                Station {
                    node,
                    journal_radius_m: ab.bearing.bore_diameter_m / 2.0 - ab.radial_clearance_m,
                    minv_x: col(dof(node, Dof::X)),
                    minv_y: col(dof(node, Dof::Y)),
                }
            })
            .collect();
        let bearing = BallBearing::from_config(ab);
        let b = &ab.bearing;
        let layout = Layout {
            n,
            balls: bearing.ball_count,
            stations: stations.len(),
        };
        let film_state = vec![FilmCoefficients::default(); stations.len()];
        let quasi_static = options.balls == BallDynamics::QuasiStatic;
        let outer_mass_kg = if quasi_static {
            bearing.outer_race_mass_kg + bearing.ball_mass_kg * bearing.ball_count as f64
        } else {
            bearing.outer_race_mass_kg
        };
        let thermal = thermal_network(config, ab, &bearing, options.support);
        if options.support == SupportKind::Sfd && film.is_none() {
            return Err(DropError::MissingSection("sfd"));
        }
        let unbalance_cols = rotor
            .unbalances
            .iter()
            .map(|u| (col(dof(u.node, Dof::X)), col(dof(u.node, Dof::Y))))
            .collect();
        let mut system = Self {
            layout,
            support: options.support,
            minv_k: &minv * &rotor.stiffness,
            minv_g: &minv * &rotor.gyroscopic,
            gravity_accel: &minv * rotor.gravity_force_n(),
            gravity_m_s2: rotor.gravity_m_s2,
            unbalance_cols,
            polar_inertia_kg_m2: rotor.polar_inertia_kg_m2(),
            stations,
            clearance_m: ab.radial_clearance_m,
            line_stiffness: line_contact_stiffness(b.width_m, b.young_modulus_pa, b.poisson_ratio),
            damping_s_m: ab.contact_damping_s_m,
            friction: Stribeck {
                static_friction: ab.static_friction,
                dynamic_friction: ab.dynamic_friction,
                steepness_s_m: ab.stribeck_steepness_s_m,
                decay_s_m: ab.stribeck_decay_s_m,
            },
            cage_stiffness_n_m: ab.support_stiffness_n_m,
            sfd_clearance_m: config
                .sfd
                .as_ref()
                .map_or(f64::INFINITY, |f| f.radial_clearance_m),
            housing_stiffness: config.sfd.as_ref().map_or(0.0, |f| {
                line_contact_stiffness(f.length_m, b.young_modulus_pa, b.poisson_ratio)
            }),
            outer_mass_kg,
            bearing,
            film,
            film_mass_scaling_kg: vec![0.0; film_state.len()],
            max_film_mass_scaling_kg: 0.0,
            time_step_s: options.time_step_s,
            film_state,
            thermal,
            fatigue_segments: ab.fatigue_segments,
            bearing_modulus_pa: b.young_modulus_pa,
            ball_race_friction: ab.ball_race_friction,
            initial: Vec::new(),
            acc: DVector::zeros(n),
            settled_balls: None,
            rotor,
        };
        system.initial = system.levitated_state(config, drop)?;
        if quasi_static {
            let y = &system.initial;
            system.settled_balls = Some(
                (0..layout.stations)
                    .flat_map(|b| (0..layout.balls).map(move |j| (b, j)))
                    .map(|(b, j)| system.ball(y, b, j))
                    .collect(),
            );
        }
        Ok(system)
    }

    /// The levitated rotor at the drop speed ([`levitated_full_state`]); races and balls at rest
    /// and unloaded, at ambient temperature.
    fn levitated_state(
        &self,
        config: &MachineConfig,
        drop: &DropConfig,
    ) -> Result<Vec<f64>, DropError> {
        let l = self.layout;
        let (q, qd) = levitated_full_state(config, drop, &self.rotor)?;
        let mut y = vec![0.0; l.len()];
        y[l.q()..l.q() + l.n].copy_from_slice(&q);
        y[l.qd()..l.qd() + l.n].copy_from_slice(&qd);
        y[l.spin_speed()] = crate::model::rpm_to_rad_s(config.rotor.drop_speed_rpm);
        for b in 0..l.stations {
            let s = l.station(b);
            y[s + 11..s + 11 + LUMPS].fill(self.thermal.ambient_c);
        }
        Ok(y)
    }

    /// The state at the instant of power loss.
    pub fn initial_state(&self) -> Vec<f64> {
        self.initial.clone()
    }

    /// Refreshes the damper film coefficients from the outer races' current motion (the slow
    /// rate of the multirate scheme). Does nothing without a damper.
    pub fn update_film(&mut self, y: &[f64]) -> Result<(), DropError> {
        if self.support != SupportKind::Sfd {
            return Ok(());
        }
        let Some(film) = self.film.as_mut() else {
            return Ok(());
        };
        for b in 0..self.stations.len() {
            let s = self.layout.station(b);
            // Past ε = MAX_FILM_ECCENTRICITY the film is evaluated at that eccentricity (same
            // direction); the housing contact then carries the outer race.
            let (x, yy) = (y[s + 6], y[s + 7]);
            let r = x.hypot(yy);
            let limit = MAX_FILM_ECCENTRICITY * self.sfd_clearance_m;
            let scale = if r > limit { limit / r } else { 1.0 };
            let c = film
                .coefficients([x * scale, yy * scale], [y[s + 8], y[s + 9]])
                .map_err(DropError::Film)?;
            // Mass scaling: the outer race relaxes on the film in (m + M_a)/C. Where that is
            // shorter than two steps the explicit step would be unstable; the race's mass is
            // raised to 2 C dt, which leaves motions slower than 1/(2 dt) unchanged.
            let c_max = c.damping_n_s_m[0][0].max(c.damping_n_s_m[1][1]).max(0.0);
            let m_min =
                self.outer_mass_kg + c.added_mass_kg[0][0].min(c.added_mass_kg[1][1]).max(0.0);
            let added = (2.0 * c_max * self.time_step_s - m_min).max(0.0);
            self.film_mass_scaling_kg[b] = added;
            self.max_film_mass_scaling_kg = self.max_film_mass_scaling_kg.max(added);
            self.film_state[b] = c;
        }
        Ok(())
    }

    fn races(&self, y: &[f64], b: usize) -> Races {
        let s = self.layout.station(b);
        Races {
            inner_xy_m: [y[s], y[s + 1]],
            inner_v_m_s: [y[s + 2], y[s + 3]],
            outer_xy_m: [y[s + 6], y[s + 7]],
            outer_v_m_s: [y[s + 8], y[s + 9]],
            cage_angle_rad: y[s + 10],
            cage_speed_rad_s: self.bearing.cage_ratio * y[s + 5],
            thermal: self.thermal.growth(&y[s + 11..s + 11 + LUMPS]),
        }
    }

    /// A quasi-static ball ([`BallBearing::quasi_static_ball`]) from `guess` (its last), to a
    /// residual of 1e-6 of its load.
    fn settle_ball(&self, races: &Races, j: usize, guess: Ball) -> (Ball, BallContact) {
        self.bearing.quasi_static_ball(races, j, guess, 1e-6, 20)
    }

    fn ball(&self, y: &[f64], b: usize, j: usize) -> Ball {
        let i = self.layout.ball(b, j);
        Ball {
            radial_m: y[i],
            axial_m: y[i + 1],
            radial_v_m_s: y[i + 2],
            axial_v_m_s: y[i + 3],
        }
    }

    /// Rotor–inner-race line contact with Stribeck friction (eq. 33-41).
    fn rotor_contact(&self, y: &[f64], b: usize) -> RotorContact {
        let l = self.layout;
        let st = &self.stations[b];
        let s = l.station(b);
        let (xd, yd) = (dof(st.node, Dof::X), dof(st.node, Dof::Y));
        let rel = [y[l.q() + xd] - y[s], y[l.q() + yd] - y[s + 1]];
        let rel_v = [y[l.qd() + xd] - y[s + 2], y[l.qd() + yd] - y[s + 3]];
        let dist = rel[0].hypot(rel[1]);
        let penetration_m = dist - self.clearance_m;
        if penetration_m <= 0.0 || dist == 0.0 {
            return RotorContact::default();
        }
        let nrm = [rel[0] / dist, rel[1] / dist];
        let tan = [-nrm[1], nrm[0]];
        let rate = nrm[0] * rel_v[0] + nrm[1] * rel_v[1];
        let elastic = self.line_stiffness * penetration_m.powf(LINE_EXPONENT);
        let normal = hertz_force_n(
            self.line_stiffness,
            LINE_EXPONENT,
            penetration_m,
            rate,
            self.damping_s_m,
        );
        let slip = tan[0] * rel_v[0] + tan[1] * rel_v[1] + y[l.spin_speed()] * st.journal_radius_m
            - y[s + 5] * self.bearing.bore_radius_m;
        let mu = self.friction.coefficient(slip);
        let friction = mu * normal;
        RotorContact {
            normal_n: normal,
            friction_n: friction,
            slip_m_s: slip,
            on_rotor_n: [
                -normal * nrm[0] - friction * tan[0],
                -normal * nrm[1] - friction * tan[1],
            ],
            torque_on_rotor_n_m: -st.journal_radius_m * friction,
            torque_on_inner_n_m: self.bearing.bore_radius_m * friction,
            friction_power_w: friction * slip,
            whirl_power_w: -friction * (tan[0] * rel_v[0] + tan[1] * rel_v[1]),
            damping_power_w: (normal - elastic) * rate,
        }
    }

    /// Number of bearing stations.
    pub fn station_count(&self) -> usize {
        self.stations.len()
    }

    /// The system's energy by kind, for energy balances. Contact potentials (a few joules at
    /// most) and the balls' tangential motion (carried by the massless cage) are left out.
    pub fn energy(&self, y: &[f64]) -> EnergyTerms {
        let l = self.layout;
        let g = self.gravity_m_s2;
        let q = DVector::from_column_slice(&y[l.q()..l.q() + l.n]);
        let qd = DVector::from_column_slice(&y[l.qd()..l.qd() + l.n]);
        let mut kinetic = 0.5 * qd.dot(&(&self.rotor.mass * &qd));
        let mut potential =
            0.5 * q.dot(&(&self.rotor.stiffness * &q)) - q.dot(&self.rotor.gravity_force_n());
        let mut inner_spin = 0.0;
        for b in 0..l.stations {
            let s = l.station(b);
            inner_spin += 0.5 * self.bearing.inner_race_inertia_kg_m2 * y[s + 5].powi(2);
            kinetic +=
                0.5 * self.bearing.inner_race_mass_kg * (y[s + 2].powi(2) + y[s + 3].powi(2));
            kinetic += 0.5 * self.outer_mass_kg * (y[s + 8].powi(2) + y[s + 9].powi(2));
            potential +=
                g * (self.bearing.inner_race_mass_kg * y[s + 1] + self.outer_mass_kg * y[s + 7]);
            if self.support != SupportKind::Fixed {
                potential += 0.5 * self.cage_stiffness_n_m * (y[s + 6].powi(2) + y[s + 7].powi(2));
            }
            for j in 0..l.balls {
                let i = l.ball(b, j);
                kinetic += 0.5 * self.bearing.ball_mass_kg * (y[i + 2].powi(2) + y[i + 3].powi(2));
            }
        }
        EnergyTerms {
            rotor_spin_j: 0.5 * self.polar_inertia_kg_m2 * y[l.spin_speed()].powi(2),
            inner_spin_j: inner_spin,
            lateral_kinetic_j: kinetic,
            potential_j: potential,
        }
    }

    /// One fresh inner-race fatigue counter per bearing (eq. 56-58), with the S-N curve of
    /// [`SnCurve::AISI_52100_SHEAR`].
    pub fn fatigue_counters(&self) -> Result<Vec<InnerRaceFatigue>, DropError> {
        (0..self.layout.stations)
            .map(|_| {
                InnerRaceFatigue::new(
                    self.fatigue_segments,
                    self.bearing.ball_count,
                    self.bearing.inner_ellipse,
                    self.bearing_modulus_pa,
                    self.thermal.poisson_ratio,
                    self.ball_race_friction,
                    SnCurve::AISI_52100_SHEAR,
                )
                .map_err(|cause| DropError::Fatigue { time_s: 0.0, cause })
            })
            .collect()
    }

    /// Each bearing's energy accumulators at state `y`.
    pub fn bearing_energy(&self, y: &[f64]) -> Vec<BearingEnergy> {
        (0..self.layout.stations)
            .map(|b| {
                let e = self.layout.bearing_energy(b);
                let mut terms = [0.0; BEARING_ENERGY_TERMS];
                terms.copy_from_slice(&y[e..e + BEARING_ENERGY_TERMS]);
                BearingEnergy::from_terms(&terms)
            })
            .collect()
    }

    /// Heat stored in all thermal lumps above ambient.
    pub fn heat_stored_j(&self, y: &[f64]) -> f64 {
        (0..self.layout.stations)
            .map(|b| {
                let s = self.layout.station(b);
                self.thermal.stored_j(&y[s + 11..s + 11 + LUMPS])
            })
            .sum()
    }

    /// Fills a sample of the observables at state `y`.
    pub fn observe(&self, t_s: f64, y: &[f64], out: &mut DropSample) {
        let l = self.layout;
        out.time_s = t_s;
        out.spin_speed_rad_s = y[l.spin_speed()];
        out.spin_angle_rad = y[l.spin_angle()];
        out.dissipated_j
            .copy_from_slice(&y[l.energy()..l.energy() + ENERGY_TERMS]);
        out.bearings.resize_with(l.stations, BearingSample::default);
        for b in 0..l.stations {
            let st = &self.stations[b];
            let s = l.station(b);
            let c = self.rotor_contact(y, b);
            let races = self.races(y, b);
            let o = &mut out.bearings[b];
            let jx = y[l.q() + dof(st.node, Dof::X)];
            let jy = y[l.q() + dof(st.node, Dof::Y)];
            o.journal_xy_m = [jx, jy];
            o.penetration_m = jx.hypot(jy) - self.clearance_m;
            o.contact_force_n = c.normal_n;
            o.friction_force_n = c.friction_n;
            o.slip_m_s = c.slip_m_s;
            o.inner_xy_m = races.inner_xy_m;
            o.inner_speed_rad_s = y[s + 5];
            o.inner_angle_rad = y[s + 4];
            o.outer_xy_m = races.outer_xy_m;
            o.outer_v_m_s = races.outer_v_m_s;
            o.cage_angle_rad = races.cage_angle_rad;
            o.temperatures_c.copy_from_slice(&y[s + 11..s + 11 + LUMPS]);
            o.ball_temperature_rise_c = o.temperatures_c[BALLS] - self.thermal.ambient_c;
            o.thermal_growth_m = [
                races.thermal.inner_m,
                races.thermal.outer_m,
                races.thermal.ball_m,
            ];
            o.ball_inner_loads_n.clear();
            o.ball_inner_angles_rad.clear();
            for j in 0..l.balls {
                let bc = match &self.settled_balls {
                    Some(settled) => {
                        let guess = settled[b * l.balls + j];
                        self.settle_ball(&races, j, guess).1
                    }
                    None => self.bearing.ball_contact(&races, j, &self.ball(y, b, j)),
                };
                o.ball_inner_loads_n.push(bc.inner_load_n);
                o.ball_inner_angles_rad.push(bc.inner_angle_rad);
            }
            o.sfd_force_n = if self.support == SupportKind::Sfd {
                film_damping_force_n(&self.film_state[b], races.outer_v_m_s)
            } else {
                [0.0, 0.0]
            };
        }
    }

    /// The first non-finite entry of a state, named.
    pub fn check_finite(&self, t_s: f64, y: &[f64]) -> Result<(), DropError> {
        match y.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(i) => {
                let l = self.layout;
                let quantity = if i < l.qd() {
                    format!("rotor displacement DOF {i}")
                } else if i < l.spin_angle() {
                    format!("rotor velocity DOF {}", i - l.qd())
                } else if i < l.station(0) {
                    "rotor spin".to_string()
                } else if i < l.energy() {
                    format!(
                        "bearing {} state {}",
                        (i - l.station(0)) / (Layout::RACE + 4 * l.balls),
                        (i - l.station(0)) % (Layout::RACE + 4 * l.balls)
                    )
                } else {
                    "energy accumulator".to_string()
                };
                Err(DropError::NonFinite {
                    time_s: t_s,
                    quantity,
                })
            }
        }
    }
}

impl OdeSystem for DropSystem {
    fn state_len(&self) -> usize {
        self.layout.len()
    }

    fn derivative(&mut self, t_s: f64, y: &[f64], dy: &mut [f64]) {
        let _ = t_s;
        let l = self.layout;
        let n = l.n;
        let omega = y[l.spin_speed()];
        let q = nalgebra::DVectorView::from_slice(&y[l.q()..l.q() + n], n);
        let qd = nalgebra::DVectorView::from_slice(&y[l.qd()..l.qd() + n], n);
        // Rotor: q̈ = M⁻¹(F_g + F_contact + F_unbalance) − M⁻¹K q − Ω M⁻¹G q̇ (eq. 42).
        self.acc.copy_from(&self.gravity_accel);
        self.acc.gemv(-1.0, &self.minv_k, &q, 1.0);
        self.acc.gemv(-omega, &self.minv_g, &qd, 1.0);
        let mut torque_on_rotor = 0.0;
        let mut power = [0.0; ENERGY_TERMS];
        let g = self.gravity_m_s2;
        for b in 0..l.stations {
            // This bearing's share of the dissipation is what it adds to `power`.
            let before = power;
            let s = l.station(b);
            let c = self.rotor_contact(y, b);
            self.acc
                .axpy(c.on_rotor_n[0], &self.stations[b].minv_x, 1.0);
            self.acc
                .axpy(c.on_rotor_n[1], &self.stations[b].minv_y, 1.0);
            torque_on_rotor += c.torque_on_rotor_n_m;
            power[0] += c.friction_power_w;
            power[1] += c.damping_power_w;

            // Balls (eq. 21-27) and their reactions on the races.
            let races = self.races(y, b);
            let (mut f_inner, mut f_outer) = (
                [
                    -c.on_rotor_n[0],
                    -c.on_rotor_n[1] - self.bearing.inner_race_mass_kg * g,
                ],
                [0.0, -self.outer_mass_kg * g],
            );
            let mut axial_on_inner = 0.0;
            for j in 0..l.balls {
                let i = l.ball(b, j);
                let bc =
                    if let Some(guess) = self.settled_balls.as_ref().map(|s| s[b * l.balls + j]) {
                        // Massless: the state's ball stays where it started, unused.
                        let (ball, bc) = self.settle_ball(&races, j, guess);
                        if let Some(settled) = self.settled_balls.as_mut() {
                            settled[b * l.balls + j] = ball;
                        }
                        dy[i..i + 4].fill(0.0);
                        bc
                    } else {
                        let ball = self.ball(y, b, j);
                        let bc = self.bearing.ball_contact(&races, j, &ball);
                        let a = self.bearing.ball_acceleration(&races, &ball, &bc);
                        dy[i] = ball.radial_v_m_s;
                        dy[i + 1] = ball.axial_v_m_s;
                        dy[i + 2] = a[0] - g * bc.azimuth_rad.sin();
                        dy[i + 3] = a[1];
                        bc
                    };
                for k in 0..2 {
                    f_inner[k] += bc.force_on_inner_n[k];
                    f_outer[k] += bc.force_on_outer_n[k];
                }
                axial_on_inner += bc.inner_load_n * bc.inner_angle_rad.sin();
                // Contact damping dissipates (Q − Q_elastic) δ̇ at each contact.
                power[1] += (bc.inner_load_n - bc.inner_elastic_n) * bc.inner_rate_m_s
                    + (bc.outer_load_n - bc.outer_elastic_n) * bc.outer_rate_m_s;
            }
            // Inner race (eq. 25, 32).
            let m_ir = self.bearing.inner_race_mass_kg;
            dy[s] = y[s + 2];
            dy[s + 1] = y[s + 3];
            dy[s + 2] = f_inner[0] / m_ir;
            dy[s + 3] = f_inner[1] / m_ir;
            let radial_load =
                (f_inner[0] + c.on_rotor_n[0]).hypot(f_inner[1] + c.on_rotor_n[1] + m_ir * g);
            let drag = self
                .bearing
                .drag
                .total_n_m(y[s + 5], radial_load, axial_on_inner);
            dy[s + 4] = y[s + 5];
            dy[s + 5] = (c.torque_on_inner_n_m + drag) / self.bearing.inner_race_inertia_kg_m2;
            power[2] += -drag * y[s + 5];
            dy[s + 10] = races.cage_speed_rad_s;
            // Thermal network (eq. 43-48): drag and sliding heat.
            let heat = HeatSources {
                drag_w: -drag * y[s + 5],
                sliding_w: c.friction_power_w,
            };
            power[4] += self.thermal.derivative(
                &y[s + 11..s + 11 + LUMPS],
                &heat,
                &mut dy[s + 11..s + 11 + LUMPS],
            );
            // Outer race: fixed, on the squirrel cage, or on the cage in the damper (eq. 12, 26).
            dy[s + 6] = y[s + 8];
            dy[s + 7] = y[s + 9];
            match self.support {
                SupportKind::Fixed => {
                    dy[s + 6] = 0.0;
                    dy[s + 7] = 0.0;
                    dy[s + 8] = 0.0;
                    dy[s + 9] = 0.0;
                }
                SupportKind::Soft => {
                    dy[s + 8] =
                        (f_outer[0] - self.cage_stiffness_n_m * y[s + 6]) / self.outer_mass_kg;
                    dy[s + 9] =
                        (f_outer[1] - self.cage_stiffness_n_m * y[s + 7]) / self.outer_mass_kg;
                }
                SupportKind::Sfd => {
                    let film = &self.film_state[b];
                    let v = [y[s + 8], y[s + 9]];
                    let f_film = film_damping_force_n(film, v);
                    let f_housing = self.housing_contact_n([y[s + 6], y[s + 7]], v, &mut power[1]);
                    let mut rhs = [0.0; 2];
                    for k in 0..2 {
                        rhs[k] = f_outer[k] - self.cage_stiffness_n_m * y[s + 6 + k]
                            + f_film[k]
                            + f_housing[k];
                    }
                    // (m I + M_a) a = F  (eq. 12, added mass on the left).
                    let m = self.outer_mass_kg + self.film_mass_scaling_kg[b];
                    let a11 = m + film.added_mass_kg[0][0];
                    let a12 = film.added_mass_kg[0][1];
                    let a21 = film.added_mass_kg[1][0];
                    let a22 = m + film.added_mass_kg[1][1];
                    let det = a11 * a22 - a12 * a21;
                    dy[s + 8] = (a22 * rhs[0] - a12 * rhs[1]) / det;
                    dy[s + 9] = (a11 * rhs[1] - a21 * rhs[0]) / det;
                    power[3] -= f_film[0] * v[0] + f_film[1] * v[1];
                }
            }
            let e = l.bearing_energy(b);
            for k in 0..4 {
                dy[e + k] = power[k] - before[k];
            }
            dy[e + 4] = c.whirl_power_w;
        }
        // Rotor spin (eq. 35) and unbalance with its angular-acceleration term.
        let spin_accel = torque_on_rotor / self.polar_inertia_kg_m2;
        let theta = y[l.spin_angle()];
        for (u, (cx, cy)) in self.rotor.unbalances.iter().zip(&self.unbalance_cols) {
            let (s, c) = (theta + u.phase_rad).sin_cos();
            let fx = u.magnitude_kg_m * (omega * omega * c - spin_accel * s);
            let fy = u.magnitude_kg_m * (omega * omega * s + spin_accel * c);
            self.acc.axpy(fx, cx, 1.0);
            self.acc.axpy(fy, cy, 1.0);
        }
        dy[l.q()..l.q() + n].copy_from_slice(&y[l.qd()..l.qd() + n]);
        dy[l.qd()..l.qd() + n].copy_from_slice(self.acc.as_slice());
        dy[l.spin_angle()] = omega;
        dy[l.spin_speed()] = spin_accel;
        dy[l.energy()..l.energy() + ENERGY_TERMS].copy_from_slice(&power);
    }
}

/// Runs a drop from power loss for `options.duration_s`, calling `on_sample` with every logged
/// sample and the events it revealed; `on_sample` returning false stops the run early. Returns
/// the summary and the final state.
pub fn simulate<F>(
    system: &mut DropSystem,
    options: &DropConfig,
    on_sample: F,
) -> Result<(DropSummary, Vec<f64>), DropError>
where
    F: FnMut(&DropSample, &[DropEvent]) -> bool,
{
    let y = system.initial_state();
    simulate_from(system, options, y, on_sample)
}

/// [`simulate`] from a given state instead of the levitated one.
pub fn simulate_from<F>(
    system: &mut DropSystem,
    options: &DropConfig,
    mut y: Vec<f64>,
    mut on_sample: F,
) -> Result<(DropSummary, Vec<f64>), DropError>
where
    F: FnMut(&DropSample, &[DropEvent]) -> bool,
{
    let mut rk = Rk4::new(system.state_len());
    let start_energy = system.energy(&y);
    let dt = options.time_step_s;
    let steps = (options.duration_s / dt).round() as u64;
    let output_every = ((options.output_interval_s / dt).round() as u64).max(1);
    let film_every = ((options.sfd_update_interval_s / dt).round() as u64).max(1);
    let mut tracker = WhirlTracker::new(
        system.station_count(),
        options.duration_s * (1.0 - options.whirl_window_fraction),
    );
    let mut sample = DropSample::default();
    let mut events = Vec::new();
    let mut fatigue: Vec<PhasedFatigue> = system
        .fatigue_counters()?
        .iter()
        .map(PhasedFatigue::new)
        .collect();
    let mut record = |sample: &DropSample, tracker: &WhirlTracker| -> Result<(), DropError> {
        for (i, (f, b)) in fatigue.iter_mut().zip(&sample.bearings).enumerate() {
            f.record(
                tracker.phase(i),
                b.inner_angle_rad,
                b.cage_angle_rad,
                &b.ball_inner_loads_n,
            )
            .map_err(|cause| DropError::Fatigue {
                time_s: sample.time_s,
                cause,
            })?;
        }
        Ok(())
    };
    system.update_film(&y)?;
    system.observe(0.0, &y, &mut sample);
    tracker.push(&sample, &mut events);
    record(&sample, &tracker)?;
    on_sample(&sample, &events);
    let mut taken = 0;
    for step in 1..=steps {
        let t = (step - 1) as f64 * dt;
        if (step - 1) % film_every == 0 && step > 1 {
            system.update_film(&y)?;
        }
        rk.step(system, t, &mut y, dt);
        taken = step;
        if step % output_every == 0 || step == steps {
            let t_now = step as f64 * dt;
            system.check_finite(t_now, &y)?;
            system.observe(t_now, &y, &mut sample);
            events.clear();
            tracker.push(&sample, &mut events);
            record(&sample, &tracker)?;
            if !on_sample(&sample, &events) {
                break;
            }
        }
    }
    let mut summary = tracker.finish(&sample, taken);
    summary.outer_race_mass_scaling_kg = system.max_film_mass_scaling_kg;
    summary.set_fatigue(fatigue.iter().map(PhasedFatigue::finish).collect());
    summary.energy = Some(EnergyBalance::new(
        &start_energy,
        &system.energy(&y),
        system.bearing_energy(&y),
    ));
    Ok((summary, y))
}
