//! A radial active magnetic bearing with its amplifiers, DC bus and the levitating position
//! loop that the emulator stands in for (the real-time model's actuator; not in the paper,
//! whose drop starts with the bearings already off).
//!
//! Per axis: the linearised bearing force F = k_i i + k_x x (Schweitzer & Maslen, *Magnetic
//! Bearings*, ch. 2: k_i the current gain, k_x > 0 the negative stiffness of the bias field). The
//! amplifier drives the coil current toward its reference with the bandwidth of its current loop,
//! its slew limited to V_bus/L; when it is disabled, or the bus has collapsed, the current decays
//! through the coil's own L/R. The position loop is a PID on the displacement at the bearing.
//! The DC bus holds its voltage while power is good and discharges with a time constant after
//! power is lost. All state is explicit and the step is allocation-free.

use serde::Serialize;

use crate::config::AmbParams;

/// The bus, shared by the amplifiers of all bearings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bus {
    /// Voltage.
    pub voltage_v: f64,
    /// Whether mains power is present.
    pub powered: bool,
}

/// One axis's state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct AxisState {
    /// Coil control current.
    pub current_a: f64,
    /// Integral of the displacement (the PID's integrator).
    pub integral_m_s: f64,
    /// How far the bias flux has fallen from nominal, 1 − i_bias/i_bias,0 (0 while driven).
    /// Current gain and negative stiffness scale with the bias as b and b² (F ∝ (i_b ± i)²).
    pub bias_deficit: f64,
}

/// Inputs of one axis at a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisInput {
    /// Rotor displacement at the bearing.
    pub position_m: f64,
    /// Its velocity.
    pub velocity_m_s: f64,
    /// Whether the controller enables the amplifier.
    pub amplifier_enabled: bool,
}

impl Bus {
    /// A charged, powered bus.
    pub fn charged(params: &AmbParams) -> Self {
        Self {
            voltage_v: params.bus_voltage_v,
            powered: true,
        }
    }

    /// Advances the bus by `dt_s`: held at nominal while powered, discharging exactly as
    /// V e^(−dt/τ) after power loss.
    pub fn step(&mut self, params: &AmbParams, dt_s: f64) {
        self.voltage_v = if self.powered {
            params.bus_voltage_v
        } else {
            self.voltage_v * (-dt_s / params.bus_time_constant_s).exp()
        };
    }

    /// Power-good: the bus above its undervoltage threshold.
    pub fn power_good(&self, params: &AmbParams) -> bool {
        self.voltage_v > params.bus_undervoltage_v
    }
}

impl AmbParams {
    /// The levitating controller's current reference for an axis (PID), with `bias_a` the
    /// feed-forward current that carries a static load (e.g. the rotor's weight share / k_i).
    pub fn current_reference_a(&self, state: &AxisState, input: &AxisInput, bias_a: f64) -> f64 {
        let i = bias_a
            - self.kp_a_m * input.position_m
            - self.kd_a_s_m * input.velocity_m_s
            - self.ki_a_m_s * state.integral_m_s;
        i.clamp(-self.max_current_a, self.max_current_a)
    }

    /// Advances one axis by `dt_s` (semi-implicit: the current lag is integrated exactly) and
    /// returns the bearing force on the rotor at the end of the step.
    pub fn step_axis(
        &self,
        state: &mut AxisState,
        input: &AxisInput,
        bus: &Bus,
        bias_a: f64,
        dt_s: f64,
    ) -> f64 {
        let driving = input.amplifier_enabled && bus.power_good(self);
        if driving {
            state.integral_m_s += input.position_m * dt_s;
            let target = self.current_reference_a(state, input, bias_a);
            let tau = 1.0 / (2.0 * std::f64::consts::PI * self.current_bandwidth_hz);
            let lagged = target + (state.current_a - target) * (-dt_s / tau).exp();
            // The coil cannot change faster than the bus voltage allows: |di/dt| ≤ V/L.
            let slew = bus.voltage_v / self.coil_inductance_h * dt_s;
            state.current_a += (lagged - state.current_a).clamp(-slew, slew);
            state.bias_deficit *= (-dt_s / tau).exp();
        } else {
            // Free-wheeling coils: control and bias currents decay through L/R.
            let decay = (-dt_s * self.coil_resistance_ohm / self.coil_inductance_h).exp();
            state.current_a *= decay;
            state.bias_deficit = 1.0 - (1.0 - state.bias_deficit) * decay;
        }
        self.force_n(state.current_a, input.position_m, 1.0 - state.bias_deficit)
    }

    /// F = b k_i i + b² k_x x with b the bias fraction (1 at nominal bias).
    pub fn force_n(&self, current_a: f64, position_m: f64, bias_fraction: f64) -> f64 {
        bias_fraction
            * (self.current_gain_n_a * current_a
                + bias_fraction * self.negative_stiffness_n_m * position_m)
    }
}
