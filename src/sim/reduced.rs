//! The reduced real-time model of the machine (DESIGN.md, "Two models, one contract"): the
//! high-fidelity drop of [`crate::sim::drop`] in a form that steps at kHz rates, plus the magnetic
//! bearings that levitate the rotor until power goes.
//!
//! - Rotor: Craig–Bampton reduction ([`ReducedRotor`]) with the auxiliary-bearing and
//!   magnetic-bearing nodes as boundary, gyroscopic coupling (eq. 42), unbalance, gravity, spin.
//! - Auxiliary bearing: the inner race a body of its own in the plane (eq. 25 with its mass),
//!   between the rotor–inner-race line contact (eq. 36, Hunt–Crossley damping) and the
//!   quasi-static ball set ([`BallSetRows`]: the balls' radial load for the races' offset, their
//!   contact damping (eq. 23-24) as the offset changes and as the load zone turns against the
//!   cage). Its mode on the two contacts (6-9 kHz at drop loads) sets the substep in contact,
//!   about three a cycle: stable, the ringing an impact leaves damped by RK4 as well as by the
//!   contacts, the whirl it carries converged.
//! - Friction: the Stribeck law (eq. 39-41) on the slip of journal over inner race (eq. 41).
//!   Near stick its slope makes the slip relax in well under a microsecond, so the friction
//!   coefficient of a substep is solved implicitly: F = F_N μ(v + h a − h F/m_slip), with m_slip
//!   the slip's effective mass (journal, inner race, rotor spin and inner-race spin), and held
//!   over the substep. The inner race's spin (eq. 32) then advances with the substep's mean
//!   friction and its drag torque (eq. 28-31).
//! - Outer race: fixed, on its squirrel cage, or on the cage in the damper, with the film from the
//!   FE-built coefficient table ([`SfdTable`], eq. 9-12) and the housing contact past the film.
//!   Its mass with the added mass is small next to the film damping and the contact stiffness,
//!   so it advances by a linearly implicit step (springs by the trapezoidal rule, the film's
//!   damping implicit).
//! - Thermal network (eq. 43-48) at its own, slower rate on the mean heat of the interval.
//! - Magnetic bearings ([`crate::model::amb`]), their bus and the spindle drive, held over a step
//!   (the digital controller's zero-order hold).
//!
//! The step is `state + inputs → state + outputs`: allocation-free, deterministic, and without
//! I/O; its scratch buffers live in the model and carry nothing between steps.

use std::f64::consts::TAU;

use nalgebra::{DMatrix, DVector};

use crate::config::AmbParams;
use crate::config::{MachineConfig, SupportKind};
use crate::model::amb::{AxisInput, AxisState, Bus};
use crate::model::ball_bearing::{BallBearing, BallSetSample, BallSetTable, DragTorque};
use crate::model::contact::{LINE_EXPONENT, Stribeck, hertz_force_n, line_contact_stiffness};
use crate::model::rotor::reduced::{ReducedRotor, ReductionError};
use crate::model::rotor::{Dof, Rotor, dof};
use crate::model::sfd::{FilmCoefficients, MAX_FILM_ECCENTRICITY, SfdError, SfdTable};
use crate::model::thermal::{BALLS, HeatSources, LUMPS, ThermalNetwork};
use crate::sim::drop::thermal_network;
use crate::sim::trace::{DropSample, ENERGY_TERMS, EnergyTerms};

/// Bearings of each kind the reduced model has (the paper's machine: two of each).
pub const BEARINGS: usize = 2;

/// ω_max·h of the free rotor's RK4 substep (RK4 is stable to 2.78).
const FREE_STABILITY_PRODUCT: f64 = 2.0;

/// ω·h of the inner race's mode (at the static load rating) in an RK4 substep in contact:
/// within RK4's stability limit of 2√2, about 3 substeps a cycle. The ringing an impact leaves
/// in the race is damped by RK4 rather than resolved (the first impacts' peak force 7% low);
/// the whirl is carried: on the soft support a substep a quarter as long moves the medians of
/// eight drops by under 2% (tests/physics/reduced_drop.rs).
const INNER_STABILITY_PRODUCT: f64 = 2.0;

/// Errors of building the reduced model.
#[derive(Debug, thiserror::Error)]
pub enum ReducedError {
    /// The configuration lacks a section.
    #[error("the configuration has no [{0}] section, which the real-time model needs")]
    MissingSection(&'static str),
    /// Not two bearings of a kind.
    #[error("{key} lists {found} bearings; the real-time model needs exactly {BEARINGS}")]
    BearingCount {
        /// The key.
        key: &'static str,
        /// How many there are.
        found: usize,
    },
    /// The reduction failed.
    #[error("reducing the rotor: {0}")]
    Reduction(#[from] ReductionError),
    /// A matrix is singular.
    #[error("the reduced rotor's {0} matrix is singular")]
    Singular(&'static str),
    /// The damper table could not be built.
    #[error("squeeze film damper table: {0}")]
    Sfd(#[from] SfdError),
    /// The state became non-finite.
    #[error(
        "the real-time model's {quantity} of the {body} became non-finite at t = {time_s:.6} s"
    )]
    NonFinite {
        /// Which quantity.
        quantity: &'static str,
        /// Whose.
        body: Body,
        /// Simulated time.
        time_s: f64,
    },
    /// A journal went deeper into its bearing than any drop can ([`Options::max_penetration_m`]).
    #[error(
        "the real-time model's penetration |journal| - clearance of the {body} reached \
         {:.3} mm, beyond rt.max_penetration_m = {:.3} mm, at t = {time_s:.6} s (a runaway)",
        penetration_m * 1e3,
        limit_m * 1e3
    )]
    Penetration {
        /// The auxiliary bearing.
        body: Body,
        /// The penetration reached.
        penetration_m: f64,
        /// The limit.
        limit_m: f64,
        /// Simulated time.
        time_s: f64,
    },
}

/// A body of the real-time model, as its faults name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// The rotor.
    Rotor,
    /// An auxiliary bearing (inner race, balls, thermal network), by index.
    AuxiliaryBearing(usize),
    /// An auxiliary bearing's outer race, by index.
    OuterRace(usize),
    /// A magnetic bearing, by index.
    MagneticBearing(usize),
    /// The magnetic bearings' DC bus.
    Bus,
}

impl Body {
    /// The bearing index, for the bodies that have one.
    pub fn bearing(self) -> Option<usize> {
        match self {
            Body::AuxiliaryBearing(b) | Body::OuterRace(b) | Body::MagneticBearing(b) => Some(b),
            Body::Rotor | Body::Bus => None,
        }
    }
}

impl std::fmt::Display for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let letter = |b: usize| ["A", "B"].get(b).copied().unwrap_or("?");
        match *self {
            Body::Rotor => f.write_str("rotor"),
            Body::AuxiliaryBearing(b) => write!(f, "auxiliary bearing {}", letter(b)),
            Body::OuterRace(b) => write!(f, "outer race of auxiliary bearing {}", letter(b)),
            Body::MagneticBearing(b) => write!(f, "magnetic bearing {}", letter(b)),
            Body::Bus => f.write_str("DC bus"),
        }
    }
}

impl ReducedError {
    /// The body a fault of the running model names (`None` for errors of building it).
    pub fn body(&self) -> Option<Body> {
        match self {
            ReducedError::NonFinite { body, .. } | ReducedError::Penetration { body, .. } => {
                Some(*body)
            }
            _ => None,
        }
    }
}

/// The quasi-static ball set ([`BallSetTable`]) at evenly spaced inner-race speeds (the balls'
/// centrifugal force softens the set as the cage speeds up), interpolated linearly in speed:
/// the radial load between the inner and outer races for the inner race's offset, with the
/// balls' contact damping as the offset changes and as the load zone turns against the cage.
#[derive(Debug, Clone, PartialEq)]
pub struct BallSetRows {
    speed_step_rad_s: f64,
    rows: Vec<BallSetTable>,
}

impl BallSetRows {
    /// Tables up to 200 µm at `rows` speeds from 0 to `max_speed_rad_s` (held beyond).
    pub fn new(bearing: &BallBearing, max_speed_rad_s: f64, rows: usize) -> Self {
        let rows = rows.max(2);
        let speed_step_rad_s = max_speed_rad_s / (rows - 1) as f64;
        let rows = (0..rows)
            .map(|k| bearing.ball_set_table(200e-6, 101, 2, k as f64 * speed_step_rad_s))
            .collect();
        Self {
            speed_step_rad_s,
            rows,
        }
    }

    /// The ball set at offset `deflection_m` with the inner race at `inner_speed_rad_s`; the load
    /// never negative (where the balls' centrifugal wedging leaves the table below zero near no
    /// offset, the races carry nothing, and nothing stiffens them).
    pub fn at(&self, deflection_m: f64, inner_speed_rad_s: f64) -> BallSetSample {
        let last = self.rows.len() - 1;
        let x = (inner_speed_rad_s.abs() / self.speed_step_rad_s).min(last as f64);
        let k = (x as usize).min(last - 1);
        let f = x - k as f64;
        let (a, b) = (
            self.rows[k].sample(deflection_m),
            self.rows[k + 1].sample(deflection_m),
        );
        let mix = |p: f64, q: f64| p + (q - p) * f;
        let force_n = mix(a.force_n, b.force_n);
        BallSetSample {
            force_n: force_n.max(0.0),
            stiffness_n_m: if force_n > 0.0 {
                mix(a.stiffness_n_m, b.stiffness_n_m)
            } else {
                0.0
            },
            radial_damping_n_s_m: mix(a.radial_damping_n_s_m, b.radial_damping_n_s_m),
            rolling_damping_n_m_s: mix(a.rolling_damping_n_m_s, b.rolling_damping_n_m_s),
            axial_n: mix(a.axial_n, b.axial_n),
        }
    }
}

/// The controller-side inputs of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Mains power present (bus charged, drive powered).
    pub powered: bool,
    /// Amplifiers enabled by the controller.
    pub amplifiers_enabled: bool,
    /// The levitating position loop enabled.
    pub levitation_enabled: bool,
    /// The spindle drive enabled.
    pub drive_enabled: bool,
    /// The drive's speed setpoint.
    pub speed_setpoint_rad_s: f64,
    /// The spindle brake applied (a torque against the spin, with or without power).
    pub brake: bool,
}

impl Inputs {
    /// No power, nothing enabled, no brake: the offline drop's inputs.
    pub const UNPOWERED: Inputs = Inputs {
        powered: false,
        amplifiers_enabled: false,
        levitation_enabled: false,
        drive_enabled: false,
        speed_setpoint_rad_s: 0.0,
        brake: false,
    };
}

/// One auxiliary bearing's state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BearingState {
    /// Inner-race spin speed.
    pub inner_speed_rad_s: f64,
    /// Inner-race rotation angle, wrapped to [0, 2π).
    pub inner_angle_rad: f64,
    /// Cage angle (ball 0's azimuth, as [`crate::model::ball_bearing::Races`]), wrapped to
    /// [0, 2π): the cage turns at its kinematic ratio of the inner race's speed, the outer race
    /// not spinning.
    pub cage_angle_rad: f64,
    /// Inner-race centre.
    pub inner_xy_m: [f64; 2],
    /// Inner-race velocity.
    pub inner_v_m_s: [f64; 2],
    /// Outer-race centre.
    pub outer_xy_m: [f64; 2],
    /// Outer-race velocity.
    pub outer_v_m_s: [f64; 2],
    /// Thermal lumps (eq. 48).
    pub temperatures_c: [f64; LUMPS],
    /// Heat (drag, sliding) into the network since its last update.
    pub heat_j: [f64; 2],
}

/// The reduced model's whole state.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Simulated time.
    pub time_s: f64,
    /// Steps taken.
    pub step: u64,
    /// Reduced coordinates p, then their velocities.
    pub rotor: Vec<f64>,
    /// Rotor spin angle, wrapped to [0, 2π).
    pub spin_angle_rad: f64,
    /// Rotor spin speed.
    pub spin_speed_rad_s: f64,
    /// Each auxiliary bearing.
    pub bearings: [BearingState; BEARINGS],
    /// Each magnetic bearing's x and y axis.
    pub amb: [[AxisState; 2]; BEARINGS],
    /// The DC bus.
    pub bus: Bus,
    /// Steps since the thermal network's last update.
    pub thermal_steps: u32,
    /// Energy dissipated so far, as the high-fidelity drop counts it: the rotor contacts'
    /// friction, contact damping (the line contacts', the ball sets', the housing contacts'),
    /// the drag torques, the damper films; and the heat the thermal networks have lost to
    /// ambient.
    pub dissipated_j: [f64; ENERGY_TERMS],
}

/// One auxiliary bearing's outputs of a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BearingOutput {
    /// Journal centre.
    pub journal_xy_m: [f64; 2],
    /// |journal| − clearance (the paper's penetration).
    pub penetration_m: f64,
    /// Normal force of the rotor–inner-race contact.
    pub contact_force_n: f64,
    /// Friction force at that contact.
    pub friction_force_n: f64,
    /// Largest normal force over the step's substeps.
    pub peak_contact_force_n: f64,
    /// Slip velocity (eq. 41) at the end of the step.
    pub slip_m_s: f64,
    /// Damper film force F_s − C v on the outer race.
    pub sfd_force_n: [f64; 2],
    /// The inner race's centre from the outer race's at the end of the step (the ball set's
    /// deflection): each ball's load follows from its projection.
    pub inner_offset_m: [f64; 2],
}

/// Outputs of a step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// Each auxiliary bearing.
    pub bearings: [BearingOutput; BEARINGS],
    /// Journal displacement at each magnetic bearing (the sensor reading).
    pub amb_xy_m: [[f64; 2]; BEARINGS],
    /// Each magnetic bearing's force on the rotor.
    pub amb_force_n: [[f64; 2]; BEARINGS],
    /// Power-good of the bus.
    pub power_good: bool,
    /// Substeps taken.
    pub substeps: u32,
}

/// Constants of one auxiliary bearing station.
#[derive(Debug, Clone)]
struct Station {
    /// Reduced coordinates of the journal's x and y.
    ix: usize,
    iy: usize,
    /// Inverse reduced mass, block of the journal's x and y.
    minv_block: [[f64; 2]; 2],
}

/// Forces held over a substep.
#[derive(Debug, Clone, Copy, Default)]
struct Held {
    outer_xy_m: [[f64; 2]; BEARINGS],
    outer_v_m_s: [[f64; 2]; BEARINGS],
    friction_coefficient: [f64; BEARINGS],
    inner_speed_rad_s: [f64; BEARINGS],
    drag_n_m: [f64; BEARINGS],
    amb_force_n: [[f64; 2]; BEARINGS],
    drive_torque_n_m: f64,
}

/// The assembled reduced model.
pub struct ReducedModel {
    n: usize,
    /// Column-major n × 3n [−M⁻¹K | −M⁻¹G | M⁻¹], applied to w = [p; Ω ṗ; f] (f the generalized
    /// forces of contacts, magnetic bearings and unbalance) column by column, so the inner loop
    /// runs over independent rows and vectorizes.
    system: Vec<f64>,
    reduced_stiffness: DMatrix<f64>,
    gravity_accel: DVector<f64>,
    gravity_m_s2: f64,
    /// Reduced coordinates of each magnetic bearing's x and y.
    amb_dofs: [[usize; 2]; BEARINGS],
    amb: AmbParams,
    /// Each unbalance.
    unbalances: Vec<Unbalance>,
    polar_inertia_kg_m2: f64,
    stations: [Station; BEARINGS],
    clearance_m: f64,
    journal_radius_m: f64,
    bore_radius_m: f64,
    inner_inertia_kg_m2: f64,
    cage_ratio: f64,
    drag: DragTorque,
    balls: BallSetRows,
    /// Line-contact constant K of eq. 36.
    line_stiffness: f64,
    inner_mass_kg: f64,
    damping_s_m: f64,
    friction: Stribeck,
    support: SupportKind,
    cage_stiffness_n_m: f64,
    /// Outer race with the balls it carries.
    outer_mass_kg: f64,
    film: Option<SfdTable>,
    fluid_inertia: bool,
    sfd_clearance_m: f64,
    housing_stiffness: f64,
    thermal: ThermalNetwork,
    thermal_every_steps: u32,
    step_s: f64,
    max_penetration_m: f64,
    free_substeps: u32,
    contact_substeps: u32,
    drive_torque_n_m: f64,
    drive_gain_n_m_s: f64,
    brake_torque_n_m: f64,
    transform: DMatrix<f64>,
    /// Full-model DOF of each boundary coordinate.
    boundary_full_dofs: Vec<usize>,
    reduced_mass: DMatrix<f64>,
    // Scratch of the RK4 substep (no state carried between steps).
    y0: Vec<f64>,
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
    w: Vec<f64>,
    flows: [[Flows; BEARINGS]; 4],
}

/// One unbalance: its generalized force directions Tᵀe_x, Tᵀe_y, magnitude and phase.
#[derive(Debug, Clone)]
struct Unbalance {
    force_x: Vec<f64>,
    force_y: Vec<f64>,
    magnitude_kg_m: f64,
    cos_phase: f64,
    sin_phase: f64,
}

/// Options of the reduced model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Outer-race support.
    pub support: SupportKind,
    /// The step (1/rate).
    pub step_s: f64,
    /// Longest substep in contact.
    pub contact_substep_s: f64,
    /// Kept fixed-interface modes.
    pub kept_modes: usize,
    /// Thermal update interval.
    pub thermal_interval_s: f64,
    /// Largest penetration before the step fails as runaway ([`ReducedError::Penetration`]).
    pub max_penetration_m: f64,
}

impl Options {
    /// The options of a configuration's `[rt]` section (support from `[rt]`, else `[drop]`, else
    /// the squirrel cage alone).
    pub fn from_config(config: &MachineConfig) -> Self {
        let rt = &config.rt;
        Self {
            support: rt
                .support
                .or(config.drop.as_ref().map(|d| d.support))
                .unwrap_or(SupportKind::Soft),
            step_s: rt.step_s(),
            contact_substep_s: rt.contact_substep_s,
            kept_modes: rt.kept_modes,
            thermal_interval_s: rt.thermal_interval_s,
            max_penetration_m: rt.max_penetration_m,
        }
    }
}

fn two<T: Copy>(v: &[T], key: &'static str) -> Result<[T; BEARINGS], ReducedError> {
    v.try_into().map_err(|_| ReducedError::BearingCount {
        key,
        found: v.len(),
    })
}

impl ReducedModel {
    /// Builds the model of a validated configuration (the damper table is computed here, which
    /// takes a moment: do it before the real-time loop starts).
    pub fn new(config: &MachineConfig, options: &Options) -> Result<Self, ReducedError> {
        let ab = config
            .auxiliary_bearing
            .as_ref()
            .ok_or(ReducedError::MissingSection("auxiliary_bearing"))?;
        let amb = config
            .amb
            .as_ref()
            .ok_or(ReducedError::MissingSection("amb"))?;
        let rotor = Rotor::from_config(&config.rotor);
        let ab_nodes =
            two(&ab.positions_m, "auxiliary_bearing.positions_m")?.map(|z| rotor.nearest_node(z));
        let amb_nodes = two(&amb.positions_m, "amb.positions_m")?.map(|z| rotor.nearest_node(z));
        let boundary = [ab_nodes[0], ab_nodes[1], amb_nodes[0], amb_nodes[1]];
        let red = ReducedRotor::craig_bampton(&rotor, &boundary, options.kept_modes)?;
        let n = red.dof_count();
        let minv = red
            .mass
            .clone()
            .cholesky()
            .ok_or(ReducedError::Singular("mass"))?
            .inverse();
        let minv_k = &minv * &red.stiffness;
        let minv_g = &minv * &red.gyroscopic;
        let mut system = Vec::with_capacity(3 * n * n);
        for j in 0..n {
            system.extend((0..n).map(|i| -minv_k[(i, j)]));
        }
        for j in 0..n {
            system.extend((0..n).map(|i| -minv_g[(i, j)]));
        }
        for j in 0..n {
            system.extend((0..n).map(|i| minv[(i, j)]));
        }
        let station = |k: usize| {
            let (ix, iy) = (red.boundary_dof(k, Dof::X), red.boundary_dof(k, Dof::Y));
            Station {
                ix,
                iy,
                minv_block: [
                    [minv[(ix, ix)], minv[(ix, iy)]],
                    [minv[(iy, ix)], minv[(iy, iy)]],
                ],
            }
        };
        let amb_dofs = [2, 3].map(|k| [red.boundary_dof(k, Dof::X), red.boundary_dof(k, Dof::Y)]);
        let tt = red.transform.transpose();
        let unbalances = rotor
            .unbalances
            .iter()
            .map(|u| {
                let col = |d: Dof| tt.column(dof(u.node, d)).iter().copied().collect();
                Unbalance {
                    force_x: col(Dof::X),
                    force_y: col(Dof::Y),
                    magnitude_kg_m: u.magnitude_kg_m,
                    cos_phase: u.phase_rad.cos(),
                    sin_phase: u.phase_rad.sin(),
                }
            })
            .collect();
        let bearing = BallBearing::from_config(ab);
        let b = &ab.bearing;
        let line_stiffness = line_contact_stiffness(b.width_m, b.young_modulus_pa, b.poisson_ratio);
        let top_speed_rad_s = top_inner_speed_rad_s(config, ab, &bearing);
        let balls = BallSetRows::new(&bearing, top_speed_rad_s, 9);
        let film = match (options.support, &config.sfd) {
            (SupportKind::Sfd, Some(cfg)) => Some(SfdTable::from_config(cfg)?.0),
            (SupportKind::Sfd, None) => return Err(ReducedError::MissingSection("sfd")),
            _ => None,
        };
        let thermal = thermal_network(config, ab, &bearing, options.support);
        // The free rotor's fastest mode sets the substep out of contact.
        let omega_max = highest_frequency_rad_s(&red.mass, &red.stiffness)?;
        let free_substeps =
            ((options.step_s * omega_max / FREE_STABILITY_PRODUCT).ceil() as u32).max(1);
        // In contact, the inner race's mode on its two contacts, at the bearing's static load
        // rating, sets it (or the configured longest substep, if shorter).
        let inner_rad_s = inner_race_frequency_rad_s(
            &balls,
            line_stiffness,
            ab.static_load_rating_n,
            bearing.inner_race_mass_kg,
        );
        let contact_substeps = ((options.step_s / options.contact_substep_s).ceil() as u32)
            .max((options.step_s * inner_rad_s / INNER_STABILITY_PRODUCT).ceil() as u32)
            .max(free_substeps);
        let stations = [station(0), station(1)];
        // Rotor coordinates and velocities, spin angle and speed, each inner race's x, y, ẋ, ẏ.
        let state_len = 2 * n + 2 + 4 * BEARINGS;
        Ok(Self {
            n,
            gravity_accel: &minv * &red.gravity_force_n,
            system,
            reduced_stiffness: red.stiffness.clone(),
            gravity_m_s2: rotor.gravity_m_s2,
            amb_dofs,
            amb: amb.params,
            unbalances,
            polar_inertia_kg_m2: rotor.polar_inertia_kg_m2(),
            stations,
            clearance_m: ab.radial_clearance_m,
            journal_radius_m: b.bore_diameter_m / 2.0 - ab.radial_clearance_m,
            bore_radius_m: bearing.bore_radius_m,
            inner_inertia_kg_m2: bearing.inner_race_inertia_kg_m2,
            cage_ratio: bearing.cage_ratio,
            drag: bearing.drag,
            balls,
            line_stiffness,
            inner_mass_kg: bearing.inner_race_mass_kg,
            damping_s_m: ab.contact_damping_s_m,
            friction: Stribeck {
                static_friction: ab.static_friction,
                dynamic_friction: ab.dynamic_friction,
                steepness_s_m: ab.stribeck_steepness_s_m,
                decay_s_m: ab.stribeck_decay_s_m,
            },
            support: options.support,
            cage_stiffness_n_m: ab.support_stiffness_n_m,
            outer_mass_kg: bearing.outer_race_mass_kg
                + bearing.ball_mass_kg * bearing.ball_count as f64,
            fluid_inertia: config.sfd.as_ref().is_some_and(|s| s.fluid_inertia),
            film,
            sfd_clearance_m: config
                .sfd
                .as_ref()
                .map_or(f64::INFINITY, |f| f.radial_clearance_m),
            housing_stiffness: config.sfd.as_ref().map_or(0.0, |f| {
                line_contact_stiffness(f.length_m, b.young_modulus_pa, b.poisson_ratio)
            }),
            thermal,
            max_penetration_m: options.max_penetration_m,
            thermal_every_steps: ((options.thermal_interval_s / options.step_s).round() as u32)
                .max(1),
            step_s: options.step_s,
            free_substeps,
            contact_substeps,
            drive_torque_n_m: config.rt.drive_torque_n_m,
            drive_gain_n_m_s: config.rt.drive_gain_n_m_s,
            brake_torque_n_m: config.rt.brake_torque_n_m,
            transform: red.transform.clone(),
            boundary_full_dofs: boundary
                .iter()
                .flat_map(|&node| [dof(node, Dof::X), dof(node, Dof::Y)])
                .collect(),
            reduced_mass: red.mass.clone(),
            y0: vec![0.0; state_len],
            k: std::array::from_fn(|_| vec![0.0; state_len]),
            stage: vec![0.0; state_len],
            w: vec![0.0; 3 * n],
            flows: [[Flows::default(); BEARINGS]; 4],
        })
    }

    /// Number of reduced rotor coordinates.
    pub fn dof_count(&self) -> usize {
        self.n
    }

    /// Substeps per step out of contact and in contact.
    pub fn substeps(&self) -> (u32, u32) {
        (self.free_substeps, self.contact_substeps)
    }

    /// The step.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// The auxiliary bearings' radial clearance.
    pub fn clearance_m(&self) -> f64 {
        self.clearance_m
    }

    /// Ambient temperature of the thermal network.
    pub fn ambient_c(&self) -> f64 {
        self.thermal.ambient_c
    }

    /// The rotor levitated at `speed_rad_s`: its static deflection with the magnetic-bearing
    /// nodes held at the centre, the bearings' currents carrying its weight (through the
    /// integrators, as in steady levitation), and the geometric centre on its unbalance orbit.
    pub fn levitated(&self, speed_rad_s: f64) -> Result<State, ReducedError> {
        let n = self.n;
        let held: Vec<usize> = self.amb_dofs.iter().flatten().copied().collect();
        let free: Vec<usize> = (0..n).filter(|d| !held.contains(d)).collect();
        let stiffness = &self.reduced_stiffness;
        let gravity = &self.reduced_mass * &self.gravity_accel;
        let k_free = DMatrix::from_fn(free.len(), free.len(), |i, j| stiffness[(free[i], free[j])]);
        let f_free = DVector::from_fn(free.len(), |i, _| gravity[free[i]]);
        let p_free = k_free
            .lu()
            .solve(&f_free)
            .ok_or(ReducedError::Singular("stiffness"))?;
        let mut p = DVector::zeros(n);
        for (i, &d) in free.iter().enumerate() {
            p[d] = p_free[i];
        }
        // The bearing forces that hold it there: F_amb = K p − F_g at the held coordinates.
        let holding = stiffness * &p - &gravity;
        let mut state = self.at_rest(speed_rad_s);
        state.rotor[..n].copy_from_slice(p.as_slice());
        for (a, dofs) in self.amb_dofs.iter().enumerate() {
            for (axis, &d) in dofs.iter().enumerate() {
                let current = holding[d] / self.amb.current_gain_n_a;
                state.amb[a][axis] = AxisState {
                    current_a: current,
                    integral_m_s: -current / self.amb.ki_a_m_s.max(f64::MIN_POSITIVE),
                    bias_deficit: 0.0,
                };
            }
        }
        self.add_unbalance_orbit(&mut state);
        Ok(state)
    }

    /// The state of a full rotor state (q, q̇ of the high-fidelity model): the boundary
    /// coordinates (physical) taken as they are, the modal amplitudes fitted to the rest in the
    /// mass norm. Bearings unpowered, races at rest: the high-fidelity drop's start.
    pub fn from_full(
        &self,
        full_mass: &DMatrix<f64>,
        q: &[f64],
        qd: &[f64],
        spin_speed_rad_s: f64,
    ) -> State {
        let n = self.n;
        let nb = 4 * BEARINGS;
        let t_b = self.transform.columns(0, nb);
        let t_m = self.transform.columns(nb, n - nb);
        let normal = t_m.transpose() * full_mass * t_m;
        let fit = |v: &[f64]| {
            let v = DVector::from_column_slice(v);
            let boundary = DVector::from_fn(nb, |i, _| v[self.boundary_full_dofs[i]]);
            let rest = &v - t_b * &boundary;
            let modal = normal
                .clone()
                .lu()
                .solve(&(t_m.transpose() * full_mass * rest))
                .unwrap_or_else(|| DVector::zeros(n - nb));
            (boundary, modal)
        };
        let mut state = self.at_rest(spin_speed_rad_s);
        for (offset, v) in [(0, q), (n, qd)] {
            let (boundary, modal) = fit(v);
            state.rotor[offset..offset + nb].copy_from_slice(boundary.as_slice());
            state.rotor[offset + nb..offset + n].copy_from_slice(modal.as_slice());
        }
        state.bus.powered = false;
        state.bus.voltage_v = 0.0;
        for axis in state.amb.iter_mut().flatten() {
            axis.bias_deficit = 1.0;
        }
        state
    }

    fn at_rest(&self, speed_rad_s: f64) -> State {
        State {
            time_s: 0.0,
            step: 0,
            rotor: vec![0.0; 2 * self.n],
            spin_angle_rad: 0.0,
            spin_speed_rad_s: speed_rad_s,
            bearings: [BearingState {
                temperatures_c: [self.thermal.ambient_c; LUMPS],
                ..BearingState::default()
            }; BEARINGS],
            amb: [[AxisState::default(); 2]; BEARINGS],
            bus: Bus::charged(&self.amb),
            thermal_steps: 0,
            dissipated_j: [0.0; ENERGY_TERMS],
        }
    }

    /// A levitated rotor spins about its mass centre: the geometric centre orbits it at e = U/m.
    fn add_unbalance_orbit(&self, state: &mut State) {
        let mass = self.rotor_mass_kg();
        let n = self.n;
        let omega = state.spin_speed_rad_s;
        for u in &self.unbalances {
            let e = u.magnitude_kg_m / mass;
            let (s, c) = (u.sin_phase, u.cos_phase);
            // A rigid translation in reduced coordinates: T p = translation; boundary DOFs are
            // physical and the static shapes of a rigid motion reproduce it.
            for k in 0..BEARINGS * 2 {
                let (ix, iy) = (2 * k, 2 * k + 1);
                state.rotor[ix] -= e * c;
                state.rotor[iy] -= e * s;
                state.rotor[n + ix] += e * omega * s;
                state.rotor[n + iy] -= e * omega * c;
            }
        }
    }

    fn rotor_mass_kg(&self) -> f64 {
        // Mass in a rigid x translation: 1ᵀ M 1 over the x coordinates of the boundary (the
        // static shapes carry the interior).
        let mut one = DVector::zeros(self.n);
        for k in 0..BEARINGS * 2 {
            one[2 * k] = 1.0;
        }
        one.dot(&(&self.reduced_mass * &one))
    }

    /// Observables of a state (no side effects).
    pub fn journal_xy_m(&self, state: &State, b: usize) -> [f64; 2] {
        let st = &self.stations[b];
        [state.rotor[st.ix], state.rotor[st.iy]]
    }

    /// Advances `state` by one step under `inputs`, filling `out`. Allocation-free. Fails on a
    /// non-finite state or a penetration past the limit, before the step (a state set from
    /// outside, refused before the step spreads a fault from the body it is in to the others)
    /// or after it.
    pub fn step(
        &mut self,
        state: &mut State,
        inputs: &Inputs,
        out: &mut Outputs,
    ) -> Result<(), ReducedError> {
        self.check_state(state)?;
        let n = self.n;
        let dt = self.step_s;
        // The bus, the drive and the magnetic bearings, held over the step.
        state.bus.powered = inputs.powered;
        state.bus.step(&self.amb, dt);
        let mut held = Held::default();
        let driving = inputs.amplifiers_enabled && inputs.levitation_enabled;
        for a in 0..BEARINGS {
            for axis in 0..2 {
                let d = self.amb_dofs[a][axis];
                let input = AxisInput {
                    position_m: state.rotor[d],
                    velocity_m_s: state.rotor[n + d],
                    amplifier_enabled: driving,
                };
                held.amb_force_n[a][axis] =
                    self.amb
                        .step_axis(&mut state.amb[a][axis], &input, &state.bus, 0.0, dt);
                out.amb_xy_m[a][axis] = input.position_m;
            }
        }
        out.amb_force_n = held.amb_force_n;
        out.power_good = state.bus.power_good(&self.amb);
        held.drive_torque_n_m = if inputs.powered && inputs.drive_enabled {
            (self.drive_gain_n_m_s * (inputs.speed_setpoint_rad_s - state.spin_speed_rad_s))
                .clamp(-self.drive_torque_n_m, self.drive_torque_n_m)
        } else {
            0.0
        };
        if inputs.brake {
            // Faded in below 1 rad/s so that the brake holds the rotor instead of reversing it.
            let fade = (state.spin_speed_rad_s / 1.0).clamp(-1.0, 1.0);
            held.drive_torque_n_m -= self.brake_torque_n_m * fade;
        }
        // Substeps: fine where a journal is in contact or may reach it within the step, or an
        // inner race rings on its ball set beyond the contact substep's ω·h.
        // The ball sets at the step's start, for the check and the drag torques.
        let balls: [BallSetForce; BEARINGS] = std::array::from_fn(|b| {
            let bs = &state.bearings[b];
            self.ball_set(
                bs.inner_xy_m,
                bs.inner_v_m_s,
                bs.outer_xy_m,
                bs.outer_v_m_s,
                bs.inner_speed_rad_s,
            )
        });
        let free_h = dt / self.free_substeps as f64;
        let near = (0..BEARINGS).any(|b| {
            let (g, closing) = self.gap_and_closing(state, b);
            g + 2.0 * closing.max(0.0) * dt > -1e-6
                || balls[b].stiffness_n_m * free_h * free_h
                    > INNER_STABILITY_PRODUCT.powi(2) * self.inner_mass_kg
        });
        let substeps = if near {
            self.contact_substeps
        } else {
            self.free_substeps
        };
        let h = dt / substeps as f64;
        // Drag torques (eq. 28-31) at the step's start on the ball set's load, held over it.
        for (b, balls) in balls.iter().enumerate() {
            held.drag_n_m[b] = self.drag.total_n_m(
                state.bearings[b].inner_speed_rad_s,
                balls.load_n,
                balls.axial_n,
            );
        }
        out.bearings = [BearingOutput::default(); BEARINGS];
        for _ in 0..substeps {
            self.substep(state, &mut held, h, out);
        }
        out.substeps = substeps;
        state.spin_angle_rad = state.spin_angle_rad.rem_euclid(std::f64::consts::TAU);
        state.step += 1;
        state.time_s = state.step as f64 * dt;
        // Thermal network at its slower rate, on the mean heat of the interval.
        state.thermal_steps += 1;
        if state.thermal_steps >= self.thermal_every_steps {
            let interval = state.thermal_steps as f64 * dt;
            for bs in &mut state.bearings {
                let heat = HeatSources {
                    drag_w: bs.heat_j[0] / interval,
                    sliding_w: bs.heat_j[1] / interval,
                };
                let mut rate = [0.0; LUMPS];
                let to_ambient_w = self
                    .thermal
                    .derivative(&bs.temperatures_c, &heat, &mut rate);
                state.dissipated_j[4] += to_ambient_w * interval;
                for (t, r) in bs.temperatures_c.iter_mut().zip(rate) {
                    *t += r * interval;
                }
                bs.heat_j = [0.0; 2];
            }
            state.thermal_steps = 0;
        }
        for (b, o) in out.bearings.iter_mut().enumerate() {
            let j = self.journal_xy_m(state, b);
            o.journal_xy_m = j;
            o.penetration_m = j[0].hypot(j[1]) - self.clearance_m;
        }
        self.check_state(state)
    }

    /// The state is finite and no journal is deeper than the limit; of two journals past it,
    /// the deeper is named (a tilting rotor may take the other past too).
    fn check_state(&self, state: &State) -> Result<(), ReducedError> {
        self.check_finite(state)?;
        let mut deepest = (0, f64::NEG_INFINITY);
        for b in 0..BEARINGS {
            let j = self.journal_xy_m(state, b);
            let penetration_m = j[0].hypot(j[1]) - self.clearance_m;
            if penetration_m > deepest.1 {
                deepest = (b, penetration_m);
            }
        }
        if deepest.1 > self.max_penetration_m {
            return Err(ReducedError::Penetration {
                body: Body::AuxiliaryBearing(deepest.0),
                penetration_m: deepest.1,
                limit_m: self.max_penetration_m,
                time_s: state.time_s,
            });
        }
        Ok(())
    }

    /// Moves the journal at auxiliary bearing `b` by `dxy_m`. Not part of the step: the
    /// `[test_hooks]` use it to inject faults.
    pub fn displace_journal(&self, state: &mut State, b: usize, dxy_m: [f64; 2]) {
        let st = &self.stations[b];
        state.rotor[st.ix] += dxy_m[0];
        state.rotor[st.iy] += dxy_m[1];
    }

    /// The first non-finite quantity, looked for from the bodies that feed the others (bus,
    /// magnetic bearings) to those that take from them, so that the body named is the one a
    /// fault started in when it has already spread within the step.
    fn check_finite(&self, state: &State) -> Result<(), ReducedError> {
        let bad = |quantity, body| {
            Err(ReducedError::NonFinite {
                quantity,
                body,
                time_s: state.time_s,
            })
        };
        if !state.bus.voltage_v.is_finite() {
            return bad("voltage", Body::Bus);
        }
        for (a, axes) in state.amb.iter().enumerate() {
            if !axes
                .iter()
                .all(|x| x.current_a.is_finite() && x.integral_m_s.is_finite())
            {
                return bad("coil current or integrator", Body::MagneticBearing(a));
            }
        }
        for (i, b) in state.bearings.iter().enumerate() {
            if !b.inner_speed_rad_s.is_finite() {
                return bad("inner-race spin", Body::AuxiliaryBearing(i));
            }
            if !(b.temperatures_c.iter().all(|v| v.is_finite())
                && b.heat_j.iter().all(|v| v.is_finite()))
            {
                return bad("temperature or heat", Body::AuxiliaryBearing(i));
            }
            if !(b
                .inner_xy_m
                .iter()
                .chain(&b.inner_v_m_s)
                .all(|v| v.is_finite()))
            {
                return bad("inner-race position or velocity", Body::AuxiliaryBearing(i));
            }
            if !(b
                .outer_xy_m
                .iter()
                .chain(&b.outer_v_m_s)
                .all(|v| v.is_finite()))
            {
                return bad("position or velocity", Body::OuterRace(i));
            }
        }
        if !(state.spin_speed_rad_s.is_finite() && state.spin_angle_rad.is_finite()) {
            return bad("spin", Body::Rotor);
        }
        if !state.rotor.iter().all(|v| v.is_finite()) {
            return bad("displacement or velocity", Body::Rotor);
        }
        Ok(())
    }

    /// Overlap g = |journal − inner race| − c at bearing `b` and its closing rate.
    fn gap_and_closing(&self, state: &State, b: usize) -> (f64, f64) {
        let st = &self.stations[b];
        let i = &state.bearings[b];
        let d = [
            state.rotor[st.ix] - i.inner_xy_m[0],
            state.rotor[st.iy] - i.inner_xy_m[1],
        ];
        let v = [
            state.rotor[self.n + st.ix] - i.inner_v_m_s[0],
            state.rotor[self.n + st.iy] - i.inner_v_m_s[1],
        ];
        let r = d[0].hypot(d[1]);
        let rate = if r > 0.0 {
            (d[0] * v[0] + d[1] * v[1]) / r
        } else {
            v[0].hypot(v[1])
        };
        (r - self.clearance_m, rate)
    }

    /// The rotor–inner-race line contact (eq. 36) at a journal and inner-race position and
    /// velocity, with its Hunt–Crossley damping.
    fn line_contact(&self, j: [f64; 2], vj: [f64; 2], i: [f64; 2], vi: [f64; 2]) -> LineContact {
        let d = [j[0] - i[0], j[1] - i[1]];
        let r = d[0].hypot(d[1]);
        let penetration_m = r - self.clearance_m;
        if penetration_m <= 0.0 || r == 0.0 {
            return LineContact::default();
        }
        let nrm = [d[0] / r, d[1] / r];
        let v = [vj[0] - vi[0], vj[1] - vi[1]];
        let rate_m_s = nrm[0] * v[0] + nrm[1] * v[1];
        let elastic_n = self.line_stiffness * penetration_m.powf(LINE_EXPONENT);
        LineContact {
            normal_n: hertz_force_n(
                self.line_stiffness,
                LINE_EXPONENT,
                penetration_m,
                rate_m_s,
                self.damping_s_m,
            ),
            elastic_n,
            nrm,
            rate_m_s,
            tangential_m_s: -nrm[1] * v[0] + nrm[0] * v[1],
        }
    }

    /// The ball set between an inner race and its outer race: the radial load along the races'
    /// offset with its radial damping, and the rolling damping D = ½ H (c_r ω_i − φ̇)² of the
    /// load direction turning at φ̇ against the cage at c_r ω_i, which pushes the inner race
    /// along t by H (c_r ω_i − φ̇)/δ and brakes its spin by H (c_r ω_i − φ̇) c_r.
    fn ball_set(
        &self,
        i: [f64; 2],
        vi: [f64; 2],
        o: [f64; 2],
        vo: [f64; 2],
        inner_speed_rad_s: f64,
    ) -> BallSetForce {
        let d = [i[0] - o[0], i[1] - o[1]];
        let r = d[0].hypot(d[1]);
        if r == 0.0 {
            return BallSetForce {
                axial_n: self.balls.at(0.0, inner_speed_rad_s).axial_n,
                ..BallSetForce::default()
            };
        }
        let p = self.balls.at(r, inner_speed_rad_s);
        let nrm = [d[0] / r, d[1] / r];
        let t = [-nrm[1], nrm[0]];
        let v = [vi[0] - vo[0], vi[1] - vo[1]];
        let rate = nrm[0] * v[0] + nrm[1] * v[1];
        let whirl_rad_s = (t[0] * v[0] + t[1] * v[1]) / r;
        let radial_n = if p.force_n > 0.0 {
            (p.force_n + p.radial_damping_n_s_m * rate).max(0.0)
        } else {
            0.0
        };
        let relative_rad_s = self.cage_ratio * inner_speed_rad_s - whirl_rad_s;
        let push_n = p.rolling_damping_n_m_s * relative_rad_s / r;
        BallSetForce {
            on_inner_n: [
                -radial_n * nrm[0] + push_n * t[0],
                -radial_n * nrm[1] + push_n * t[1],
            ],
            load_n: p.force_n,
            axial_n: p.axial_n,
            radial_n,
            stiffness_n_m: p.stiffness_n_m,
            deflection_m: r,
            nrm,
            inner_torque_n_m: -p.rolling_damping_n_m_s * relative_rad_s * self.cage_ratio,
            damping_power_w: (radial_n - p.force_n) * rate,
            rolling_power_w: p.rolling_damping_n_m_s * relative_rad_s * relative_rad_s,
        }
    }

    fn substep(&mut self, state: &mut State, held: &mut Held, h: f64, out: &mut Outputs) {
        let n = self.n;
        let base = 2 * n + 2;
        for b in 0..BEARINGS {
            held.outer_xy_m[b] = state.bearings[b].outer_xy_m;
            held.outer_v_m_s[b] = state.bearings[b].outer_v_m_s;
        }
        // Friction coefficient of the substep, implicit in the slip (see the module
        // documentation); the Stribeck law's at the slip where the contact is still open.
        for b in 0..BEARINGS {
            let st = &self.stations[b];
            let bs = &state.bearings[b];
            let j = [state.rotor[st.ix], state.rotor[st.iy]];
            let vj = [state.rotor[n + st.ix], state.rotor[n + st.iy]];
            let omega_i = bs.inner_speed_rad_s;
            held.inner_speed_rad_s[b] = omega_i;
            let c = self.line_contact(j, vj, bs.inner_xy_m, bs.inner_v_m_s);
            let slip = c.tangential_m_s + state.spin_speed_rad_s * self.journal_radius_m
                - omega_i * self.bore_radius_m;
            if c.normal_n <= 0.0 {
                held.friction_coefficient[b] = self.friction.coefficient(slip);
                continue;
            }
            let balls = self.ball_set(
                bs.inner_xy_m,
                bs.inner_v_m_s,
                bs.outer_xy_m,
                bs.outer_v_m_s,
                omega_i,
            );
            let t = [-c.nrm[1], c.nrm[0]];
            let mb = &st.minv_block;
            let inv_lateral = t[0] * (mb[0][0] * t[0] + mb[0][1] * t[1])
                + t[1] * (mb[1][0] * t[0] + mb[1][1] * t[1]);
            let inv_slip_mass = inv_lateral
                + 1.0 / self.inner_mass_kg
                + self.journal_radius_m.powi(2) / self.polar_inertia_kg_m2
                + self.bore_radius_m.powi(2) / self.inner_inertia_kg_m2;
            let free_accel = self.journal_radius_m * held.drive_torque_n_m
                / self.polar_inertia_kg_m2
                - self.bore_radius_m * (held.drag_n_m[b] + balls.inner_torque_n_m)
                    / self.inner_inertia_kg_m2;
            let f = implicit_friction_n(
                &self.friction,
                c.normal_n,
                slip + h * free_accel,
                h * inv_slip_mass,
            );
            held.friction_coefficient[b] = f / c.normal_n;
        }
        // Rotor and inner races by RK4 against the held outer races and coefficients.
        self.y0[..2 * n].copy_from_slice(&state.rotor);
        self.y0[2 * n] = state.spin_angle_rad;
        self.y0[2 * n + 1] = state.spin_speed_rad_s;
        for (b, bs) in state.bearings.iter().enumerate() {
            let s = base + 4 * b;
            self.y0[s..s + 2].copy_from_slice(&bs.inner_xy_m);
            self.y0[s + 2..s + 4].copy_from_slice(&bs.inner_v_m_s);
        }
        let weights = [0.5, 0.5, 1.0];
        let stage_time = [0.0, 0.5 * h, 0.5 * h, h];
        self.stage.copy_from_slice(&self.y0);
        for s in 0..4 {
            let mut k = std::mem::take(&mut self.k[s]);
            self.flows[s] = self.rotor_derivative(held, stage_time[s], &mut k);
            if s < 3 {
                for ((stage, y0), ki) in self.stage.iter_mut().zip(&self.y0).zip(&k) {
                    *stage = y0 + weights[s] * h * ki;
                }
            }
            self.k[s] = k;
        }
        let [k1, k2, k3, k4] = &self.k;
        for (i, y) in self.y0.iter_mut().enumerate() {
            *y += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        state.rotor.copy_from_slice(&self.y0[..2 * n]);
        state.spin_angle_rad = self.y0[2 * n];
        state.spin_speed_rad_s = self.y0[2 * n + 1];
        // The substep's mean flows, by the RK4 weights: the inner races' spins and heat.
        let mean = |b: usize, f: fn(&Flows) -> f64| {
            let fl = &self.flows;
            (f(&fl[0][b]) + 2.0 * f(&fl[1][b]) + 2.0 * f(&fl[2][b]) + f(&fl[3][b])) / 6.0
        };
        for b in 0..BEARINGS {
            let friction_n = mean(b, |f| f.friction_n);
            let friction_power_w = mean(b, |f| f.friction_power_w);
            let torque_n_m = self.bore_radius_m * friction_n
                + held.drag_n_m[b]
                + mean(b, |f| f.rolling_torque_n_m);
            let damping_power_w = mean(b, |f| f.damping_power_w);
            let rolling_power_w = mean(b, |f| f.rolling_power_w);
            let s = base + 4 * b;
            let bs = &mut state.bearings[b];
            bs.inner_xy_m.copy_from_slice(&self.y0[s..s + 2]);
            bs.inner_v_m_s.copy_from_slice(&self.y0[s + 2..s + 4]);
            let previous_rad_s = bs.inner_speed_rad_s;
            bs.inner_speed_rad_s += h * torque_n_m / self.inner_inertia_kg_m2;
            let turned_rad = 0.5 * h * (previous_rad_s + bs.inner_speed_rad_s);
            bs.inner_angle_rad = (bs.inner_angle_rad + turned_rad).rem_euclid(TAU);
            bs.cage_angle_rad = (bs.cage_angle_rad + self.cage_ratio * turned_rad).rem_euclid(TAU);
            let drag_w = -held.drag_n_m[b] * 0.5 * (previous_rad_s + bs.inner_speed_rad_s);
            bs.heat_j[0] += (drag_w + rolling_power_w) * h;
            bs.heat_j[1] += friction_power_w * h;
            state.dissipated_j[0] += friction_power_w * h;
            state.dissipated_j[1] += damping_power_w * h;
            state.dissipated_j[2] += drag_w * h;
        }
        // The outer races (linearly implicit) against the new inner races.
        for b in 0..BEARINGS {
            let sfd = self.advance_outer(state, b, h);
            let st = &self.stations[b];
            let bs = &state.bearings[b];
            let j = [state.rotor[st.ix], state.rotor[st.iy]];
            let vj = [state.rotor[n + st.ix], state.rotor[n + st.iy]];
            let c = self.line_contact(j, vj, bs.inner_xy_m, bs.inner_v_m_s);
            let o = &mut out.bearings[b];
            o.contact_force_n = c.normal_n;
            o.peak_contact_force_n = o.peak_contact_force_n.max(c.normal_n);
            o.friction_force_n = held.friction_coefficient[b] * c.normal_n;
            o.slip_m_s = c.tangential_m_s + state.spin_speed_rad_s * self.journal_radius_m
                - bs.inner_speed_rad_s * self.bore_radius_m;
            o.sfd_force_n = sfd;
            o.inner_offset_m = [
                bs.inner_xy_m[0] - bs.outer_xy_m[0],
                bs.inner_xy_m[1] - bs.outer_xy_m[1],
            ];
        }
    }

    /// d/dt of [p, ṗ, θ, Ω, then each inner race's x, y, ẋ, ẏ] at `self.stage`, `tau_s` into
    /// the substep (the outer races moving on at their velocity from its start); the flows of
    /// each bearing at that stage.
    fn rotor_derivative(&mut self, held: &Held, tau_s: f64, dy: &mut [f64]) -> [Flows; BEARINGS] {
        let n = self.n;
        let base = 2 * n + 2;
        let omega = self.stage[2 * n + 1];
        let mut torque = held.drive_torque_n_m;
        let mut flows = [Flows::default(); BEARINGS];
        let mut on_journal = [[0.0; 2]; BEARINGS];
        for (b, journal_n) in on_journal.iter_mut().enumerate() {
            let y = &self.stage;
            let st = &self.stations[b];
            let s = base + 4 * b;
            let (i, vi) = ([y[s], y[s + 1]], [y[s + 2], y[s + 3]]);
            let (o, vo) = (held.outer_xy_m[b], held.outer_v_m_s[b]);
            let omega_i = held.inner_speed_rad_s[b];
            let c = self.line_contact([y[st.ix], y[st.iy]], [y[n + st.ix], y[n + st.iy]], i, vi);
            let friction = held.friction_coefficient[b] * c.normal_n;
            let t = [-c.nrm[1], c.nrm[0]];
            *journal_n = [
                -c.normal_n * c.nrm[0] - friction * t[0],
                -c.normal_n * c.nrm[1] - friction * t[1],
            ];
            torque -= self.journal_radius_m * friction;
            let moved = [o[0] + tau_s * vo[0], o[1] + tau_s * vo[1]];
            let balls = self.ball_set(i, vi, moved, vo, omega_i);
            dy[s] = vi[0];
            dy[s + 1] = vi[1];
            dy[s + 2] = (balls.on_inner_n[0] - journal_n[0]) / self.inner_mass_kg;
            dy[s + 3] =
                (balls.on_inner_n[1] - journal_n[1]) / self.inner_mass_kg - self.gravity_m_s2;
            let slip =
                c.tangential_m_s + omega * self.journal_radius_m - omega_i * self.bore_radius_m;
            flows[b] = Flows {
                friction_n: friction,
                friction_power_w: friction * slip,
                rolling_torque_n_m: balls.inner_torque_n_m,
                damping_power_w: (c.normal_n - c.elastic_n) * c.rate_m_s
                    + balls.damping_power_w
                    + balls.rolling_power_w,
                rolling_power_w: balls.rolling_power_w,
            };
        }
        let y = &self.stage;
        let w = &mut self.w;
        w[..n].copy_from_slice(&y[..n]);
        for i in 0..n {
            w[n + i] = omega * y[n + i];
        }
        w[2 * n..].fill(0.0);
        for (st, f) in self.stations.iter().zip(on_journal) {
            w[2 * n + st.ix] += f[0];
            w[2 * n + st.iy] += f[1];
        }
        for a in 0..BEARINGS {
            for axis in 0..2 {
                w[2 * n + self.amb_dofs[a][axis]] += held.amb_force_n[a][axis];
            }
        }
        let spin_accel = torque / self.polar_inertia_kg_m2;
        let (sin_t, cos_t) = y[2 * n].sin_cos();
        for u in &self.unbalances {
            let s = sin_t * u.cos_phase + cos_t * u.sin_phase;
            let c = cos_t * u.cos_phase - sin_t * u.sin_phase;
            let fx = u.magnitude_kg_m * (omega * omega * c - spin_accel * s);
            let fy = u.magnitude_kg_m * (omega * omega * s + spin_accel * c);
            for i in 0..n {
                w[2 * n + i] += fx * u.force_x[i] + fy * u.force_y[i];
            }
        }
        dy[..n].copy_from_slice(&y[n..2 * n]);
        let acc = &mut dy[n..2 * n];
        acc.copy_from_slice(self.gravity_accel.as_slice());
        for (column, &wj) in self.system.chunks_exact(n).zip(w.iter()) {
            if wj != 0.0 {
                for (a, c) in acc.iter_mut().zip(column) {
                    *a += c * wj;
                }
            }
        }
        dy[2 * n] = omega;
        dy[2 * n + 1] = spin_accel;
        flows
    }

    /// One linearly implicit step of an outer race, with K the cage, ball-set and housing
    /// stiffnesses. Returns the film force.
    fn advance_outer(&self, state: &mut State, b: usize, h: f64) -> [f64; 2] {
        if self.support == SupportKind::Fixed {
            return [0.0; 2];
        }
        let bs = state.bearings[b];
        let (x, v) = (bs.outer_xy_m, bs.outer_v_m_s);
        let balls = self.ball_set(bs.inner_xy_m, bs.inner_v_m_s, x, v, bs.inner_speed_rad_s);
        let m = self.outer_mass_kg;
        let mut mass = [[m, 0.0], [0.0, m]];
        let mut damping = [[0.0; 2]; 2];
        let k_cage = self.cage_stiffness_n_m;
        let mut stiff = [[k_cage, 0.0], [0.0, k_cage]];
        // The balls push the outer race as they push the inner race, the other way.
        let mut force = [
            -balls.on_inner_n[0] - k_cage * x[0],
            -balls.on_inner_n[1] - k_cage * x[1] - m * self.gravity_m_s2,
        ];
        if balls.radial_n > 0.0 {
            add_radial_stiffness(
                &mut stiff,
                balls.nrm,
                balls.stiffness_n_m,
                balls.radial_n / balls.deflection_m,
            );
        }
        let mut film_force = [0.0; 2];
        let mut housing_damping_w = 0.0;
        if let Some(table) = &self.film {
            let r = x[0].hypot(x[1]);
            let limit = MAX_FILM_ECCENTRICITY * self.sfd_clearance_m;
            let scale = if r > limit { limit / r } else { 1.0 };
            let coefficients = table
                .coefficients([x[0] * scale, x[1] * scale])
                .unwrap_or(FilmCoefficients::default());
            damping = coefficients.damping_n_s_m;
            if self.fluid_inertia {
                for (row, added) in mass.iter_mut().zip(coefficients.added_mass_kg) {
                    row[0] += added[0];
                    row[1] += added[1];
                }
            }
            for (f, s) in force.iter_mut().zip(coefficients.static_force_n) {
                *f += s;
            }
            // The race meets the housing past the film (steel line contact, eq. 36).
            let pen = r - self.sfd_clearance_m;
            if pen > 0.0 {
                let nrm = [x[0] / r, x[1] / r];
                let rate = nrm[0] * v[0] + nrm[1] * v[1];
                let elastic = self.housing_stiffness * pen.powf(LINE_EXPONENT);
                let f = (elastic * (1.0 + 1.5 * self.damping_s_m * rate)).max(0.0);
                housing_damping_w = (f - elastic) * rate;
                force[0] -= f * nrm[0];
                force[1] -= f * nrm[1];
                let slope = LINE_EXPONENT * elastic / pen;
                add_radial_stiffness(&mut stiff, nrm, slope, f / r);
            }
            film_force = coefficients.static_force_n;
        }
        // Springs by the trapezoidal rule (x' − x = h (v + v')/2, no numerical damping of the
        // race's oscillation on its cage), the film damping implicit:
        // (M + hC + h²K/2) v' = M v + h F(x) − h²K v/2.
        let mut a = [[0.0; 2]; 2];
        let mut rhs = [0.0; 2];
        for i in 0..2 {
            for k in 0..2 {
                a[i][k] = mass[i][k] + h * damping[i][k] + 0.5 * h * h * stiff[i][k];
            }
            rhs[i] = mass[i][0] * v[0] + mass[i][1] * v[1] + h * force[i]
                - 0.5 * h * h * (stiff[i][0] * v[0] + stiff[i][1] * v[1]);
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let v_new = [
            (a[1][1] * rhs[0] - a[0][1] * rhs[1]) / det,
            (a[0][0] * rhs[1] - a[1][0] * rhs[0]) / det,
        ];
        let bs = &mut state.bearings[b];
        bs.outer_v_m_s = v_new;
        bs.outer_xy_m = [
            x[0] + 0.5 * h * (v[0] + v_new[0]),
            x[1] + 0.5 * h * (v[1] + v_new[1]),
        ];
        for (k, f) in film_force.iter_mut().enumerate() {
            *f -= damping[k][0] * v_new[0] + damping[k][1] * v_new[1];
        }
        state.dissipated_j[1] += housing_damping_w * h;
        state.dissipated_j[3] -= (film_force[0] * v_new[0] + film_force[1] * v_new[1]) * h;
        film_force
    }

    /// Rotor spin's polar inertia.
    pub fn polar_inertia_kg_m2(&self) -> f64 {
        self.polar_inertia_kg_m2
    }

    /// The state's energy by kind, as [`crate::sim::drop::DropSystem::energy`] counts the
    /// high-fidelity drop's, for energy balances: the outer races carry the balls; the
    /// contacts' potentials (a few joules at most) are left out. Allocates.
    pub fn energy(&self, state: &State) -> EnergyTerms {
        let n = self.n;
        let p = DVector::from_column_slice(&state.rotor[..n]);
        let pd = DVector::from_column_slice(&state.rotor[n..]);
        let gravity_n = &self.reduced_mass * &self.gravity_accel;
        let mut lateral_kinetic_j = 0.5 * pd.dot(&(&self.reduced_mass * &pd));
        let mut potential_j = 0.5 * p.dot(&(&self.reduced_stiffness * &p)) - p.dot(&gravity_n);
        let mut inner_spin_j = 0.0;
        for bs in &state.bearings {
            inner_spin_j += 0.5 * self.inner_inertia_kg_m2 * bs.inner_speed_rad_s.powi(2);
            let (x, v) = (bs.outer_xy_m, bs.outer_v_m_s);
            let vi = bs.inner_v_m_s;
            lateral_kinetic_j += 0.5 * self.outer_mass_kg * (v[0] * v[0] + v[1] * v[1])
                + 0.5 * self.inner_mass_kg * (vi[0] * vi[0] + vi[1] * vi[1]);
            potential_j += (self.outer_mass_kg * x[1] + self.inner_mass_kg * bs.inner_xy_m[1])
                * self.gravity_m_s2;
            if self.support != SupportKind::Fixed {
                potential_j += 0.5 * self.cage_stiffness_n_m * (x[0] * x[0] + x[1] * x[1]);
            }
        }
        EnergyTerms {
            rotor_spin_j: 0.5 * self.polar_inertia_kg_m2 * state.spin_speed_rad_s.powi(2),
            inner_spin_j,
            lateral_kinetic_j,
            potential_j,
        }
    }

    /// Fills the drop observables [`WhirlTracker`] judges (journals, penetrations, the step's
    /// peak contact forces, ball temperatures, the energy dissipated) from a state and its
    /// step's outputs. `sample` must hold [`BEARINGS`] bearings.
    pub fn observe(&self, state: &State, out: &Outputs, sample: &mut DropSample) {
        sample.time_s = state.time_s;
        sample.spin_speed_rad_s = state.spin_speed_rad_s;
        sample.dissipated_j = state.dissipated_j;
        for ((b, o), s) in out.bearings.iter().enumerate().zip(&mut sample.bearings) {
            s.journal_xy_m = o.journal_xy_m;
            s.penetration_m = o.penetration_m;
            s.contact_force_n = o.peak_contact_force_n;
            s.ball_temperature_rise_c = self.ball_temperature_rise_c(state, b);
        }
    }

    /// [`ReducedModel::observe`] and the rest of the sample a drop log holds: friction, slip,
    /// the races, the damper force and the temperatures (offline drops; the emulator's step
    /// needs only the whirl tracker's part).
    pub fn observe_trace(&self, state: &State, out: &Outputs, sample: &mut DropSample) {
        self.observe(state, out, sample);
        for ((b, o), s) in out.bearings.iter().enumerate().zip(&mut sample.bearings) {
            s.friction_force_n = o.friction_force_n;
            s.slip_m_s = o.slip_m_s;
            let bearing = &state.bearings[b];
            s.outer_xy_m = bearing.outer_xy_m;
            s.outer_v_m_s = bearing.outer_v_m_s;
            s.inner_xy_m = bearing.inner_xy_m;
            s.inner_speed_rad_s = bearing.inner_speed_rad_s;
            s.inner_angle_rad = bearing.inner_angle_rad;
            s.cage_angle_rad = bearing.cage_angle_rad;
            s.sfd_force_n = o.sfd_force_n;
            s.temperatures_c = bearing.temperatures_c;
        }
    }

    /// Ball temperature over ambient of bearing `b`.
    pub fn ball_temperature_rise_c(&self, state: &State, b: usize) -> f64 {
        state.bearings[b].temperatures_c[BALLS] - self.thermal.ambient_c
    }
}

/// The rotor–inner-race line contact at a substep.
#[derive(Debug, Clone, Copy, Default)]
struct LineContact {
    normal_n: f64,
    /// The normal force's elastic part.
    elastic_n: f64,
    /// From the inner race's centre to the journal's.
    nrm: [f64; 2],
    /// Overlap rate along the normal.
    rate_m_s: f64,
    /// The journal's speed over the inner race's centre along t = (−n_y, n_x) (eq. 41).
    tangential_m_s: f64,
}

/// The ball set's action at a substep.
#[derive(Debug, Clone, Copy, Default)]
struct BallSetForce {
    /// On the inner race (the outer race takes the opposite).
    on_inner_n: [f64; 2],
    /// Elastic radial and axial load (what the drag torque's load term sees).
    load_n: f64,
    axial_n: f64,
    /// Radial force with its damping.
    radial_n: f64,
    stiffness_n_m: f64,
    /// The races' offset and its direction, outer to inner.
    deflection_m: f64,
    nrm: [f64; 2],
    /// The rolling damping's torque on the inner race's spin.
    inner_torque_n_m: f64,
    /// Power of the radial damping and of the rolling damping.
    damping_power_w: f64,
    rolling_power_w: f64,
}

/// One bearing's flows at an RK4 stage, averaged over the substep by the RK4 weights.
#[derive(Debug, Clone, Copy, Default)]
struct Flows {
    friction_n: f64,
    friction_power_w: f64,
    rolling_torque_n_m: f64,
    /// Contact damping: line contact, ball set radial and rolling.
    damping_power_w: f64,
    rolling_power_w: f64,
}

/// Adds the stiffness of a central force f(r) along n: k_r n nᵀ + (f/r)(I − n nᵀ).
fn add_radial_stiffness(stiff: &mut [[f64; 2]; 2], nrm: [f64; 2], radial: f64, tangential: f64) {
    for i in 0..2 {
        for k in 0..2 {
            let nn = nrm[i] * nrm[k];
            let id = if i == k { 1.0 } else { 0.0 };
            stiff[i][k] += radial * nn + tangential.max(0.0) * (id - nn);
        }
    }
}

/// Solves F = F_N μ(v₀ − c F) for the friction force (c = h/m_slip ≥ 0): F − F_N μ(v₀ − c F)
/// rises monotonically where μ' ≥ 0 and, for the paper's decay, wherever c F_N |μ'| < 1, so a
/// safeguarded Newton iteration in the bracket [−μ_s F_N, μ_s F_N] converges.
fn implicit_friction_n(law: &Stribeck, normal_n: f64, v0_m_s: f64, compliance_s_kg: f64) -> f64 {
    let bound = law.static_friction * normal_n;
    let (mut lo, mut hi) = (-bound, bound);
    let mut f = (normal_n * law.coefficient(v0_m_s)).clamp(lo, hi);
    for _ in 0..30 {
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
        if !(next > lo && next < hi) || slope <= 0.0 {
            next = 0.5 * (lo + hi);
        }
        if (next - f).abs() <= 1e-9 * bound.max(1e-12) {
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

/// The inner race's mode on the line contact and the ball set, both carrying
/// `load_n` (static ball set): √((k_line + k_balls)/m).
fn inner_race_frequency_rad_s(
    balls: &BallSetRows,
    line_stiffness: f64,
    load_n: f64,
    mass_kg: f64,
) -> f64 {
    // Line contact: F = K δ^(10/9), so dF/dδ = (10/9) F/δ.
    let line_m = (load_n / line_stiffness).powf(1.0 / LINE_EXPONENT);
    let k_line = LINE_EXPONENT * load_n / line_m;
    let (mut lo, mut hi) = (0.0, 1e-6);
    while balls.at(hi, 0.0).force_n < load_n && hi < 1.0 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if balls.at(mid, 0.0).force_n < load_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    ((k_line + balls.at(hi, 0.0).stiffness_n_m) / mass_kg).sqrt()
}

/// Largest natural frequency of (M, K), through the Cholesky factor of M.
fn highest_frequency_rad_s(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Result<f64, ReducedError> {
    let l = m
        .clone()
        .cholesky()
        .ok_or(ReducedError::Singular("mass"))?
        .l();
    let l_inv = l.try_inverse().ok_or(ReducedError::Singular("mass"))?;
    let a = &l_inv * k * l_inv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let top = a
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(0.0, f64::max);
    Ok(top.sqrt())
}

/// The fastest the inner race turns in a drop: rolling without slip on the journal at the drop
/// speed (the range of the speed-dependent tables).
pub fn top_inner_speed_rad_s(
    config: &MachineConfig,
    ab: &crate::config::AuxiliaryBearingConfig,
    bearing: &BallBearing,
) -> f64 {
    crate::model::rpm_to_rad_s(config.rotor.drop_speed_rpm)
        * (ab.bearing.bore_diameter_m / 2.0 - ab.radial_clearance_m)
        / bearing.bore_radius_m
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
