//! The `[test_hooks]` section: faults injected on purpose, so that the tests can prove what the
//! emulator does when its model or its loop goes wrong (issue 10). TEST HOOKS ONLY: every key
//! is off by default and a machine file for a real bench has no reason to set one; a run with a
//! hook armed says so in its resolved configuration, which the log keeps.

use serde::{Deserialize, Serialize};

use super::{Invalid, non_negative, positive};

/// Faults to inject. Each is off when absent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TestHooks {
    /// Overwrite one state quantity with a non-finite value at a simulated time.
    pub non_finite: Option<NonFiniteHook>,
    /// Push a journal down (−y) by a fixed distance every step from a simulated time: a
    /// runaway penetration that the physics alone would not produce.
    pub penetration_push: Option<PenetrationPushHook>,
    /// Make every Nth solver step slow, to exercise the overrun policy.
    pub slow_step: Option<SlowStepHook>,
    /// Make the solver's clock jump forward once, as a stalled machine looks to the loop.
    pub clock_jump: Option<ClockJumpHook>,
}

/// `clock_jump = { at_s = 0.2075, jump_ms = 10.0 }`: when the loop's clock reaches `at_s`, it
/// reads `jump_ms` later than it is, so the steps from there wake late and catch up.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ClockJumpHook {
    /// When the jump happens, on the loop's clock (seconds since the run's start).
    pub at_s: f64,
    /// How far the clock jumps.
    pub jump_ms: f64,
}

/// An auxiliary or magnetic bearing, as the hooks name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum HookBearing {
    /// The first bearing of its kind (nearest the rotor's start).
    A,
    /// The second.
    B,
}

impl HookBearing {
    /// Index of the bearing in the model's arrays.
    pub fn index(self) -> usize {
        match self {
            HookBearing::A => 0,
            HookBearing::B => 1,
        }
    }
}

/// A state quantity of the real-time model that a hook can overwrite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HookQuantity {
    /// The rotor's x displacement at auxiliary bearing `bearing`.
    JournalDisplacement,
    /// The rotor's spin speed.
    RotorSpinSpeed,
    /// Inner-race spin speed of auxiliary bearing `bearing`.
    InnerRaceSpeed,
    /// Outer-race x position of auxiliary bearing `bearing`.
    OuterRacePosition,
    /// Ball temperature of auxiliary bearing `bearing`.
    BallTemperature,
    /// Coil current of magnetic bearing `bearing`, x axis.
    AmbCurrent,
    /// The DC bus voltage (held at nominal while mains is on: inject it after a power loss).
    BusVoltage,
}

/// Which non-finite value to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NonFiniteValue {
    /// Not a number.
    Nan,
    /// +∞.
    Inf,
    /// −∞.
    NegInf,
}

impl NonFiniteValue {
    /// The value.
    pub fn value(self) -> f64 {
        match self {
            NonFiniteValue::Nan => f64::NAN,
            NonFiniteValue::Inf => f64::INFINITY,
            NonFiniteValue::NegInf => f64::NEG_INFINITY,
        }
    }
}

/// `[test_hooks.non_finite]`: at the first step whose start reaches `at_s`, `quantity` (of
/// `bearing` where it has one) becomes `value` before the model steps.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NonFiniteHook {
    /// The quantity.
    pub quantity: HookQuantity,
    /// Its bearing, for the per-bearing quantities (A when absent).
    #[serde(default = "bearing_a")]
    pub bearing: HookBearing,
    /// The value written.
    pub value: NonFiniteValue,
    /// Simulated time of the injection.
    pub at_s: f64,
}

fn bearing_a() -> HookBearing {
    HookBearing::A
}

/// `[test_hooks.penetration_push]`: from `at_s` on, every step moves the journal at `bearing`
/// down by `push_m` before the model steps.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PenetrationPushHook {
    /// The auxiliary bearing whose journal is pushed.
    pub bearing: HookBearing,
    /// Simulated time the push starts.
    pub at_s: f64,
    /// Displacement added every step.
    pub push_m: f64,
}

/// `[test_hooks.slow_step]`: every `every_steps`-th solver step (steps `every_steps − 1`,
/// `2 every_steps − 1`, ...) sleeps `sleep_ms` on top of its work.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlowStepHook {
    /// Period of the slow steps, in steps.
    pub every_steps: u64,
    /// Extra time each slow step takes.
    pub sleep_ms: f64,
}

impl TestHooks {
    /// No hook armed.
    pub fn is_off(&self) -> bool {
        *self == TestHooks::default()
    }

    pub(crate) fn validate(&self, key: &str) -> Result<(), Invalid> {
        if let Some(h) = &self.non_finite {
            non_negative(&format!("{key}.non_finite.at_s"), h.at_s)?;
        }
        if let Some(h) = &self.penetration_push {
            non_negative(&format!("{key}.penetration_push.at_s"), h.at_s)?;
            positive(&format!("{key}.penetration_push.push_m"), h.push_m)?;
            if h.push_m > 1e-3 {
                return Err(Invalid::new(
                    format!("{key}.penetration_push.push_m"),
                    format!("{} m per step is more than 1 mm", h.push_m),
                ));
            }
        }
        if let Some(h) = &self.slow_step {
            if h.every_steps == 0 {
                return Err(Invalid::new(
                    format!("{key}.slow_step.every_steps"),
                    "must be at least 1",
                ));
            }
            positive(&format!("{key}.slow_step.sleep_ms"), h.sleep_ms)?;
            if h.sleep_ms > 1000.0 {
                return Err(Invalid::new(
                    format!("{key}.slow_step.sleep_ms"),
                    format!("{} ms is longer than a second", h.sleep_ms),
                ));
            }
        }
        if let Some(h) = &self.clock_jump {
            non_negative(&format!("{key}.clock_jump.at_s"), h.at_s)?;
            positive(&format!("{key}.clock_jump.jump_ms"), h.jump_ms)?;
            if h.jump_ms > 10_000.0 {
                return Err(Invalid::new(
                    format!("{key}.clock_jump.jump_ms"),
                    format!("{} ms is longer than 10 s", h.jump_ms),
                ));
            }
        }
        Ok(())
    }
}
