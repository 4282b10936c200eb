//! Numerical faults of the real-time model (issue 10), injected through the `[test_hooks]` of
//! the configuration into `touchdown emulate`: a NaN or an infinity written into a named state
//! quantity, and a journal pushed into its bearing until the penetration runs past
//! `rt.max_penetration_m`. Each run must stop with a non-zero exit and an error that names the
//! quantity, the body and the simulated time (within one step of the injection), leave a
//! finalized log that the independent Python `mcap` reader opens and whose last state sample is
//! at the fault, and, in real time with the reference controller on the in-process bus, put
//! `EMU_HEARTBEAT.State = fault` on the bus before it stops.
//!
//! `cargo test --release --test faults_numeric -- --nocapture` prints each fault's time.

use crate::common;

use std::path::Path;

use serde_json::Value;
use touchdown::config::{MachineConfig, PAPER_TOML};

/// The solver step of the paper's machine (10 kHz).
const STEP_S: f64 = 1e-4;

/// Reads a run log with the Python `mcap` package: whether it has its summary section, the
/// last `/rotor/state` sample, every event, and the `touchdown.summary` metadata.
const READ_LOG_PY: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    last, events, states = None, [], 0
    for _, channel, message in reader.iter_messages(topics=["/rotor/state", "/events"]):
        data = json.loads(message.data)
        if channel.topic == "/rotor/state":
            last, states = data, states + 1
        else:
            events.append(data)
    run_summary = None
    for m in reader.iter_metadata():
        if m.name == "touchdown.summary":
            run_summary = json.loads(m.metadata["summary_json"])
print(json.dumps({
    "has_summary_section": summary is not None and summary.statistics is not None,
    "states": states,
    "last_state": last,
    "events": events,
    "run_summary": run_summary,
}))
"#;

fn read_log(path: &Path) -> Value {
    common::python_json(&["-c", READ_LOG_PY], path)
}

/// `touchdown emulate --json` on the paper's machine with `extra` appended to its file.
fn emulate(extra: &str, args: &[&str]) -> common::EmulateRun {
    common::emulate_paper_with(extra, args)
}

/// The simulated time an error message gives ("... at t = 0.100000 s ...").
fn error_time_s(message: &str) -> f64 {
    let (_, rest) = message
        .split_once("at t = ")
        .unwrap_or_else(|| panic!("no time in {message:?}"));
    rest.split_whitespace()
        .next()
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no time in {message:?}"))
}

/// The checks every stopped run must pass: non-zero exit, the error (on stderr, in the JSON
/// report and in the log's summary) naming `words` and a time within one step after
/// `injected_s`; the log finalized, its last state sample and its last event at that time.
/// Returns the fault's time.
fn assert_stopped_on_fault(run: &common::EmulateRun, words: &[&str], injected_s: f64) -> f64 {
    assert_ne!(run.code, 0, "the run must fail: {}", run.stderr);
    let error = run.report["error"]
        .as_str()
        .unwrap_or_else(|| panic!("no error in the report: {} / {}", run.report, run.stderr));
    assert!(run.stderr.contains(error), "{} vs {error}", run.stderr);
    for w in words {
        assert!(error.contains(w), "{error:?} does not name {w:?}");
    }
    let t = error_time_s(error);
    assert!(
        t >= injected_s - 1e-9 && t <= injected_s + STEP_S + 1e-9,
        "fault at {t} s, injected at {injected_s} s"
    );
    assert!((run.report["sim_time_s"].as_f64().expect("sim time") - t).abs() < 1e-9);
    let log = read_log(&run.log);
    assert_eq!(log["has_summary_section"], true, "{log}");
    assert_eq!(log["run_summary"]["error"], error, "{log}");
    let last = &log["last_state"];
    let last_t = last["time_s"].as_f64().expect("a last state sample");
    assert!(
        (last_t - t).abs() < 1e-9,
        "last state at {last_t} s, fault at {t} s"
    );
    assert_eq!(last["step"].as_f64(), Some((t / STEP_S).round()), "{last}");
    // The fault is the run's last event but for the fatigue count's closing of the open
    // touchdown, which comes as the run ends.
    let fault = log["events"]
        .as_array()
        .and_then(|e| e.iter().rev().find(|e| e["kind"] != "touchdown_damage"))
        .cloned()
        .unwrap_or(Value::Null);
    assert_eq!(fault["kind"], "model_fault", "{log}");
    assert!((fault["time_s"].as_f64().expect("event time") - t).abs() < 1e-9);
    t
}

fn non_finite_hook(quantity: &str, bearing: &str, value: &str, at_s: f64) -> String {
    format!(
        "[test_hooks.non_finite]\nquantity = \"{quantity}\"\nbearing = \"{bearing}\"\n\
         value = \"{value}\"\nat_s = {at_s}\n"
    )
}

/// A NaN or an infinity in each body's state stops the run naming that quantity and body:
/// rotor (displacement at bearing B, spin), auxiliary bearings (inner race, balls' temperature),
/// outer race, magnetic bearing, DC bus (after the power loss at 0.2 s: powered, the bus is
/// held at nominal). In virtual time.
#[test]
fn non_finite_values_stop_the_run_naming_quantity_body_and_time() {
    let _one = common::serial();
    let cases = [
        (
            "journal_displacement",
            "B",
            "nan",
            0.1,
            &["displacement", "of the rotor"][..],
        ),
        (
            "rotor_spin_speed",
            "A",
            "inf",
            0.05,
            &["spin", "of the rotor"][..],
        ),
        (
            "inner_race_speed",
            "B",
            "nan",
            0.12,
            &["inner-race spin", "auxiliary bearing B"][..],
        ),
        (
            "ball_temperature",
            "A",
            "inf",
            0.15,
            &["temperature", "auxiliary bearing A"][..],
        ),
        (
            "outer_race_position",
            "A",
            "neg_inf",
            0.25,
            &["position", "outer race of auxiliary bearing A"][..],
        ),
        (
            "amb_current",
            "B",
            "nan",
            0.08,
            &["coil current", "magnetic bearing B"][..],
        ),
        ("bus_voltage", "A", "inf", 0.23, &["voltage", "DC bus"][..]),
    ];
    for (quantity, bearing, value, at_s, words) in cases {
        let run = emulate(
            &non_finite_hook(quantity, bearing, value, at_s),
            &["--virtual-time", "--duration-s", "0.3"],
        );
        let mut named = words.to_vec();
        named.push("non-finite");
        let t = assert_stopped_on_fault(&run, &named, at_s);
        println!("{value} in {quantity} ({bearing}) at {at_s} s: stopped at t = {t:.6} s");
    }
}

/// A journal pushed down 1 mm at 0.1 s (and every step after) is past `rt.max_penetration_m`
/// (set to 0.3 mm here, above the damper's 0.254 mm clearance): the run stops naming the
/// penetration, the pushed bearing and the time.
#[test]
fn runaway_penetration_stops_the_run_naming_bearing_and_time() {
    let _one = common::serial();
    let run = emulate(
        "[rt]\nmax_penetration_m = 0.3e-3\n\n[test_hooks.penetration_push]\nbearing = \"B\"\n\
         at_s = 0.1\npush_m = 1e-3\n",
        &["--virtual-time", "--duration-s", "0.3"],
    );
    let t = assert_stopped_on_fault(
        &run,
        &[
            "penetration",
            "auxiliary bearing B",
            "rt.max_penetration_m = 0.300 mm",
        ],
        0.1,
    );
    println!("penetration push at 0.1 s: stopped at t = {t:.6} s");
}

/// The default limit is several times the deepest penetration of the paper's drop (which the
/// default run reaches in its first second) and far below the 19 mm balls of Table 4 that a
/// destroyed bearing would let the journal travel; the loader refuses a limit inside the
/// damper's clearance, or not a positive number, naming the key.
#[test]
fn penetration_limit_default_and_validation() {
    let _one = common::serial();
    let limit_m = MachineConfig::paper().expect("paper").rt.max_penetration_m;
    let run = emulate("", &["--virtual-time", "--duration-s", "1.0"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let deepest_m = run.report["drop"]["max_penetration_um"]
        .as_f64()
        .expect("penetration")
        * 1e-6;
    println!(
        "default limit {:.3} mm, deepest penetration of the default drop {:.3} mm",
        limit_m * 1e3,
        deepest_m * 1e3
    );
    assert!(
        deepest_m > 0.1e-3,
        "the drop reaches the bearing: {deepest_m}"
    );
    assert!(limit_m >= 4.0 * deepest_m, "{limit_m} vs {deepest_m}");
    assert!(limit_m <= 0.1 * 19.05e-3, "{limit_m}");
    for (value, reason) in [
        ("0.2e-3", "sfd.radial_clearance_m"),
        ("-1.0", "positive"),
        ("nan", "positive"),
        ("1.0", "0.1 m"),
    ] {
        let text = format!("{PAPER_TOML}\n[rt]\nmax_penetration_m = {value}\n");
        let e = MachineConfig::from_toml_str(&text, touchdown::config::Source::BuiltIn)
            .expect_err(value)
            .to_string();
        assert!(e.contains("rt.max_penetration_m"), "{e}");
        assert!(e.contains(reason), "{e}");
    }
    let bad = emulate("[rt]\nmax_penetration_m = 0\n", &["--virtual-time"]);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(
        bad.stderr.contains("rt.max_penetration_m"),
        "{}",
        bad.stderr
    );
}

/// In real time with the reference controller on the in-process bus, a NaN at 0.1 s stops the
/// run as in virtual time, and the controller's last `EMU_HEARTBEAT` says `fault`: the solver
/// handed the bridge the fault's sample and the bridge sent it before it stopped. Every frame
/// the bridge sent reached the controller.
#[test]
fn fault_in_real_time_reaches_the_controller_as_emu_heartbeat_fault() {
    let _one = common::serial();
    let run = emulate(
        &non_finite_hook("journal_displacement", "A", "nan", 0.1),
        &["--duration-s", "0.3"],
    );
    let t = assert_stopped_on_fault(&run, &["displacement", "of the rotor", "non-finite"], 0.1);
    let ctrl = &run.report["controller"];
    assert_eq!(ctrl["emulator_state"], "fault", "{ctrl}");
    let can = &run.report["can"];
    assert_eq!(
        can["frames"]["tx_frames"], ctrl["frames"]["rx_frames"],
        "{can} {ctrl}"
    );
    assert_eq!(
        can["frames"]["tx_by_message"]["EMU_HEARTBEAT"],
        ctrl["frames"]["rx_by_message"]["EMU_HEARTBEAT"]
    );
    println!(
        "real time, NaN at 0.1 s: stopped at t = {t:.6} s, controller saw EMU_HEARTBEAT fault"
    );
}
