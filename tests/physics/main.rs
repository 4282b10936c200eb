//! The physics against analytic solutions, published values and independent oracles: the rotor,
//! its magnetic bearings, the ball bearing and its contacts, the squeeze film damper, the
//! high-fidelity and the reduced drop, inner-race fatigue, and the solver step's allocations.

#[path = "../common/mod.rs"]
mod common;

mod amb;
mod bearing;
mod contact;
mod drop;
mod fatigue;
mod reduced_drop;
mod reduced_fatigue;
mod reduced_rotor;
mod rotor;
mod sfd;
mod step_alloc;
