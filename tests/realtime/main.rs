//! Real-time runs, one at a time ([`common::serial`]): the fixed-step loop and its clocks, the
//! emulator with the reference controller on the in-process bus through every scenario and
//! fault, overrun policies, numeric faults reaching the controller, and replay.

#[path = "../common/mod.rs"]
mod common;

mod bus_faults;
mod bus_scenarios;
mod emulate;
mod faults_numeric;
mod faults_timing;
mod replay_send;
mod rig_controller;
mod rt;
