//! The virtual bench: the reference AMB supervisor that speaks the protocol (its logic in
//! [`controller`]); the CAN wiring and the vcan runner build on it.

pub mod controller;
