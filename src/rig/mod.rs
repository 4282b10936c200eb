//! The virtual bench: the reference AMB supervisor that speaks the protocol (its logic in
//! [`controller`], on a CAN bus in [`run`]); the vcan runner for kernels without CAN is
//! `rig/vcan-vm.sh` at the top of the repository.

pub mod controller;
pub mod run;
