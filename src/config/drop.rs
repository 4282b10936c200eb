//! The `[drop]` section: how the high-fidelity drop is set up and integrated.

use serde::{Deserialize, Serialize};

use super::{Invalid, RotorConfig, positive};

/// How each auxiliary bearing's outer race is held (paper, section 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SupportKind {
    /// Outer race fixed to ground.
    Fixed,
    /// Outer race on the squirrel cage alone.
    Soft,
    /// Outer race on the squirrel cage inside the squeeze film damper.
    Sfd,
}

impl SupportKind {
    /// Its name in the configuration, tables and logs.
    pub fn name(self) -> &'static str {
        match self {
            SupportKind::Fixed => "fixed",
            SupportKind::Soft => "soft",
            SupportKind::Sfd => "sfd",
        }
    }
}

/// How the high-fidelity drop moves its balls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BallDynamics {
    /// Every ball a body with a radial and an axial degree of freedom (paper eq. 27).
    #[default]
    Dynamic,
    /// Every ball massless, wherever its contacts balance its centrifugal force at each
    /// evaluation and moving as that balance does, its contacts damped along that motion and
    /// balanced on it, damping included (`BallBearing::quasi_static_ball`); the balls' mass
    /// rides with the outer race. So the ball set of the reduced model. For studies of what the
    /// balls' own motion does to a drop.
    QuasiStatic,
}

impl BallDynamics {
    /// The name a config file gives it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dynamic => "dynamic",
            Self::QuasiStatic => "quasi_static",
        }
    }
}

/// Set-up and integration of the offline drop.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DropConfig {
    /// Where the magnetic bearings hold the rotor until power is lost: the levitated rotor's
    /// static deflection is computed with these nodes pinned.
    pub levitation_positions_m: Vec<f64>,
    /// Outer-race support.
    pub support: SupportKind,
    /// Simulated time after power loss.
    pub duration_s: f64,
    /// Fixed RK4 step.
    pub time_step_s: f64,
    /// Interval of the logged samples.
    pub output_interval_s: f64,
    /// Interval at which the film's FE Reynolds solution is refreshed (multirate).
    pub sfd_update_interval_s: f64,
    /// Fraction of the run at its end over which the whirl is judged.
    pub whirl_window_fraction: f64,
    /// How the balls move.
    #[serde(default)]
    pub balls: BallDynamics,
}

impl DropConfig {
    pub(crate) fn validate(&self, key: &str, rotor: &RotorConfig) -> Result<(), Invalid> {
        if self.levitation_positions_m.is_empty() {
            return Err(Invalid::new(
                format!("{key}.levitation_positions_m"),
                "needs at least one position",
            ));
        }
        for (i, &p) in self.levitation_positions_m.iter().enumerate() {
            rotor.require_node(&format!("{key}.levitation_positions_m[{i}]"), p)?;
        }
        for (name, v) in [
            ("duration_s", self.duration_s),
            ("time_step_s", self.time_step_s),
            ("output_interval_s", self.output_interval_s),
            ("sfd_update_interval_s", self.sfd_update_interval_s),
        ] {
            positive(&format!("{key}.{name}"), v)?;
        }
        if self.time_step_s > 1e-4 {
            return Err(Invalid::new(
                format!("{key}.time_step_s"),
                format!(
                    "{} s is too long for the stiff contacts (at most 1e-4 s)",
                    self.time_step_s
                ),
            ));
        }
        if self.output_interval_s < self.time_step_s {
            return Err(Invalid::new(
                format!("{key}.output_interval_s"),
                format!("{} s is shorter than time_step_s", self.output_interval_s),
            ));
        }
        if !(self.whirl_window_fraction > 0.0 && self.whirl_window_fraction <= 1.0) {
            return Err(Invalid::new(
                format!("{key}.whirl_window_fraction"),
                format!("must be in (0, 1], got {}", self.whirl_window_fraction),
            ));
        }
        Ok(())
    }
}
