//! The reduced real-time model of the machine: the high-fidelity drop of [`crate::sim::drop`]
//! in a form that steps at kHz rates, plus the magnetic bearings that levitate the rotor until
//! power goes. This file holds the step; `setup` builds the model, `state` is its data,
//! `ball_set` and `friction` its contacts' laws, `observe` what it shows, `error` what stops it.
//!
//! - Rotor: Craig–Bampton reduction ([`ReducedRotor`]) with the auxiliary-bearing and
//!   magnetic-bearing nodes as boundary, gyroscopic coupling (eq. 42), unbalance, gravity, spin.
//! - Auxiliary bearing: the inner race a body of its own in the plane (eq. 25 with its mass),
//!   between the rotor–inner-race line contact (eq. 36, Hunt–Crossley damping) and the
//!   quasi-static ball set ([`BallSetRows`]: the balls' radial load for the races' offset, their
//!   contact damping (eq. 23-24) as the offset changes and as the load zone turns against the
//!   cage). Its mode on the two contacts (6-9 kHz at drop loads) sets the substep in contact.
//! - Integration: kick–drift–kick (velocity Verlet) substeps, one evaluation of the forces
//!   each, the accelerations at a state kept in it for the next substep's first half-kick.
//!   Stable for ω h < 2 (RK4 needs four evaluations for 2.8) and free of numerical damping.
//!   The forces that depend on velocity are taken at the velocity predicted a kick on; the
//!   inner race's damping (line contact, ball set radial and rolling) is implicit in the kick,
//!   (m + h/2 C) Δ = h/2 (F − m a₀), so its stiff, damped mode keeps that limit; the gyroscopic
//!   term gets one fixed-point pass of the implicit midpoint, without which the rotor's modes
//!   grow by about (Ω g h)² a substep.
//! - Friction: the Stribeck law (eq. 39-41) on the slip of journal over inner race (eq. 41).
//!   Near stick its slope makes the slip relax in well under a microsecond, so the friction
//!   force of an evaluation is solved implicitly over the substep it acts in, from the
//!   half-step before: F = F_N μ(v + h a − h F/m_slip), with m_slip the slip's effective mass
//!   (journal, inner race, rotor spin and inner-race spin). Its work is counted on the slips of
//!   the kicks it acts in, so the energy balance closes.
//! - Outer race: fixed, on its squirrel cage, or on the cage in the damper, with the film from the
//!   FE-built coefficient table ([`SfdTable`], eq. 9-12) and the housing contact past the film.
//!   Its mass with the added mass is small next to the film damping and the contact stiffness,
//!   so it advances by a linearly implicit step (positions by the trapezoidal rule, the
//!   springs and the film's damping at the step's end).
//! - Resting bearings: where a journal cannot reach its inner race within the step and both
//!   races are still (slower than 10 µm/s, the forces where they stand accelerating them less
//!   than 0.01 m/s²), the races are held for the step and only the inner race's spin is
//!   stepped, under its drag and the balls' rolling damping. A levitated machine's bearings
//!   rest once settled, and its step is the rotor's alone.
//! - Thermal network (eq. 43-48) at its own, slower rate on the mean heat of the interval.
//! - Magnetic bearings ([`crate::model::amb`]), their bus and the spindle drive, held over a step
//!   (the digital controller's zero-order hold).
//!
//! The step is `state + inputs → state + outputs`: allocation-free, deterministic, and without
//! I/O; its scratch buffers live in the model and carry nothing between steps (a state made or
//! changed outside the step takes [`ReducedModel::refresh_accelerations`]).

use std::f64::consts::TAU;

use nalgebra::{DMatrix, DVector};

use crate::config::AmbParams;
use crate::config::{MachineConfig, SupportKind};
use crate::model::amb::{AxisInput, AxisState, Bus};
use crate::model::ball_bearing::{BallBearing, BallSetSample, BallSetTable, DragTorque};
use crate::model::contact::{LINE_EXPONENT, Stribeck, line_contact_stiffness};
use crate::model::rotor::reduced::{ReducedRotor, ReductionError};
use crate::model::rotor::{Dof, Rotor, dof};
use crate::model::sfd::{FilmCoefficients, MAX_FILM_ECCENTRICITY, SfdError, SfdTable};
use crate::model::thermal::{BALLS, HeatSources, LUMPS, ThermalNetwork};
use crate::sim::drop::thermal_network;
use crate::sim::trace::{BEARING_ENERGY_TERMS, DropSample, ENERGY_TERMS, EnergyTerms};

/// Bearings of each kind the reduced model has (the paper's machine: two of each).
pub const BEARINGS: usize = 2;

mod ball_set;
mod error;
mod friction;
mod observe;
mod setup;
mod state;

pub use ball_set::BallSetRows;
pub use error::{Body, ReducedError};
use friction::implicit_friction_n;
pub use setup::top_inner_speed_rad_s;
pub use state::{BearingOutput, BearingState, Inputs, Outputs, State};

/// ω_max·h of the free rotor's substep (the kick–drift–kick step is stable to 2).
const FREE_STABILITY_PRODUCT: f64 = 1.6;

/// ω·h of the inner race's mode (at the static load rating) in a substep in contact, within
/// the kick–drift–kick step's limit of 2 with a margin for the contacts' stiffening past that
/// load.
const INNER_STABILITY_PRODUCT: f64 = 1.6;

/// Constants of one auxiliary bearing station.
#[derive(Debug, Clone)]
struct Station {
    /// Reduced coordinates of the journal's x and y.
    ix: usize,
    iy: usize,
    /// Inverse reduced mass, block of the journal's x and y.
    minv_block: [[f64; 2]; 2],
}

/// What is held over a step: the magnetic bearings' forces, the drive's torque, each inner
/// race's drag torque, and which bearings rest (and the rolling damping's torque on their
/// inner races).
#[derive(Debug, Clone, Copy, Default)]
struct Held {
    drag_n_m: [f64; BEARINGS],
    amb_force_n: [[f64; 2]; BEARINGS],
    drive_torque_n_m: f64,
    resting: [bool; BEARINGS],
    rolling_torque_n_m: [f64; BEARINGS],
}

/// A bearing rests over a step, its races held where they are, when neither race moves faster
/// than this nor is accelerated more than [`RESTING_ACCEL_M_S2`] and its journal cannot reach
/// it within the step. Its races are then within v/ω and a/ω² of their equilibrium, at most
/// nanometres on the softest support, and only their spin is stepped.
const RESTING_SPEED_M_S: f64 = 1e-5;
const RESTING_ACCEL_M_S2: f64 = 1e-2;

/// The assembled reduced model.
pub struct ReducedModel {
    n: usize,
    /// Column-major n × (2n + 4 + 2u) [−M⁻¹K | −M⁻¹G | M⁻¹ at the journals | M⁻¹Tᵀe_x,
    /// M⁻¹Tᵀe_y of each unbalance], applied to w = [p; Ω ṗ; the forces at the journals; each
    /// unbalance's force] column by column, so the inner loop runs over independent rows and
    /// vectorizes.
    system: Vec<f64>,
    /// Column-major n × 4: M⁻¹ at the magnetic bearings' x and y.
    amb_columns: Vec<f64>,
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
    // Scratch of the step (no state carried between steps): the magnetic bearings' share of
    // p̈ over the step, the product's input and an evaluation's p̈.
    amb_accel: Vec<f64>,
    w: Vec<f64>,
    acc: Vec<f64>,
    /// sin and cos of the spin angle, set at the step's start and turned with it substep by
    /// substep ([`turn_phase`]).
    spin_phase: [f64; 2],
}

/// The journals' x and y, which the contacts' forces act on.
const JOURNAL_FORCES: usize = 2 * BEARINGS;

/// One unbalance: magnitude and phase (its directions are columns of the system).
#[derive(Debug, Clone)]
struct Unbalance {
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

impl ReducedModel {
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
    pub fn levitated(&mut self, speed_rad_s: f64) -> Result<State, ReducedError> {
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
        self.refresh_accelerations(&mut state);
        Ok(state)
    }

    /// The state of a full rotor state (q, q̇ of the high-fidelity model): the boundary
    /// coordinates (physical) taken as they are, the modal amplitudes fitted to the rest in the
    /// mass norm. Bearings unpowered, races at rest: the high-fidelity drop's start.
    pub fn from_full(
        &mut self,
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
        self.refresh_accelerations(&mut state);
        state
    }

    fn at_rest(&self, speed_rad_s: f64) -> State {
        State {
            time_s: 0.0,
            step: 0,
            rotor: vec![0.0; 2 * self.n],
            spin_angle_rad: 0.0,
            spin_speed_rad_s: speed_rad_s,
            rotor_accel: vec![0.0; self.n],
            spin_accel_rad_s2: 0.0,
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
        // The magnetic bearings' share of p̈, held over the step.
        let amb_n: [f64; 2 * BEARINGS] = std::array::from_fn(|k| held.amb_force_n[k / 2][k % 2]);
        self.amb_accel.fill(0.0);
        add_product(&mut self.amb_accel, &self.amb_columns, &amb_n);
        // Substeps: fine where a journal is in contact or may reach it within the step, or an
        // inner race rings on its ball set beyond the contact substep's ω·h.
        // The ball sets at the step's start, for the check and the drag torques.
        let balls: [BallSetForce; BEARINGS] =
            std::array::from_fn(|b| self.ball_set_of(&state.bearings[b]));
        let free_h = dt / self.free_substeps as f64;
        let reach: [bool; BEARINGS] = std::array::from_fn(|b| {
            let (g, closing) = self.gap_and_closing(state, b);
            g + 2.0 * closing.max(0.0) * dt > -1e-6
        });
        let near = (0..BEARINGS).any(|b| {
            reach[b]
                || balls[b].stiffness_n_m * free_h * free_h
                    > INNER_STABILITY_PRODUCT.powi(2) * self.inner_mass_kg
        });
        for (b, bs) in state.bearings.iter_mut().enumerate() {
            held.rolling_torque_n_m[b] = balls[b].inner_torque_n_m;
            // A resting race's accelerations are those of the forces where it is held.
            let resting = if reach[b] {
                None
            } else {
                self.resting_accel(bs, &balls[b])
            };
            if let Some(inner_a_m_s2) = resting {
                held.resting[b] = true;
                bs.inner_a_m_s2 = inner_a_m_s2;
                bs.inner_spin_accel_rad_s2 = balls[b].inner_torque_n_m / self.inner_inertia_kg_m2;
            }
        }
        let substeps = if near {
            self.contact_substeps
        } else {
            self.free_substeps
        };
        self.spin_phase = phase_of(state.spin_angle_rad);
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
            self.substep(state, &held, h, out);
        }
        out.substeps = substeps;
        for (o, resting) in out.bearings.iter_mut().zip(held.resting) {
            o.resting = resting;
        }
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
            o.penetration_m = length(j) - self.clearance_m;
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
            let penetration_m = length(j) - self.clearance_m;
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
    pub fn displace_journal(&mut self, state: &mut State, b: usize, dxy_m: [f64; 2]) {
        let st = &self.stations[b];
        state.rotor[st.ix] += dxy_m[0];
        state.rotor[st.iy] += dxy_m[1];
        self.refresh_accelerations(state);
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
        let r = length(d);
        let rate = if r > 0.0 {
            (d[0] * v[0] + d[1] * v[1]) / r
        } else {
            length(v)
        };
        (r - self.clearance_m, rate)
    }

    /// The rotor–inner-race line contact (eq. 36) at a journal and inner-race position and
    /// velocity, with its Hunt–Crossley damping.
    fn line_contact(&self, j: [f64; 2], vj: [f64; 2], i: [f64; 2], vi: [f64; 2]) -> LineContact {
        let d = [j[0] - i[0], j[1] - i[1]];
        let r = length(d);
        let penetration_m = r - self.clearance_m;
        if penetration_m <= 0.0 || r == 0.0 {
            return LineContact::default();
        }
        let nrm = [d[0] / r, d[1] / r];
        let v = [vj[0] - vi[0], vj[1] - vi[1]];
        let rate_m_s = nrm[0] * v[0] + nrm[1] * v[1];
        // Eq. 36 with the damping of eq. 23 (`hertz_force_n`), the power taken once.
        let elastic_n = self.line_stiffness * penetration_m.powf(LINE_EXPONENT);
        let normal_n = (elastic_n * (1.0 + 1.5 * self.damping_s_m * rate_m_s)).max(0.0);
        LineContact {
            normal_n,
            elastic_n,
            nrm,
            rate_m_s,
            damping_n_s_m: if normal_n > 0.0 {
                1.5 * self.damping_s_m * elastic_n
            } else {
                0.0
            },
        }
    }

    /// One kick–drift–kick substep (velocity Verlet, first same as last): half a kick with the
    /// accelerations the state holds, the positions drifted at the half-step velocities, the
    /// outer races advanced, then one evaluation at the new positions (velocities predicted a
    /// full kick on) and the second half-kick with its accelerations. The inner race's damping
    /// (line contact, ball set) is implicit in that kick, so the race's stiff, damped mode on
    /// its two contacts stays stable up to the step's undamped limit ω h < 2.
    fn substep(&mut self, state: &mut State, held: &Held, h: f64, out: &mut Outputs) {
        let n = self.n;
        let half_h = 0.5 * h;
        let drive_rad_s2 = held.drive_torque_n_m / self.polar_inertia_kg_m2;
        let drag_rad_s2 = held.drag_n_m.map(|d| d / self.inner_inertia_kg_m2);
        // The first half-kick and the drift.
        {
            let (p, v) = state.rotor.split_at_mut(n);
            for i in 0..n {
                v[i] += half_h * (state.rotor_accel[i] + self.amb_accel[i]);
                p[i] += h * v[i];
            }
        }
        state.spin_speed_rad_s += half_h * (state.spin_accel_rad_s2 + drive_rad_s2);
        let turned_rad = h * state.spin_speed_rad_s;
        state.spin_angle_rad += turned_rad;
        self.spin_phase = turn_phase(self.spin_phase, turned_rad, state.spin_angle_rad);
        for ((bs, drag), resting) in state.bearings.iter_mut().zip(drag_rad_s2).zip(held.resting) {
            if !resting {
                for k in 0..2 {
                    bs.inner_v_m_s[k] += half_h * bs.inner_a_m_s2[k];
                    bs.inner_xy_m[k] += h * bs.inner_v_m_s[k];
                }
            }
            bs.inner_speed_rad_s += half_h * (bs.inner_spin_accel_rad_s2 + drag);
            let turned_rad = h * bs.inner_speed_rad_s;
            bs.inner_angle_rad = wrap_angle_rad(bs.inner_angle_rad + turned_rad);
            bs.cage_angle_rad = wrap_angle_rad(bs.cage_angle_rad + self.cage_ratio * turned_rad);
        }
        let half = self.half_velocities(state);
        // The outer races (linearly implicit) against the drifted inner races.
        let sfd: [[f64; 2]; BEARINGS] = std::array::from_fn(|b| {
            if held.resting[b] {
                [0.0; 2]
            } else {
                self.advance_outer(state, b, h)
            }
        });
        // Velocities predicted by the rest of the kick, for the forces that depend on them.
        {
            let v = &mut state.rotor[n..];
            for ((v, a), amb) in v.iter_mut().zip(&state.rotor_accel).zip(&self.amb_accel) {
                *v += half_h * (a + amb);
            }
        }
        state.spin_speed_rad_s += half_h * (state.spin_accel_rad_s2 + drive_rad_s2);
        for ((bs, drag), resting) in state.bearings.iter_mut().zip(drag_rad_s2).zip(held.resting) {
            if !resting {
                for k in 0..2 {
                    bs.inner_v_m_s[k] += half_h * bs.inner_a_m_s2[k];
                }
            }
            bs.inner_speed_rad_s += half_h * (bs.inner_spin_accel_rad_s2 + drag);
        }
        let evaluation = self.evaluate(state, held, &half, h);
        // The gyroscopic term again at the velocities the kick then gives, one fixed-point
        // pass of the implicit midpoint: explicit in the kick it makes the rotor's modes grow
        // (by (Ω g h)² a substep), this pass damps them slightly instead.
        {
            let omega = state.spin_speed_rad_s;
            for ((w, a0), a1) in self.w[..n]
                .iter_mut()
                .zip(&state.rotor_accel)
                .zip(&self.acc)
            {
                *w = omega * half_h * (a1 - a0);
            }
            add_product(&mut self.acc, &self.system[n * n..2 * n * n], &self.w[..n]);
        }
        // The second half-kick: v₁ = v_pred + h/2 (a₁ − a₀).
        {
            let v = &mut state.rotor[n..];
            for ((v, a0), a1) in v.iter_mut().zip(&mut state.rotor_accel).zip(&self.acc) {
                *v += half_h * (a1 - *a0);
                *a0 = *a1;
            }
        }
        state.spin_speed_rad_s += half_h * (evaluation.spin_accel_rad_s2 - state.spin_accel_rad_s2);
        state.spin_accel_rad_s2 = evaluation.spin_accel_rad_s2;
        for (b, e) in evaluation.bearings.iter().enumerate() {
            let bs = &mut state.bearings[b];
            if !held.resting[b] {
                for k in 0..2 {
                    bs.inner_v_m_s[k] += half_h * (e.inner_a_m_s2[k] - bs.inner_a_m_s2[k]);
                }
            }
            bs.inner_a_m_s2 = e.inner_a_m_s2;
            bs.inner_speed_rad_s +=
                half_h * (e.inner_spin_accel_rad_s2 - bs.inner_spin_accel_rad_s2);
            bs.inner_spin_accel_rad_s2 = e.inner_spin_accel_rad_s2;
            let st = &self.stations[b];
            let v = [
                state.rotor[n + st.ix] - bs.inner_v_m_s[0],
                state.rotor[n + st.iy] - bs.inner_v_m_s[1],
            ];
            let t = [-e.nrm[1], e.nrm[0]];
            let tangential_m_s = t[0] * v[0] + t[1] * v[1];
            let slip_m_s = tangential_m_s + state.spin_speed_rad_s * self.journal_radius_m
                - bs.inner_speed_rad_s * self.bore_radius_m;
            // The evaluation's flows over the substep it stands for. The friction force acts
            // in the kicks from the half-step before the evaluation to the one after, so its
            // work is F h (s₋ + 2 s + s₊)/4 on the slips at those velocities (s₊ half a kick on
            // with the accelerations just found).
            let slip_rate_m_s2 = t[0]
                * (self.acc[st.ix] + self.amb_accel[st.ix] - bs.inner_a_m_s2[0])
                + t[1] * (self.acc[st.iy] + self.amb_accel[st.iy] - bs.inner_a_m_s2[1])
                + (state.spin_accel_rad_s2 + drive_rad_s2) * self.journal_radius_m
                - (bs.inner_spin_accel_rad_s2 + drag_rad_s2[b]) * self.bore_radius_m;
            let slip_after_m_s = slip_m_s + half_h * slip_rate_m_s2;
            let friction_power_w =
                e.friction_n * 0.25 * (e.slip_before_m_s + 2.0 * slip_m_s + slip_after_m_s);
            let f = &e.flows;
            let drag_w = -held.drag_n_m[b] * bs.inner_speed_rad_s;
            bs.heat_j[0] += (drag_w + f.rolling_power_w) * h;
            bs.heat_j[1] += friction_power_w * h;
            bs.energy_j[0] += friction_power_w * h;
            bs.energy_j[1] += f.damping_power_w * h;
            bs.energy_j[2] += drag_w * h;
            bs.energy_j[4] += -e.friction_n * tangential_m_s * h;
            state.dissipated_j[0] += friction_power_w * h;
            state.dissipated_j[1] += f.damping_power_w * h;
            state.dissipated_j[2] += drag_w * h;
            let o = &mut out.bearings[b];
            o.contact_force_n = e.normal_n;
            o.peak_contact_force_n = o.peak_contact_force_n.max(e.normal_n);
            o.friction_force_n = e.friction_n;
            o.slip_m_s = slip_m_s;
            o.sfd_force_n = sfd[b];
            o.inner_offset_m = [
                bs.inner_xy_m[0] - bs.outer_xy_m[0],
                bs.inner_xy_m[1] - bs.outer_xy_m[1],
            ];
        }
    }

    /// The velocities the slip of the friction law starts from: each journal's and inner race's,
    /// the spin and the inner races' spins.
    fn half_velocities(&self, state: &State) -> HalfVelocities {
        let n = self.n;
        HalfVelocities {
            journal_m_s: std::array::from_fn(|b| {
                let st = &self.stations[b];
                [state.rotor[n + st.ix], state.rotor[n + st.iy]]
            }),
            inner_m_s: state.bearings.map(|bs| bs.inner_v_m_s),
            spin_rad_s: state.spin_speed_rad_s,
            inner_spin_rad_s: state.bearings.map(|bs| bs.inner_speed_rad_s),
        }
    }

    /// Sets the accelerations a state holds to those of its positions and velocities: for a
    /// state made or changed outside the step (its first half-kick takes them).
    pub fn refresh_accelerations(&mut self, state: &mut State) {
        self.spin_phase = phase_of(state.spin_angle_rad);
        let half = self.half_velocities(state);
        let evaluation = self.evaluate(state, &Held::default(), &half, 0.0);
        state.rotor_accel.copy_from_slice(&self.acc);
        state.spin_accel_rad_s2 = evaluation.spin_accel_rad_s2;
        for (bs, e) in state.bearings.iter_mut().zip(&evaluation.bearings) {
            bs.inner_a_m_s2 = e.inner_a_m_s2;
            bs.inner_spin_accel_rad_s2 = e.inner_spin_accel_rad_s2;
        }
    }

    /// The accelerations at the state's positions and (predicted) velocities, less the held
    /// forces: the rotor's into `self.acc`, the rest returned. Each friction force is implicit
    /// in the slip over the substep `h` from `half` (see the module documentation); each inner
    /// race's damping implicit over the second half-kick, from the acceleration the state
    /// holds. With `h` = 0, the explicit accelerations.
    fn evaluate(
        &mut self,
        state: &State,
        held: &Held,
        half: &HalfVelocities,
        h: f64,
    ) -> Evaluation {
        let n = self.n;
        let y = &state.rotor;
        let omega = state.spin_speed_rad_s;
        let mut evaluation = Evaluation::default();
        let mut torque_n_m = 0.0;
        let mut on_journal = [[0.0; 2]; BEARINGS];
        for (b, journal_n) in on_journal.iter_mut().enumerate() {
            let (e, f) = if held.resting[b] {
                (
                    self.resting_evaluation(&state.bearings[b], held, b),
                    [0.0; 2],
                )
            } else {
                self.bearing_evaluation(state, b, held, half, h)
            };
            torque_n_m -= self.journal_radius_m * e.friction_n;
            evaluation.bearings[b] = e;
            *journal_n = f;
        }
        let w = &mut self.w;
        w[..n].copy_from_slice(&y[..n]);
        for i in 0..n {
            w[n + i] = omega * y[n + i];
        }
        let forces = 2 * n;
        for (b, f) in on_journal.iter().enumerate() {
            w[forces + 2 * b..forces + 2 * b + 2].copy_from_slice(f);
        }
        evaluation.spin_accel_rad_s2 = torque_n_m / self.polar_inertia_kg_m2;
        let spin_accel =
            evaluation.spin_accel_rad_s2 + held.drive_torque_n_m / self.polar_inertia_kg_m2;
        let [sin_t, cos_t] = self.spin_phase;
        for (u, f) in self
            .unbalances
            .iter()
            .zip(w[forces + JOURNAL_FORCES..].chunks_exact_mut(2))
        {
            let s = sin_t * u.cos_phase + cos_t * u.sin_phase;
            let c = cos_t * u.cos_phase - sin_t * u.sin_phase;
            f[0] = u.magnitude_kg_m * (omega * omega * c - spin_accel * s);
            f[1] = u.magnitude_kg_m * (omega * omega * s + spin_accel * c);
        }
        self.acc.copy_from_slice(self.gravity_accel.as_slice());
        add_product(&mut self.acc, &self.system, w);
        evaluation
    }

    /// A resting bearing at an evaluation: its races where they are, its inner race's spin
    /// braked by the rolling damping held over the step, which the damping takes as heat.
    fn resting_evaluation(&self, bs: &BearingState, held: &Held, b: usize) -> BearingEvaluation {
        let rolling_power_w = -held.rolling_torque_n_m[b] * bs.inner_speed_rad_s;
        BearingEvaluation {
            inner_a_m_s2: bs.inner_a_m_s2,
            inner_spin_accel_rad_s2: held.rolling_torque_n_m[b] / self.inner_inertia_kg_m2,
            flows: Flows {
                damping_power_w: rolling_power_w,
                rolling_power_w,
            },
            ..BearingEvaluation::default()
        }
    }

    /// Whether a bearing's races are at rest, for a journal out of reach: both slower than
    /// [`RESTING_SPEED_M_S`], and each accelerated less than [`RESTING_ACCEL_M_S2`] by the
    /// forces on it where it stands (the ball set `balls` and gravity on the inner race). If so,
    /// the inner race's acceleration.
    fn resting_accel(&self, bs: &BearingState, balls: &BallSetForce) -> Option<[f64; 2]> {
        let slow = |v: [f64; 2]| length(v) < RESTING_SPEED_M_S;
        let m = self.inner_mass_kg;
        let inner_a_m_s2 = [
            balls.on_inner_n[0] / m,
            balls.on_inner_n[1] / m - self.gravity_m_s2,
        ];
        if !(slow(bs.inner_v_m_s) && slow(bs.outer_v_m_s))
            || length(inner_a_m_s2) >= RESTING_ACCEL_M_S2
        {
            return None;
        }
        if self.support != SupportKind::Fixed {
            let load = self.outer_load(bs, balls);
            let mass = load.mass_kg[0][0].min(load.mass_kg[1][1]);
            if length(load.force_n) >= RESTING_ACCEL_M_S2 * mass {
                return None;
            }
        }
        Some(inner_a_m_s2)
    }

    /// One bearing at an evaluation: its line contact and friction (implicit in the slip) and
    /// its ball set, the inner race's velocity at the kick's end implicit in their damping.
    /// Returns the force on the journal with it.
    fn bearing_evaluation(
        &self,
        state: &State,
        b: usize,
        held: &Held,
        half: &HalfVelocities,
        h: f64,
    ) -> (BearingEvaluation, [f64; 2]) {
        let n = self.n;
        let half_h = 0.5 * h;
        let y = &state.rotor;
        let st = &self.stations[b];
        let bs = &state.bearings[b];
        let c = self.line_contact(
            [y[st.ix], y[st.iy]],
            [y[n + st.ix], y[n + st.iy]],
            bs.inner_xy_m,
            bs.inner_v_m_s,
        );
        let balls = self.ball_set_of(bs);
        let t = [-c.nrm[1], c.nrm[0]];
        // Friction, implicit in the slip from the half-step.
        let (friction_n, slip_before_m_s) = if c.normal_n > 0.0 {
            let hv = [
                half.journal_m_s[b][0] - half.inner_m_s[b][0],
                half.journal_m_s[b][1] - half.inner_m_s[b][1],
            ];
            let slip = t[0] * hv[0] + t[1] * hv[1] + half.spin_rad_s * self.journal_radius_m
                - half.inner_spin_rad_s[b] * self.bore_radius_m;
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
            (f, slip)
        } else {
            (0.0, 0.0)
        };
        // The damping's slope C on the inner race: the line contact's along its normal, the
        // ball set's radial along its own and its rolling damping's along the tangent.
        let tb = [-balls.nrm[1], balls.nrm[0]];
        let ball_damping_n_s_m = if balls.radial_n > 0.0 {
            balls.radial_damping_n_s_m
        } else {
            0.0
        };
        let rolling_n_s_m = if balls.deflection_m > 0.0 {
            balls.rolling_damping_n_m_s / (balls.deflection_m * balls.deflection_m)
        } else {
            0.0
        };
        let mut damping = [[0.0; 2]; 2];
        add_radial_stiffness(&mut damping, c.nrm, c.damping_n_s_m, 0.0);
        add_radial_stiffness(&mut damping, balls.nrm, ball_damping_n_s_m, 0.0);
        add_radial_stiffness(&mut damping, tb, rolling_n_s_m, 0.0);
        let m = self.inner_mass_kg;
        let inner_n = [
            balls.on_inner_n[0] + c.normal_n * c.nrm[0] + friction_n * t[0],
            balls.on_inner_n[1] + c.normal_n * c.nrm[1] + friction_n * t[1] - m * self.gravity_m_s2,
        ];
        // (m + h/2 C) Δ = h/2 (F − m a₀): the velocity past the prediction at the kick's end.
        let a = [
            [m + half_h * damping[0][0], half_h * damping[0][1]],
            [half_h * damping[1][0], m + half_h * damping[1][1]],
        ];
        let r = [
            half_h * (inner_n[0] - m * bs.inner_a_m_s2[0]),
            half_h * (inner_n[1] - m * bs.inner_a_m_s2[1]),
        ];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let delta = [
            (a[1][1] * r[0] - a[0][1] * r[1]) / det,
            (a[0][0] * r[1] - a[1][0] * r[0]) / det,
        ];
        // The contacts at the kick's end velocity: the line contact's on both bodies.
        let along = |u: [f64; 2]| u[0] * delta[0] + u[1] * delta[1];
        let rate_m_s = c.rate_m_s - along(c.nrm);
        let normal_n = if c.normal_n > 0.0 {
            (c.elastic_n * (1.0 + 1.5 * self.damping_s_m * rate_m_s)).max(0.0)
        } else {
            0.0
        };
        let ball_rate_m_s = balls.rate_m_s + along(balls.nrm);
        let radial_n = if balls.radial_n > 0.0 {
            (balls.load_n + ball_damping_n_s_m * ball_rate_m_s).max(0.0)
        } else {
            0.0
        };
        let (relative_rad_s, push_n) = if balls.deflection_m > 0.0 {
            let r = balls.relative_rad_s - along(tb) / balls.deflection_m;
            (r, balls.rolling_damping_n_m_s * r / balls.deflection_m)
        } else {
            (0.0, 0.0)
        };
        let rolling_power_w = balls.rolling_damping_n_m_s * relative_rad_s * relative_rad_s;
        let evaluation = BearingEvaluation {
            inner_a_m_s2: [
                (-radial_n * balls.nrm[0]
                    + push_n * tb[0]
                    + normal_n * c.nrm[0]
                    + friction_n * t[0])
                    / m,
                (-radial_n * balls.nrm[1]
                    + push_n * tb[1]
                    + normal_n * c.nrm[1]
                    + friction_n * t[1])
                    / m
                    - self.gravity_m_s2,
            ],
            inner_spin_accel_rad_s2: (self.bore_radius_m * friction_n
                - balls.rolling_damping_n_m_s * relative_rad_s * self.cage_ratio)
                / self.inner_inertia_kg_m2,
            normal_n,
            friction_n,
            slip_before_m_s,
            nrm: c.nrm,
            flows: Flows {
                damping_power_w: (normal_n - c.elastic_n) * rate_m_s
                    + (radial_n - balls.load_n) * ball_rate_m_s
                    + rolling_power_w,
                rolling_power_w,
            },
        };
        let journal_n = [
            -normal_n * c.nrm[0] - friction_n * t[0],
            -normal_n * c.nrm[1] - friction_n * t[1],
        ];
        (evaluation, journal_n)
    }

    /// One linearly implicit step of an outer race, with K the cage, ball-set and housing
    /// stiffnesses. Returns the film force.
    fn advance_outer(&self, state: &mut State, b: usize, h: f64) -> [f64; 2] {
        if self.support == SupportKind::Fixed {
            return [0.0; 2];
        }
        let bs = state.bearings[b];
        let v = bs.outer_v_m_s;
        let load = self.outer_load(&bs, &self.ball_set_of(&bs));
        let (mass, damping, stiff) = (load.mass_kg, load.damping_n_s_m, load.stiffness_n_m);
        // x' − x = h (v + v')/2 with the forces at x', linearized, and the film damping
        // implicit: (M + hC + h²K/2) v' = M v + h F(x) − h²K v/2. Stable at any substep; on a
        // linear spring the step's map has determinant 1/(1 + (ωh)²/2), a numerical damping
        // ratio of about ωh/4 on the race's oscillation on its cage.
        let mut a = [[0.0; 2]; 2];
        let mut rhs = [0.0; 2];
        for i in 0..2 {
            for k in 0..2 {
                a[i][k] = mass[i][k] + h * damping[i][k] + 0.5 * h * h * stiff[i][k];
            }
            rhs[i] = mass[i][0] * v[0] + mass[i][1] * v[1] + h * load.force_n[i]
                - 0.5 * h * h * (stiff[i][0] * v[0] + stiff[i][1] * v[1]);
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let v_new = [
            (a[1][1] * rhs[0] - a[0][1] * rhs[1]) / det,
            (a[0][0] * rhs[1] - a[1][0] * rhs[0]) / det,
        ];
        let x = bs.outer_xy_m;
        let bs = &mut state.bearings[b];
        bs.outer_v_m_s = v_new;
        bs.outer_xy_m = [
            x[0] + 0.5 * h * (v[0] + v_new[0]),
            x[1] + 0.5 * h * (v[1] + v_new[1]),
        ];
        let mut film_force = load.film_static_n;
        for (k, f) in film_force.iter_mut().enumerate() {
            *f -= damping[k][0] * v_new[0] + damping[k][1] * v_new[1];
        }
        let film_w = -(film_force[0] * v_new[0] + film_force[1] * v_new[1]);
        bs.energy_j[1] += load.housing_damping_w * h;
        bs.energy_j[3] += film_w * h;
        state.dissipated_j[1] += load.housing_damping_w * h;
        state.dissipated_j[3] += film_w * h;
        film_force
    }

    /// The forces on an outer race (not fixed) where it stands, with the ball set `balls` on
    /// it, and their slopes.
    fn outer_load(&self, bs: &BearingState, balls: &BallSetForce) -> OuterLoad {
        let (x, v) = (bs.outer_xy_m, bs.outer_v_m_s);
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
        let mut film_static_n = [0.0; 2];
        let mut housing_damping_w = 0.0;
        if let Some(table) = &self.film {
            let r = length(x);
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
            film_static_n = coefficients.static_force_n;
        }
        OuterLoad {
            mass_kg: mass,
            damping_n_s_m: damping,
            stiffness_n_m: stiff,
            force_n: force,
            film_static_n,
            housing_damping_w,
        }
    }
}

/// The forces on an outer race where it stands (the film's less its damping) and their slopes:
/// mass with the film's added mass, the film's damping, the cage's, ball set's and housing's
/// stiffness.
struct OuterLoad {
    mass_kg: [[f64; 2]; 2],
    damping_n_s_m: [[f64; 2]; 2],
    stiffness_n_m: [[f64; 2]; 2],
    force_n: [f64; 2],
    /// The film's force at no velocity.
    film_static_n: [f64; 2],
    /// The housing contact's damping, where the race meets it.
    housing_damping_w: f64,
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
    /// d(normal force)/d(overlap rate), where the contact is closed.
    damping_n_s_m: f64,
}

/// The ball set's action at a substep.
#[derive(Debug, Clone, Copy, Default)]
struct BallSetForce {
    /// On the inner race (the outer race takes the opposite).
    on_inner_n: [f64; 2],
    /// Elastic radial and axial load (what the drag torque's load term sees).
    load_n: f64,
    axial_n: f64,
    /// Radial force with its damping, and the damping's slope.
    radial_n: f64,
    radial_damping_n_s_m: f64,
    /// H of the rolling damping.
    rolling_damping_n_m_s: f64,
    stiffness_n_m: f64,
    /// The races' offset and its direction, outer to inner, and the offset's rate.
    deflection_m: f64,
    nrm: [f64; 2],
    rate_m_s: f64,
    /// The cage's speed c_r ω_i over the load direction's φ̇.
    relative_rad_s: f64,
    /// The rolling damping's torque on the inner race's spin.
    inner_torque_n_m: f64,
}

/// One bearing's damping flows at an evaluation, over the substep it stands for.
#[derive(Debug, Clone, Copy, Default)]
struct Flows {
    /// Contact damping: line contact, ball set radial and rolling.
    damping_power_w: f64,
    rolling_power_w: f64,
}

/// The half-step velocities a substep's slip starts from.
#[derive(Debug, Clone, Copy)]
struct HalfVelocities {
    journal_m_s: [[f64; 2]; BEARINGS],
    inner_m_s: [[f64; 2]; BEARINGS],
    spin_rad_s: f64,
    inner_spin_rad_s: [f64; BEARINGS],
}

/// What an evaluation gives besides p̈: the spin's and each bearing's accelerations (less the
/// held torques), and each bearing's contact.
#[derive(Debug, Clone, Copy, Default)]
struct Evaluation {
    spin_accel_rad_s2: f64,
    bearings: [BearingEvaluation; BEARINGS],
}

/// One bearing's part of an [`Evaluation`].
#[derive(Debug, Clone, Copy, Default)]
struct BearingEvaluation {
    inner_a_m_s2: [f64; 2],
    inner_spin_accel_rad_s2: f64,
    /// The line contact's normal and friction force, and its normal.
    normal_n: f64,
    friction_n: f64,
    /// The slip at the half-step the friction's interval starts from.
    slip_before_m_s: f64,
    nrm: [f64; 2],
    flows: Flows,
}

/// acc += A w for A column-major with acc.len() rows, four rows at a time so that their sums
/// stay in registers over the columns.
fn add_product(acc: &mut [f64], a: &[f64], w: &[f64]) {
    let rows = acc.len();
    let mut block = acc.chunks_exact_mut(4);
    let mut first = 0;
    for out in &mut block {
        let mut sum = [0.0; 4];
        for (column, &wj) in a.chunks_exact(rows).zip(w) {
            let c = &column[first..first + 4];
            for q in 0..4 {
                sum[q] += c[q] * wj;
            }
        }
        for (o, s) in out.iter_mut().zip(sum) {
            *o += s;
        }
        first += 4;
    }
    for (k, o) in block.into_remainder().iter_mut().enumerate() {
        let row = first + k;
        *o += a
            .chunks_exact(rows)
            .zip(w)
            .map(|(c, wj)| c[row] * wj)
            .sum::<f64>();
    }
}

/// |v|. Lengths here are of micrometres to metres and speeds of metres a second, far from where
/// `hypot`'s rescaling matters (beyond 1e±150), and the plain square root costs a fraction of it.
fn length(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// [sin, cos] of an angle.
fn phase_of(angle_rad: f64) -> [f64; 2] {
    let (sin, cos) = angle_rad.sin_cos();
    [sin, cos]
}

/// The phase [sin θ, cos θ] turned by δ to θ + δ = `angle_rad` by the angle-sum formulas, with
/// sin δ and cos δ from their Taylor series to δ¹¹ and δ¹² (below 3e-18 for |δ| ≤ 1/4, about
/// an ulp a turn); a larger turn takes the sine and cosine of `angle_rad`.
fn turn_phase(phase: [f64; 2], turned_rad: f64, angle_rad: f64) -> [f64; 2] {
    if turned_rad.abs() > 0.25 {
        return phase_of(angle_rad);
    }
    // Σ (−δ²)ᵏ/(2k+1)! and Σ (−δ²)ᵏ/(2k)!, by Horner's rule in δ².
    const SIN: [f64; 6] = [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
    ];
    const COS: [f64; 7] = [
        1.0,
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
    ];
    let d2 = turned_rad * turned_rad;
    let horner = |c: &[f64]| c.iter().rev().fold(0.0, |acc, &k| acc * d2 + k);
    let sin_d = turned_rad * horner(&SIN);
    let cos_d = horner(&COS);
    let [s, c] = phase;
    [s * cos_d + c * sin_d, c * cos_d - s * sin_d]
}

/// `angle_rad.rem_euclid(TAU)`, bit for bit: an angle a substep's turn (under a turn) took
/// out of [0, 2π) comes back by one exact addition (Sterbenz), without `fmod`'s call.
fn wrap_angle_rad(angle_rad: f64) -> f64 {
    if (0.0..TAU).contains(&angle_rad) {
        angle_rad
    } else if (TAU..2.0 * TAU).contains(&angle_rad) {
        angle_rad - TAU
    } else if (-TAU..0.0).contains(&angle_rad) {
        // The sum may round up to 2π itself, as `rem_euclid` does.
        angle_rad + TAU
    } else {
        angle_rad.rem_euclid(TAU)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Turning the phase substep by substep follows sin and cos of the summed angle: 40,000
    /// turns (a second of substeps in contact at 10 kHz) of up to 1/4 rad (20,000 rpm turns
    /// 0.05 rad in a 25 µs substep) drift less than 1e-12, and a turn past 1/4 rad takes the
    /// angle's own sine and cosine.
    #[test]
    fn turned_phase_follows_the_angle() {
        let mut angle_rad = 0.3_f64;
        let mut phase = phase_of(angle_rad);
        for k in 0..40_000 {
            let turned_rad = 0.25 * ((k as f64 * 0.37).sin());
            angle_rad += turned_rad;
            phase = turn_phase(phase, turned_rad, angle_rad);
        }
        let (sin, cos) = angle_rad.sin_cos();
        assert!((phase[0] - sin).abs() < 1e-12 && (phase[1] - cos).abs() < 1e-12);
        assert_eq!(turn_phase([0.0, 1.0], 0.5, 2.0), phase_of(2.0));
    }

    /// The wrap equals `rem_euclid(2π)` on angles a turn takes out of [0, 2π) and beyond.
    #[test]
    fn wrapped_angle_is_the_euclidean_remainder() {
        for a in [
            0.0,
            1.0,
            TAU - 1e-15,
            TAU,
            TAU + 0.5,
            2.0 * TAU - 1e-12,
            -1e-300,
            -0.5,
            -TAU + 1e-9,
            3.0 * TAU + 0.1,
            -7.0,
        ] {
            assert_eq!(wrap_angle_rad(a), a.rem_euclid(TAU), "{a}");
        }
    }

    /// The blocked product equals nalgebra's, for row counts with and without a remainder.
    #[test]
    fn add_product_is_the_matrix_product() {
        for (rows, columns) in [(12, 34), (7, 5), (3, 4), (8, 1)] {
            let a = DMatrix::from_fn(rows, columns, |i, j| ((i * 7 + j * 3) % 11) as f64 - 4.5);
            let w = DVector::from_fn(columns, |j, _| 0.25 * j as f64 - 1.0);
            let start = DVector::from_fn(rows, |i, _| i as f64);
            let mut acc = start.as_slice().to_vec();
            add_product(&mut acc, a.as_slice(), w.as_slice());
            let expected = &start + &a * &w;
            for (got, want) in acc.iter().zip(expected.iter()) {
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "{rows}x{columns}"
                );
            }
        }
    }
}
