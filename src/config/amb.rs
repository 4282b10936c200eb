//! The `[amb]` section: the radial magnetic bearings, their amplifiers, bus and levitating loop.

use serde::{Deserialize, Serialize};

use super::{Invalid, RotorConfig, positive};

/// The magnetic bearings of the machine (alike at every position).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AmbConfig {
    /// Axial positions of the radial bearings; each must be at a node.
    pub positions_m: Vec<f64>,
    /// The bearing, amplifier, bus and loop constants.
    #[serde(flatten)]
    pub params: AmbParams,
}

impl AmbConfig {
    pub(crate) fn validate(&self, key: &str, rotor: &RotorConfig) -> Result<(), Invalid> {
        if self.positions_m.len() < 2 {
            return Err(Invalid::new(
                format!("{key}.positions_m"),
                "needs two radial bearings to levitate the rotor",
            ));
        }
        for (i, &p) in self.positions_m.iter().enumerate() {
            rotor.require_node(&format!("{key}.positions_m[{i}]"), p)?;
        }
        let a = &self.params;
        for (name, v) in [
            ("current_gain_n_a", a.current_gain_n_a),
            ("coil_inductance_h", a.coil_inductance_h),
            ("coil_resistance_ohm", a.coil_resistance_ohm),
            ("current_bandwidth_hz", a.current_bandwidth_hz),
            ("max_current_a", a.max_current_a),
            ("kp_a_m", a.kp_a_m),
            ("kd_a_s_m", a.kd_a_s_m),
            ("bus_voltage_v", a.bus_voltage_v),
            ("bus_time_constant_s", a.bus_time_constant_s),
        ] {
            positive(&format!("{key}.{name}"), v)?;
        }
        super::non_negative(
            &format!("{key}.negative_stiffness_n_m"),
            a.negative_stiffness_n_m,
        )?;
        super::non_negative(&format!("{key}.ki_a_m_s"), a.ki_a_m_s)?;
        // The closed loop needs a positive net stiffness k_i k_p − k_x (Routh–Hurwitz).
        let net = a.current_gain_n_a * a.kp_a_m - a.negative_stiffness_n_m;
        if net <= 0.0 {
            return Err(Invalid::new(
                format!("{key}.kp_a_m"),
                format!(
                    "k_i·k_p = {:.4e} N/m does not exceed the negative stiffness k_x = {:.4e} N/m: the rotor cannot levitate",
                    a.current_gain_n_a * a.kp_a_m,
                    a.negative_stiffness_n_m
                ),
            ));
        }
        if !(a.bus_undervoltage_v > 0.0 && a.bus_undervoltage_v < a.bus_voltage_v) {
            return Err(Invalid::new(
                format!("{key}.bus_undervoltage_v"),
                format!(
                    "{} V must lie between 0 and bus_voltage_v {} V",
                    a.bus_undervoltage_v, a.bus_voltage_v
                ),
            ));
        }
        Ok(())
    }
}

/// Constants of one radial bearing (both axes alike).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AmbParams {
    /// Current gain k_i.
    pub current_gain_n_a: f64,
    /// Negative stiffness k_x.
    pub negative_stiffness_n_m: f64,
    /// Coil inductance L.
    pub coil_inductance_h: f64,
    /// Coil resistance R.
    pub coil_resistance_ohm: f64,
    /// Bandwidth of the amplifier's current loop (a first-order lag 1/(2πf)).
    pub current_bandwidth_hz: f64,
    /// Largest control current.
    pub max_current_a: f64,
    /// Proportional gain of the position loop (A/m).
    pub kp_a_m: f64,
    /// Derivative gain (A·s/m).
    pub kd_a_s_m: f64,
    /// Integral gain (A/(m·s)).
    pub ki_a_m_s: f64,
    /// Nominal bus voltage.
    pub bus_voltage_v: f64,
    /// Discharge time constant of the bus after power loss.
    pub bus_time_constant_s: f64,
    /// Below this voltage power-good drops and the amplifiers cannot drive.
    pub bus_undervoltage_v: f64,
}
