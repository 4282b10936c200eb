//! The reduced model's inputs, state and outputs: plain data, copied in and out of a step.

use super::*;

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

    /// Powered, amplifiers and levitation on, the drive holding `speed_rad_s`: the levitated
    /// machine's inputs.
    pub fn levitating(speed_rad_s: f64) -> Self {
        Self {
            powered: true,
            amplifiers_enabled: true,
            levitation_enabled: true,
            drive_enabled: true,
            speed_setpoint_rad_s: speed_rad_s,
            brake: false,
        }
    }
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
    /// Inner-race acceleration at this state (what the next substep's first half-kick takes).
    pub inner_a_m_s2: [f64; 2],
    /// Inner-race spin acceleration at this state, less the drag torque held over a step.
    pub inner_spin_accel_rad_s2: f64,
    /// Outer-race centre.
    pub outer_xy_m: [f64; 2],
    /// Outer-race velocity.
    pub outer_v_m_s: [f64; 2],
    /// Thermal lumps (eq. 48).
    pub temperatures_c: [f64; LUMPS],
    /// Heat (drag, sliding) into the network since its last update.
    pub heat_j: [f64; 2],
    /// This bearing's energy so far, in [`BEARING_ENERGY_TERMS`] order (friction, contact
    /// damping, drag, damper film, the whirl's drive).
    pub energy_j: [f64; BEARING_ENERGY_TERMS],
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
    /// p̈ at this state, less the magnetic bearings' forces held over a step (what the next
    /// substep's first half-kick takes: the step's last evaluation is the next one's first).
    pub rotor_accel: Vec<f64>,
    /// Spin acceleration at this state, less the drive's and the brake's torque.
    pub spin_accel_rad_s2: f64,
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
    /// The bearing rested over the step: its races held at their equilibrium, only the inner
    /// race's spin stepped (its journal out of reach, the races still).
    pub resting: bool,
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
