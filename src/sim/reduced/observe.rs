//! What the reduced model shows of a state: the drop observables, the energy by kind, the
//! ball temperature.

use super::*;

impl ReducedModel {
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
