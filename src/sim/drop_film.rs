//! The damper film for the drop: the FE Reynolds solver ([`FilmSolver`]) behind
//! [`SqueezeFilm`], linearized at each refresh of the multirate scheme.

use crate::config::SfdConfig;
use crate::model::sfd::{FilmCoefficients, FilmSolver, SfdError};
use crate::sim::drop::SqueezeFilm;

/// The FE film of one damper. At each refresh, F = F_s − C v − M a is exact at the outer
/// race's position and velocity (with the cavitated zone frozen there, if any).
pub struct FeFilm {
    solver: FilmSolver,
}

impl SqueezeFilm for FeFilm {
    fn coefficients(
        &mut self,
        position_m: [f64; 2],
        velocity_m_s: [f64; 2],
    ) -> Result<FilmCoefficients, SfdError> {
        self.solver.linearized(position_m, velocity_m_s)
    }
}

/// The FE film of a damper configuration, with fluid inertia on or off.
pub fn fe_film(sfd: &SfdConfig, fluid_inertia: bool) -> Result<Box<dyn SqueezeFilm>, SfdError> {
    let mut solver = FilmSolver::new(sfd)?;
    solver.set_fluid_inertia(fluid_inertia);
    Ok(Box::new(FeFilm { solver }))
}
