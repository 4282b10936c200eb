//! The scenarios of faults on the bus (configs/scenarios/bus), end to end over the in-process
//! CAN bus with the reference controller: each passes, what a correct controller must do, and
//! the fault is seen to act where it acts, exactly: dropped frames are the controller's frames
//! lost by the counters, duplicates are the emulator's repeated counters, a frozen counter is
//! the controller's repeats, corrupted frames are bad checksums and a receive timeout, and the
//! logs replay bit for bit. A scenario whose name ends in `.amb-vendor.toml` runs on the second
//! protocol of configs/protocols. A fault that names no message of the protocol is refused by
//! its key.

use crate::bus_scenarios::{explain, run_on, scenario_files};
use crate::common;

use std::path::Path;

use touchdown::can::map::SignalMap;
use touchdown::can::wire::Wire;
use touchdown::rig::controller::Fault;
use touchdown::runtime::bus_faults::BusFaults;
use touchdown::scenario::{BusFaultKind, Scenario};

fn vendor() -> Wire {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/protocols");
    let read = |f: &str| std::fs::read_to_string(root.join(f)).expect(f);
    let map =
        SignalMap::from_toml(&read("amb-vendor.map.toml"), "amb-vendor.map.toml").expect("map");
    Wire::new(&read("amb-vendor.dbc"), &map).expect("wire")
}

#[test]
fn each_bus_fault_scenario_passes_and_its_fault_shows_where_it_acts() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenario_files("configs/scenarios/bus");
    let mut kinds = Vec::new();
    for path in &files {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        let protocol = name.ends_with(".amb-vendor.toml").then(vendor);
        let log = dir.path().join(format!("{name}.mcap"));
        let (scenario, r) = run_on(path, Fault::None, &log, protocol.as_ref());
        assert!(
            r.verdict.as_ref().is_some_and(|v| v.pass),
            "{name}: {}",
            explain(&r)
        );
        let can = r.can.as_ref().expect("bridge report");
        let ctrl = r.controller.as_ref().expect("controller report");
        let f = can.bus_faults;
        eprintln!("{name}: {f:?}");
        // The loopback bus itself loses nothing: what was sent arrived.
        assert_eq!(can.frames.tx_frames, ctrl.frames.rx_frames, "{name}");
        for fault in &scenario.bus_faults {
            kinds.push(fault.fault);
            match fault.fault {
                BusFaultKind::Drop => {
                    assert!(f.dropped > 10, "{name}: {f:?}");
                    assert_eq!(ctrl.frames.frames_lost_by_counters, f.dropped, "{name}");
                }
                BusFaultKind::Delay => assert!(f.delayed > 100, "{name}: {f:?}"),
                BusFaultKind::Duplicate => {
                    assert!(f.duplicated > 10, "{name}: {f:?}");
                    assert_eq!(can.frames.counter_repeated, f.duplicated, "{name}");
                }
                BusFaultKind::FreezeCounter => {
                    assert!(f.frozen > 100, "{name}: {f:?}");
                    // Every frozen frame after the first repeats it. When the counter runs
                    // again at 0 or 1 to 7 behind the frozen value, a 4-bit counter reads as
                    // repeats until it passes it (up to 8 more), else as one jump.
                    let repeats = ctrl.frames.counter_repeated;
                    assert!(
                        (f.frozen - 1..=f.frozen + 7).contains(&repeats),
                        "{name}: {repeats} repeats of {} frozen",
                        f.frozen
                    );
                    assert!(ctrl.frames.counter_jumps <= 1, "{name}");
                }
                BusFaultKind::Corrupt => {
                    assert!(f.corrupted > 5, "{name}: {f:?}");
                    assert_eq!(can.frames.bad.checksum, f.corrupted, "{name}");
                    assert_eq!(can.rx_timeouts["CTRL_REQUEST"].timeouts, 1, "{name}");
                }
                BusFaultKind::BusOff => {
                    // 100 ms of about 4 frames a millisecond not sent.
                    assert!((300..=500).contains(&f.bus_off), "{name}: {f:?}");
                }
            }
        }
        let v = touchdown::replay::verify::verify(&log).expect("verify");
        assert_eq!(v.divergence, None, "{name}: {v:#?}");
    }
    for kind in [
        BusFaultKind::Drop,
        BusFaultKind::Delay,
        BusFaultKind::Duplicate,
        BusFaultKind::Corrupt,
        BusFaultKind::FreezeCounter,
        BusFaultKind::BusOff,
    ] {
        assert!(kinds.contains(&kind), "no scenario of {kind:?}");
    }
}

#[test]
fn a_bus_fault_that_does_not_fit_is_refused_by_its_key() {
    let builtin = Wire::builtin().expect("wire");
    let scenario = |faults: &str| {
        Scenario::from_toml_str(
            &format!("name = \"x\"\nduration_s = 1.0\n{faults}"),
            touchdown::config::Source::BuiltIn,
        )
    };
    let unknown = scenario(
        "[[bus_faults]]\nfault = \"drop\"\nmessage = \"CTRL_REQUEST\"\nat_s = 0.1\nduration_s = 0.1\n",
    )
    .expect("valid on its own");
    let e = BusFaults::new(&unknown.bus_faults, &builtin).expect_err("no such message");
    assert!(
        e.to_string().contains("bus_faults[0].message") && e.to_string().contains("CTRL_CMD"),
        "{e}"
    );
    let frozen = scenario(
        "[[bus_faults]]\nfault = \"freeze_counter\"\nmessage = \"CTRL_CMD\"\nat_s = 0.1\nduration_s = 0.1\n",
    )
    .expect("valid on its own");
    let e = BusFaults::new(&frozen.bus_faults, &builtin).expect_err("not the emulator's");
    assert!(e.to_string().contains("freeze_counter"), "{e}");
    for (faults, key) in [
        (
            "fault = \"drop\"\nat_s = 0.1\nduration_s = 0.1",
            "bus_faults[0].message",
        ),
        (
            "fault = \"bus_off\"\nmessage = \"EMU_POWER\"\nat_s = 0.1\nduration_s = 0.1",
            "bus_faults[0].message",
        ),
        (
            "fault = \"drop\"\nmessage = \"EMU_POWER\"\nat_s = 0.1\nduration_s = 0.1\nfraction = 1.5",
            "bus_faults[0].fraction",
        ),
        (
            "fault = \"delay\"\nmessage = \"EMU_POWER\"\nat_s = 0.1\nduration_s = 0.1",
            "bus_faults[0].delay_ms",
        ),
        (
            "fault = \"drop\"\nmessage = \"EMU_POWER\"\nat_s = 0.1\nduration_s = 0.1\ndelay_ms = 2.0",
            "bus_faults[0].delay_ms",
        ),
        (
            "fault = \"drop\"\nmessage = \"EMU_POWER\"\nat_s = 0.1\nduration_s = 0.0",
            "bus_faults[0].duration_s",
        ),
    ] {
        let e = scenario(&format!("[[bus_faults]]\n{faults}\n")).expect_err(key);
        assert!(e.to_string().contains(key), "{key}: {e}");
    }
}
