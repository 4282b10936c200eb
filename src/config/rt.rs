//! The `[rt]` section: the real-time emulator's solver thread and its reduced model.

use serde::{Deserialize, Serialize};

use super::{Invalid, SupportKind, positive};
use crate::rt::fixed_step::OverrunPolicy;

/// Default of [`RtConfig::max_penetration_m`]: 1.5 mm. The penetration |journal| − clearance
/// of a drop is the contact's deflection (tens of µm) plus the outer race's travel on its
/// support, at most the damper's clearance (0.254 mm in the paper's Table 5): the paper's drops
/// stay under 0.3 mm. Five times that is still an order of magnitude short of what a destroyed
/// bearing would let the journal travel (the 19 mm balls of Table 4 gone), so the limit trips
/// on a runaway model long before its numbers stop meaning anything, and never on a drop.
pub const DEFAULT_MAX_PENETRATION_M: f64 = 1.5e-3;

/// Set-up of the real-time emulator. Every key has a default, so a machine file may leave the
/// section out.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtConfig {
    /// Solver step rate (the position loop of the magnetic bearings runs at this rate).
    pub rate_hz: f64,
    /// What the loop does after a step that ends past the next deadline.
    pub overrun: OverrunPolicy,
    /// Outer-race support of the emulated machine; `[drop].support` when absent.
    pub support: Option<SupportKind>,
    /// Fixed-interface modes kept in the reduced rotor (on top of the static correction).
    pub kept_modes: usize,
    /// Longest internal substep while a journal is in (or about to reach) contact; where the
    /// step is shorter (e.g. 50 kHz against the default 50 µs), a step is one substep.
    pub contact_substep_s: f64,
    /// Interval of the thermal network's update.
    pub thermal_interval_s: f64,
    /// Every how many steps the state goes out over shared memory.
    pub publish_every_steps: u32,
    /// Every how many steps the state goes to the log (timing is logged every step).
    pub log_every_steps: u32,
    /// Capacity of the queue to the logger thread, in records.
    pub log_queue_capacity: usize,
    /// SCHED_FIFO priority of the solver thread (1-99); none to stay in the default class.
    pub fifo_priority: Option<i32>,
    /// CPU the solver thread is pinned to; none to leave it free.
    pub cpu: Option<usize>,
    /// Lock the process's memory (mlockall) so the solver never page-faults.
    pub lock_memory: bool,
    /// Last part of each wait the solver spins instead of sleeping (a sleep on a VM overshoots
    /// by tens of microseconds; spinning costs CPU, which RT throttling caps at 95%).
    pub spin_wait_us: f64,
    /// Name of the shared-memory service instance (`touchdown monitor --instance`).
    pub instance: String,
    /// Largest torque of the spindle drive (present while mains power is).
    pub drive_torque_n_m: f64,
    /// Proportional gain of the drive's speed loop.
    pub drive_gain_n_m_s: f64,
    /// Torque of the spindle brake.
    pub brake_torque_n_m: f64,
    /// Every how many steps the CAN bridge gets a state sample to send as feedback (10 at
    /// 10 kHz: the protocol's 1 kHz).
    pub can_feedback_every_steps: u32,
    /// The controller's heartbeat counts as lost after this long without one.
    pub controller_heartbeat_timeout_ms: f64,
    /// Largest penetration |journal| − clearance the model may reach before it stops the run
    /// as runaway (a numerical fault, or a machine that is no longer the one configured).
    pub max_penetration_m: f64,
    /// How much real time a run may lose before its controller checks cannot be trusted.
    pub budget: RealTimeBudget,
}

/// The `[rt.budget]` section: how much real time a run may lose and still judge its
/// controller. A step woken later than `max_lateness_ms` has lost real time: a check of the
/// controller timed in simulated time across it (a shutdown's latency, what it was for, whether
/// the drop was seen) measures the emulator as much as the controller, so it is INCONCLUSIVE,
/// never a FAIL. A run with more than `max_overrun_fraction` of its steps overrunning is not a
/// real-time run at all: all of those checks are INCONCLUSIVE. Steps before
/// `startup_allowance_s` count for neither (threads, caches and pages warming up). HIL
/// benches draw the same line: Simulink Real-Time stops past a set number of overruns,
/// VeriStand reports late loops as a channel.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealTimeBudget {
    /// A step woken later than this past its deadline has lost real time.
    pub max_lateness_ms: f64,
    /// Largest fraction of the steps after the allowance that may overrun.
    pub max_overrun_fraction: f64,
    /// Simulated time at the start that counts for neither.
    pub startup_allowance_s: f64,
}

impl Default for RealTimeBudget {
    fn default() -> Self {
        Self {
            max_lateness_ms: 2.0,
            max_overrun_fraction: 0.5,
            startup_allowance_s: 0.1,
        }
    }
}

impl Default for RtConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10_000.0,
            overrun: OverrunPolicy::CatchUp,
            support: None,
            kept_modes: 4,
            contact_substep_s: 50e-6,
            thermal_interval_s: 1e-3,
            publish_every_steps: 10,
            log_every_steps: 10,
            log_queue_capacity: 1 << 16,
            fifo_priority: Some(80),
            cpu: None,
            lock_memory: true,
            spin_wait_us: 50.0,
            instance: "default".to_string(),
            drive_torque_n_m: 20.0,
            drive_gain_n_m_s: 1.0,
            brake_torque_n_m: 50.0,
            can_feedback_every_steps: 10,
            controller_heartbeat_timeout_ms: 300.0,
            max_penetration_m: DEFAULT_MAX_PENETRATION_M,
            budget: RealTimeBudget::default(),
        }
    }
}

impl RtConfig {
    /// The solver step, as the model integrates it.
    pub fn step_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The solver step as the loop's clock keeps it: [`RtConfig::step_s`] to the nearest
    /// nanosecond (exact at the rates that divide 1 GHz, 10 kHz and 50 kHz among them).
    pub fn step_period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    pub(crate) fn validate(&self, key: &str) -> Result<(), Invalid> {
        for (name, v) in [
            ("rate_hz", self.rate_hz),
            ("contact_substep_s", self.contact_substep_s),
            ("thermal_interval_s", self.thermal_interval_s),
        ] {
            positive(&format!("{key}.{name}"), v)?;
        }
        super::non_negative(&format!("{key}.drive_torque_n_m"), self.drive_torque_n_m)?;
        super::non_negative(&format!("{key}.spin_wait_us"), self.spin_wait_us)?;
        super::non_negative(&format!("{key}.brake_torque_n_m"), self.brake_torque_n_m)?;
        super::non_negative(&format!("{key}.drive_gain_n_m_s"), self.drive_gain_n_m_s)?;
        if !(100.0..=100_000.0).contains(&self.rate_hz) {
            return Err(Invalid::new(
                format!("{key}.rate_hz"),
                format!("{} Hz is outside 100 Hz to 100 kHz", self.rate_hz),
            ));
        }
        if self.thermal_interval_s < self.step_s() {
            return Err(Invalid::new(
                format!("{key}.thermal_interval_s"),
                format!("{} s is shorter than the step", self.thermal_interval_s),
            ));
        }
        for (name, every) in [
            ("publish_every_steps", self.publish_every_steps),
            ("log_every_steps", self.log_every_steps),
            ("can_feedback_every_steps", self.can_feedback_every_steps),
        ] {
            if every == 0 {
                return Err(Invalid::new(format!("{key}.{name}"), "must be at least 1"));
            }
        }
        positive(&format!("{key}.max_penetration_m"), self.max_penetration_m)?;
        if self.max_penetration_m > 0.1 {
            return Err(Invalid::new(
                format!("{key}.max_penetration_m"),
                format!(
                    "{} m is more than 0.1 m: no bearing of a rotor lets the journal travel that \
                     far, so the limit would never catch a runaway",
                    self.max_penetration_m
                ),
            ));
        }
        positive(
            &format!("{key}.controller_heartbeat_timeout_ms"),
            self.controller_heartbeat_timeout_ms,
        )?;
        if self.log_queue_capacity < 16 {
            return Err(Invalid::new(
                format!("{key}.log_queue_capacity"),
                format!(
                    "{} records is too small (at least 16)",
                    self.log_queue_capacity
                ),
            ));
        }
        if let Some(p) = self.fifo_priority
            && !(1..=99).contains(&p)
        {
            return Err(Invalid::new(
                format!("{key}.fifo_priority"),
                format!("{p} is outside SCHED_FIFO's 1 to 99"),
            ));
        }
        if self.instance.is_empty()
            || !self
                .instance
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(Invalid::new(
                format!("{key}.instance"),
                format!(
                    "\"{}\" must be non-empty letters, digits, '-' or '_'",
                    self.instance
                ),
            ));
        }
        positive(
            &format!("{key}.budget.max_lateness_ms"),
            self.budget.max_lateness_ms,
        )?;
        super::non_negative(
            &format!("{key}.budget.startup_allowance_s"),
            self.budget.startup_allowance_s,
        )?;
        if !(0.0..=1.0).contains(&self.budget.max_overrun_fraction) {
            return Err(Invalid::new(
                format!("{key}.budget.max_overrun_fraction"),
                format!(
                    "{} is not a fraction from 0 to 1",
                    self.budget.max_overrun_fraction
                ),
            ));
        }
        if let OverrunPolicy::AbortAfter(0) = self.overrun {
            return Err(Invalid::new(
                format!("{key}.overrun.limit"),
                "abort_after needs a limit of at least 1",
            ));
        }
        Ok(())
    }
}
