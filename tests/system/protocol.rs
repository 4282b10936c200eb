//! A second protocol end to end: `emulate` on the vendor-style database of
//! configs/protocols/amb-vendor.dbc with its signal map (Motorola signals, extended ids, a CAN FD
//! frame, counters and CRC-8 checksums) passes the power-loss scenario with the reference
//! controller speaking the same map, every frame used and none bad; the log carries both files,
//! Python `cantools` decodes every logged frame by the DBC the log carries, and `export
//! --candump` and `replay --verify` work on it; a map that does not fit its DBC stops `emulate`
//! before it runs.

use serde_json::Value;

use crate::common::{check_mcap, python_json, run};

const DBC: &str = "configs/protocols/amb-vendor.dbc";
const MAP: &str = "configs/protocols/amb-vendor.map.toml";

#[test]
fn the_shipped_second_protocol_passes_can_check() {
    let r = run(&["can", "check", "--dbc", DBC, "--map", MAP]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("29 quantities bound: ok"), "{}", r.stdout);
}

#[test]
fn emulate_passes_the_power_loss_scenario_on_the_second_protocol() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("vendor.mcap");
    let r = run(&[
        "emulate",
        "--dbc",
        DBC,
        "--map",
        MAP,
        "--no-publish",
        "--json",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    // A VM that stalls the emulator makes the run inconclusive (exit 3), never a FAIL.
    assert!(
        r.code == 0 || (r.code == 3 && r.stderr.contains("lost real time")),
        "{}{}",
        r.stdout,
        r.stderr
    );
    let report: Value = serde_json::from_str(r.stdout.trim()).expect("JSON report");
    if r.code == 0 {
        assert_eq!(report["verdict"]["status"], "PASS", "{}", report["verdict"]);
    }
    let drops = &report["controller"]["drops"];
    assert_eq!(drops.as_array().map(Vec::len), Some(1), "{drops}");
    assert_eq!(drops[0]["cause"], "power_loss");
    assert!(
        drops[0]["damage"].as_f64().is_some_and(|d| d > 0.0),
        "{drops}"
    );
    // The controller read the emulator's state off DriveState by its value-table name.
    assert_eq!(report["controller"]["emulator_state"], "on_bearings");
    let f = &report["can"]["frames"];
    let bad: u64 = f["bad"]
        .as_object()
        .expect("bad")
        .values()
        .filter_map(Value::as_u64)
        .sum();
    assert_eq!(bad, 0, "{f}");
    assert_eq!(f["counter_jumps"], 0, "{f}");
    let sent: Vec<&str> = f["tx_by_message"]
        .as_object()
        .expect("tx_by_message")
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(
        sent,
        [
            "HIL_FD_BULK",
            "MACHINE_STATUS",
            "POS_FB_A",
            "POS_FB_B",
            "TD_STATUS"
        ]
    );
    // At their cycle times over 1 s: 1 ms, 10 ms, 20 ms (and MACHINE_STATUS again at once
    // when PowerGood or DriveState changes).
    let n = |m: &str| f["tx_by_message"][m].as_u64().unwrap_or(0);
    assert!((995..=1005).contains(&n("POS_FB_A")), "{f}");
    assert!((48..=52).contains(&n("HIL_FD_BULK")), "{f}");
    assert!((100..=220).contains(&n("MACHINE_STATUS")), "{f}");
    // The controller sends every 10 ms by its own 1 ms tick, which runs late on a loaded
    // machine: not a count to hold exactly, but every frame it sent arrived.
    let requests = f["rx_by_message"]["CTRL_REQUEST"].as_u64().unwrap_or(0);
    assert!(requests > 50, "{f}");
    let c = &report["controller"]["frames"];
    assert_eq!(
        c["rx_frames"], f["tx_frames"],
        "the controller heard every frame"
    );
    assert_eq!(
        c["tx_frames"].as_u64(),
        Some(requests),
        "the emulator heard every frame"
    );
    let logged = check_mcap(&log);
    assert_eq!(logged["counts"]["/can/tx"], f["tx_frames"]);
    let attachments: Vec<&str> = logged["attachments"]
        .as_array()
        .expect("attachments")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        attachments.contains(&"amb-vendor.dbc") && attachments.contains(&"amb-vendor.map.toml"),
        "{attachments:?}"
    );
    // Self-describing: a stranger's tools decode every frame by the attached DBC.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/decode_log_can.py");
    let decoded = python_json(&[script], &log);
    assert_eq!(decoded["dbc"], "amb-vendor.dbc");
    assert_eq!(decoded["failed"], 0, "{decoded}");
    assert_eq!(
        decoded["decoded"]["/can/tx"], f["tx_by_message"],
        "{decoded}"
    );
    assert_eq!(
        decoded["decoded"]["/can/rx"], f["rx_by_message"],
        "{decoded}"
    );
    // The log's own tools work on it: candump export (29-bit ids, FD frames) and replay.
    let candump = dir.path().join("vendor.log");
    let r = run(&[
        "export",
        log.to_str().expect("utf-8"),
        "--candump",
        candump.to_str().expect("utf-8"),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(&candump).expect("candump log");
    let lines = text.lines().count() as u64;
    let total = f["tx_frames"].as_u64().unwrap_or(0) + requests;
    assert_eq!(lines, total, "every frame exported");
    assert_eq!(
        text.lines().filter(|l| l.contains("##")).count() as u64,
        n("HIL_FD_BULK"),
        "the FD frames as FD"
    );
    assert!(text.contains(" vcan0 18FF1010#"), "29-bit ids as such");
    let r = run(&["replay", log.to_str().expect("utf-8"), "--verify"]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
}

#[test]
fn a_map_that_does_not_fit_stops_emulate_before_it_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("never.mcap");
    let r = run(&[
        "emulate",
        "--dbc",
        "tests/data/vendor-style.dbc",
        "--map",
        "tests/data/maps/unknown-signal.toml",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    assert_eq!(r.code, 2, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stderr.contains("send.speed") && r.stderr.contains("MACHINE_STATUS.Speeed"),
        "{}",
        r.stderr
    );
    assert!(!log.exists(), "nothing ran");
    let r = run(&[
        "emulate",
        "--map",
        MAP,
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    assert_eq!(r.code, 2, "--map without --dbc: {}", r.stderr);
    assert!(r.stderr.contains("--dbc"), "{}", r.stderr);
}

/// A machine file's `[can]` section gives the protocol, its paths relative to the file.
#[test]
fn a_machine_files_can_section_gives_the_protocol() {
    let dir = tempfile::tempdir().expect("temp dir");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(root.join(DBC), dir.path().join("controller.dbc")).expect("copy DBC");
    std::fs::copy(root.join(MAP), dir.path().join("controller.map.toml")).expect("copy map");
    let machine = format!(
        "{}\n[can]\ndbc = \"controller.dbc\"\nmap = \"controller.map.toml\"\n",
        touchdown::config::PAPER_TOML
    );
    let config = dir.path().join("machine.toml");
    std::fs::write(&config, machine).expect("machine file");
    let log = dir.path().join("run.mcap");
    let r = run(&[
        "emulate",
        "--config",
        config.to_str().expect("utf-8"),
        "--duration-s",
        "0.3",
        "--no-publish",
        "--json",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    // Without a power loss in 0.3 s the verdict is inconclusive (exit 3); the bus is the point.
    assert!(r.code == 0 || r.code == 3, "{}{}", r.stdout, r.stderr);
    let report: Value = serde_json::from_str(r.stdout.trim()).expect("JSON report");
    let f = &report["can"]["frames"];
    assert!(
        f["tx_by_message"]["POS_FB_A"].as_u64().unwrap_or(0) > 250,
        "{f}"
    );
    assert!(
        f["rx_by_message"]["CTRL_REQUEST"].as_u64().unwrap_or(0) > 25,
        "{f}"
    );
    let logged = check_mcap(&log);
    assert!(
        logged["attachments"]
            .as_array()
            .is_some_and(|a| a.iter().any(|n| n == "controller.dbc")),
        "{logged}"
    );
}
