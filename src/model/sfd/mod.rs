//! The center-grooved squeeze film damper (paper section 2-3, eq. 1-12).
//!
//! - [`closed_form`]: the plain land's damping and added mass, the limits of Fig. 4.
//! - [`mesh`]: the film unrolled over (circumferential x = Rθ, axial z), linear triangles.
//! - [`FilmSolver`]: the finite element Reynolds solver (eq. 1-8) with a sparse Cholesky
//!   factorization whose symbolic analysis is computed once and reused for every film shape.
//!   It returns the instantaneous force split as in eq. 9: the squeeze (damping) force and the
//!   added-mass matrix Λ of eq. 10, so that eq. 12 can put Λ on the left-hand side.
//! - [`SfdTable`]: full-film coefficients C(ε), M(ε) in the eccentricity frame, tabulated with
//!   the FE solver for real-time use.
//!
//! Pure physics: no I/O, no threads.

pub mod closed_form;
pub mod mesh;

mod film;
mod table;

pub use film::{FilmCoefficients, FilmSolver, OrbitCoefficients, SfdForce};
pub use table::{SfdTable, TableCheck};

use crate::config::Invalid;

/// Largest film eccentricity ratio the damper's film is evaluated at (FE solution and table
/// alike); past it the housing contact carries the outer race.
pub const MAX_FILM_ECCENTRICITY: f64 = 0.95;

/// Everything the damper model can fail with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SfdError {
    /// The damper configuration is out of range.
    #[error("invalid damper configuration: {}: {}", .0.key, .0.reason)]
    Config(Invalid),
    /// The outer race touches or passes the housing: ε = e/c ≥ 1, no film left.
    #[error("no film: eccentricity ratio {eccentricity_ratio} (must be below 1)")]
    FilmCollapse {
        /// e/c of the requested position.
        eccentricity_ratio: f64,
    },
    /// A position, velocity or acceleration is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// The sparse symbolic analysis failed (out of memory).
    #[error("symbolic factorization of the Reynolds system failed: {0}")]
    Symbolic(String),
    /// The numeric Cholesky factorization failed (the system was not positive definite).
    #[error("Cholesky factorization of the Reynolds system failed: {0}")]
    Factorization(String),
    /// The active-set cavitation iteration did not settle.
    #[error("cavitation active set did not converge in {iterations} iterations")]
    CavitationNotConverged {
        /// Iterations done.
        iterations: usize,
    },
}
