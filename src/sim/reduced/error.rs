//! What can stop the reduced model: its set-up, and a step that went non-finite or ran away,
//! naming the body it started in.

use super::*;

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
