//! Analyses and steppers assembled from the models.

pub mod drop;
pub mod drop_film;
pub mod ensemble;
pub mod integrator;
pub mod modal;
pub mod offline;
pub mod reduced;
pub mod reduced_fatigue;
pub mod trace;
pub mod validation;
