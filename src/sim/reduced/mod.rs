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

/// ω_max·h of the free rotor's RK4 substep (RK4 is stable to 2.78).
const FREE_STABILITY_PRODUCT: f64 = 2.0;

/// ω·h of the inner race's mode (at the static load rating) in an RK4 substep in contact:
/// within RK4's stability limit of 2√2, about 3 substeps a cycle. The ringing an impact leaves
/// in the race is damped by RK4 rather than resolved (the first impacts' peak force 7% low);
/// the whirl is carried: on the soft support a substep a quarter as long moves the medians of
/// eight drops by under 2% (tests/physics/reduced_drop.rs).
const INNER_STABILITY_PRODUCT: f64 = 2.0;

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
    /// Column-major n × (2n + 8 + 2u) [−M⁻¹K | −M⁻¹G | M⁻¹ at the journals and the magnetic
    /// bearings | M⁻¹Tᵀe_x, M⁻¹Tᵀe_y of each unbalance], applied to w = [p; Ω ṗ; the forces at
    /// the journals and magnetic bearings; each unbalance's force] column by column, so the
    /// inner loop runs over independent rows and vectorizes.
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

/// Coordinates that forces act on: each journal's and each magnetic bearing's x and y.
const FORCED: usize = 4 * BEARINGS;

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
        let balls: [BallSetForce; BEARINGS] =
            std::array::from_fn(|b| self.ball_set_of(&state.bearings[b]));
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
        let mut line = None;
        for _ in 0..substeps {
            line = Some(self.substep(state, &mut held, h, line, out));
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
        LineContact {
            normal_n: (elastic_n * (1.0 + 1.5 * self.damping_s_m * rate_m_s)).max(0.0),
            elastic_n,
            nrm,
            rate_m_s,
            tangential_m_s: -nrm[1] * v[0] + nrm[0] * v[1],
        }
    }

    /// One substep; `line`, where given, holds the line contacts at its start (the previous
    /// substep's last, which the outer races' advance leaves as they were). Returns those at its
    /// end.
    fn substep(
        &mut self,
        state: &mut State,
        held: &mut Held,
        h: f64,
        line: Option<[LineContact; BEARINGS]>,
        out: &mut Outputs,
    ) -> [LineContact; BEARINGS] {
        let n = self.n;
        let base = 2 * n + 2;
        for b in 0..BEARINGS {
            held.outer_xy_m[b] = state.bearings[b].outer_xy_m;
            held.outer_v_m_s[b] = state.bearings[b].outer_v_m_s;
        }
        // The contacts at the substep's start: for the friction and RK4's first stage.
        let start: [(LineContact, BallSetForce); BEARINGS] = std::array::from_fn(|b| {
            let st = &self.stations[b];
            let bs = &state.bearings[b];
            let j = [state.rotor[st.ix], state.rotor[st.iy]];
            let vj = [state.rotor[n + st.ix], state.rotor[n + st.iy]];
            (
                match line {
                    Some(given) => given[b],
                    None => self.line_contact(j, vj, bs.inner_xy_m, bs.inner_v_m_s),
                },
                self.ball_set_of(bs),
            )
        });
        // Friction coefficient of the substep, implicit in the slip (see the module
        // documentation); the Stribeck law's at the slip where the contact is still open.
        for (b, (c, balls)) in start.iter().enumerate() {
            let st = &self.stations[b];
            let omega_i = state.bearings[b].inner_speed_rad_s;
            held.inner_speed_rad_s[b] = omega_i;
            let slip = c.tangential_m_s + state.spin_speed_rad_s * self.journal_radius_m
                - omega_i * self.bore_radius_m;
            if c.normal_n <= 0.0 {
                held.friction_coefficient[b] = self.friction.coefficient(slip);
                continue;
            }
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
            let contacts = if s == 0 { Some(&start) } else { None };
            self.flows[s] = self.rotor_derivative(held, stage_time[s], contacts, &mut k);
            if s < 3 {
                for ((stage, y0), ki) in self.stage.iter_mut().zip(&self.y0).zip(&k) {
                    *stage = y0 + weights[s] * h * ki;
                }
            }
            self.k[s] = k;
        }
        let [k1, k2, k3, k4] = &self.k;
        for ((((y, a), b), c), d) in self.y0.iter_mut().zip(k1).zip(k2).zip(k3).zip(k4) {
            *y += h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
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
            bs.energy_j[0] += friction_power_w * h;
            bs.energy_j[1] += damping_power_w * h;
            bs.energy_j[2] += drag_w * h;
            bs.energy_j[4] += mean(b, |f| f.whirl_power_w) * h;
            state.dissipated_j[0] += friction_power_w * h;
            state.dissipated_j[1] += damping_power_w * h;
            state.dissipated_j[2] += drag_w * h;
        }
        // The outer races (linearly implicit) against the new inner races.
        let mut end = [LineContact::default(); BEARINGS];
        for (b, c) in end.iter_mut().enumerate() {
            let sfd = self.advance_outer(state, b, h);
            let st = &self.stations[b];
            let bs = &state.bearings[b];
            let j = [state.rotor[st.ix], state.rotor[st.iy]];
            let vj = [state.rotor[n + st.ix], state.rotor[n + st.iy]];
            *c = self.line_contact(j, vj, bs.inner_xy_m, bs.inner_v_m_s);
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
        end
    }

    /// d/dt of [p, ṗ, θ, Ω, then each inner race's x, y, ẋ, ẏ] at `self.stage`, `tau_s` into
    /// the substep (the outer races moving on at their velocity from its start); the flows of
    /// each bearing at that stage. `contacts`, where given, are the stage's contacts, already
    /// evaluated.
    fn rotor_derivative(
        &mut self,
        held: &Held,
        tau_s: f64,
        contacts: Option<&[(LineContact, BallSetForce); BEARINGS]>,
        dy: &mut [f64],
    ) -> [Flows; BEARINGS] {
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
            let (c, balls) = match contacts {
                Some(given) => given[b],
                None => {
                    let j = ([y[st.ix], y[st.iy]], [y[n + st.ix], y[n + st.iy]]);
                    let moved = [o[0] + tau_s * vo[0], o[1] + tau_s * vo[1]];
                    (
                        self.line_contact(j.0, j.1, i, vi),
                        self.ball_set(i, vi, moved, vo, omega_i),
                    )
                }
            };
            let friction = held.friction_coefficient[b] * c.normal_n;
            let t = [-c.nrm[1], c.nrm[0]];
            *journal_n = [
                -c.normal_n * c.nrm[0] - friction * t[0],
                -c.normal_n * c.nrm[1] - friction * t[1],
            ];
            torque -= self.journal_radius_m * friction;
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
                whirl_power_w: -friction * c.tangential_m_s,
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
        let forces = 2 * n;
        for (b, f) in on_journal.iter().enumerate() {
            w[forces + 2 * b..forces + 2 * b + 2].copy_from_slice(f);
        }
        for (a, f) in held.amb_force_n.iter().enumerate() {
            w[forces + 2 * (BEARINGS + a)..forces + 2 * (BEARINGS + a) + 2].copy_from_slice(f);
        }
        let spin_accel = torque / self.polar_inertia_kg_m2;
        let (sin_t, cos_t) = y[2 * n].sin_cos();
        for (u, f) in self
            .unbalances
            .iter()
            .zip(w[forces + FORCED..].chunks_exact_mut(2))
        {
            let s = sin_t * u.cos_phase + cos_t * u.sin_phase;
            let c = cos_t * u.cos_phase - sin_t * u.sin_phase;
            f[0] = u.magnitude_kg_m * (omega * omega * c - spin_accel * s);
            f[1] = u.magnitude_kg_m * (omega * omega * s + spin_accel * c);
        }
        dy[..n].copy_from_slice(&y[n..2 * n]);
        let acc = &mut dy[n..2 * n];
        acc.copy_from_slice(self.gravity_accel.as_slice());
        add_product(acc, &self.system, w);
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
        let balls = self.ball_set_of(&bs);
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
        let film_w = -(film_force[0] * v_new[0] + film_force[1] * v_new[1]);
        bs.energy_j[1] += housing_damping_w * h;
        bs.energy_j[3] += film_w * h;
        state.dissipated_j[1] += housing_damping_w * h;
        state.dissipated_j[3] += film_w * h;
        film_force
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
    /// The friction's power on the journal's motion relative to the race.
    whirl_power_w: f64,
    rolling_torque_n_m: f64,
    /// Contact damping: line contact, ball set radial and rolling.
    damping_power_w: f64,
    rolling_power_w: f64,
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
