//! The `touchdown` binary as a user meets it: outputs, bad input and exit codes.

use crate::common;

use common::{run, write_temp};

#[test]
fn modal_json_on_the_paper_machine() {
    let out = run(&["modal", "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).expect("one JSON object");
    let freqs: Vec<f64> = v["natural_frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(freqs.len(), 10);
    assert!(
        freqs.windows(2).all(|w| w[0] <= w[1]),
        "ascending: {freqs:?}"
    );
    let crit: Vec<f64> = v["critical_speeds_rpm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(crit.windows(2).all(|w| w[0] <= w[1]));
    // Paper, section 8: first critical speed on the squirrel cages 11,690 rpm.
    assert!(
        (crit[0] - 11_690.0).abs() / 11_690.0 < 0.02,
        "first critical {}",
        crit[0]
    );
    assert_eq!(v["speed_rpm"].as_f64(), Some(20_000.0));
}

#[test]
fn modal_text_and_campbell_csv_and_json() {
    let text = run(&[
        "modal",
        "--config",
        "configs/examples/friswell-5.9.1.toml",
        "--speed-rpm",
        "4000",
    ]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    assert!(
        text.stdout.contains("85.389") && text.stdout.contains("827.075"),
        "{}",
        text.stdout
    );

    let csv = run(&[
        "modal",
        "--config",
        "configs/examples/friswell-5.9.1.toml",
        "--campbell",
        "0:4000:1000",
        "--modes",
        "4",
    ]);
    assert_eq!(csv.code, 0, "{}", csv.stderr);
    let lines: Vec<&str> = csv.stdout.lines().collect();
    assert_eq!(
        lines[0],
        "speed_rpm,mode_1_hz,mode_1_whirl,mode_2_hz,mode_2_whirl,mode_3_hz,mode_3_whirl,mode_4_hz,mode_4_whirl"
    );
    assert_eq!(lines.len(), 6, "header + 5 speeds");
    let last: Vec<&str> = lines[5].split(',').collect();
    assert_eq!(last[0], "4000");
    // 85.39 rad/s = 13.590 Hz, backward (Friswell 5.9.1 at 4000 rpm).
    assert!(
        (last[1].parse::<f64>().unwrap() - 85.39 / (2.0 * std::f64::consts::PI)).abs()
            < 0.01 / (2.0 * std::f64::consts::PI) + 1e-6
    );
    assert_eq!(last[2], "backward");

    let json = run(&[
        "modal",
        "--campbell",
        "0:20000:5000",
        "--json",
        "--modes",
        "3",
    ]);
    assert_eq!(json.code, 0, "{}", json.stderr);
    let v: serde_json::Value = serde_json::from_str(&json.stdout).unwrap();
    assert_eq!(v["speeds_rpm"].as_array().unwrap().len(), 5);
    assert_eq!(v["modes"][4].as_array().unwrap().len(), 3);
}

#[test]
fn modal_plot_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("campbell.png");
    let out = run(&[
        "modal",
        "--campbell",
        "0:30000:1000",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        bytes.len() > 10_000,
        "a drawn chart, not an empty image: {} bytes",
        bytes.len()
    );
}

#[test]
fn typo_in_a_key_is_rejected_with_its_path() {
    let text = touchdown::config::PAPER_TOML.replace("outer_conformity", "outer_conformty");
    let f = write_temp("typo.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("typo.toml"), "{}", out.stderr);
    assert!(
        out.stderr.contains("auxiliary_bearing.bearing"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("outer_conformty"), "{}", out.stderr);
    assert!(out.stderr.contains("line "), "{}", out.stderr);
}

#[test]
fn negative_clearance_is_rejected_with_its_path() {
    let text = touchdown::config::PAPER_TOML.replace(
        "radial_clearance_m = 0.254e-3",
        "radial_clearance_m = -0.254e-3",
    );
    let f = write_temp("neg.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("sfd.radial_clearance_m"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("positive"), "{}", out.stderr);
}

#[test]
fn journal_that_does_not_fit_the_bearing_is_rejected() {
    // A 0.5 mm gap no longer matches the 79.4 mm journals.
    let text = touchdown::config::PAPER_TOML
        .replace("radial_clearance_m = 0.3e-3", "radial_clearance_m = 0.5e-3");
    let f = write_temp("gap.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("auxiliary_bearing.positions_m[0]"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("journal"), "{}", out.stderr);
}

#[test]
fn disk_off_node_is_rejected() {
    let text = touchdown::config::PAPER_TOML.replace("position_m = 0.34", "position_m = 0.35");
    let f = write_temp("off.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("rotor.disks[2].position_m") && out.stderr.contains("not at a node"),
        "{}",
        out.stderr
    );
}

#[test]
fn missing_file_and_non_toml_file() {
    let out = run(&["modal", "--config", "/nonexistent/machine.toml"]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("/nonexistent/machine.toml") && out.stderr.contains("cannot read"),
        "{}",
        out.stderr
    );

    let f = write_temp("junk.toml", "\u{89}PNG this is not TOML = = [\n");
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("junk.toml") && out.stderr.contains("line 1"),
        "{}",
        out.stderr
    );
}

#[test]
fn wrong_type_names_the_key() {
    let text = touchdown::config::PAPER_TOML.replace("ball_count = 10", "ball_count = \"ten\"");
    let f = write_temp("type.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("auxiliary_bearing.bearing.ball_count"),
        "{}",
        out.stderr
    );
}

#[test]
fn bad_campbell_range_is_a_usage_error() {
    for spec in ["100:0:10", "0:100", "0:100:-1", "a:b:c"] {
        let out = run(&["modal", "--campbell", spec]);
        assert_eq!(out.code, 2, "{spec}: {}", out.stderr);
        assert!(out.stderr.contains("--campbell"), "{}", out.stderr);
    }
}

/// Magnetic-bearing gains that cannot levitate (k_i k_p below the negative stiffness) are a
/// configuration error naming the gain; so is an unknown key in `[amb]`.
#[test]
fn amb_section_is_checked() {
    let text = touchdown::config::PAPER_TOML.replace("kp_a_m = 13333.0", "kp_a_m = 1000.0");
    let f = write_temp("amb.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("amb.kp_a_m") && out.stderr.contains("cannot levitate"),
        "{}",
        out.stderr
    );

    let text =
        touchdown::config::PAPER_TOML.replace("kd_a_s_m = 22.0", "kd_a_s_m = 22.0\nkq_a_m = 1.0");
    let f = write_temp("amb2.toml", &text);
    let out = run(&["modal", "--config", f.path_str()]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("amb") && out.stderr.contains("kq_a_m"),
        "{}",
        out.stderr
    );
}

/// `out` exited 2 within `limit` seconds with a message naming every one of `names` and no
/// panic.
fn bad_input(args: &[&str], names: &[&str]) {
    let started = std::time::Instant::now();
    let out = run(args);
    assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
    for name in names {
        assert!(out.stderr.contains(name), "{args:?}: {}", out.stderr);
    }
    assert!(!out.stderr.contains("panicked"), "{args:?}: {}", out.stderr);
    assert!(
        started.elapsed() < std::time::Duration::from_secs(10),
        "{args:?}: said only after {:?}",
        started.elapsed()
    );
}

/// Issue 22, 7: a CAN interface that does not exist, or is not CAN, is bad input said at start
/// (exit 2), by every command that opens one: `rig-controller --can nonexist0` exited 0 saying
/// nothing, and `emulate --can nonexist0` ran, failed its link three times and then its checks.
#[test]
fn a_missing_or_non_can_interface_is_bad_input_said_at_start() {
    for args in [
        &[
            "rig-controller",
            "--can",
            "nonexist0",
            "--duration-s",
            "0.5",
        ][..],
        &["emulate", "--can", "nonexist0", "--duration-s", "0.5"],
        &["can-traffic", "--can", "nonexist0"],
        &[
            "bench-can",
            "--can",
            "nonexist0",
            "--out",
            "/tmp/bench.mcap",
        ],
    ] {
        bad_input(args, &["--can", "no network interface named \"nonexist0\""]);
    }
    // The loopback interface exists on every Linux machine, and is not CAN.
    bad_input(
        &["rig-controller", "--can", "lo", "--duration-s", "0.5"],
        &["--can", "\"lo\" is not a CAN interface"],
    );
    bad_input(
        &["emulate", "--can", "../../etc", "--duration-s", "0.5"],
        &["--can", "no network interface"],
    );
}

/// Issue 22, 8: negative numbers reach their check (they were "unexpected argument '-1'"),
/// outputs that cannot be written are refused before the run, and bad input files exit 2.
#[test]
fn bad_numbers_outputs_and_input_files_exit_2_with_their_names() {
    bad_input(&["emulate", "--duration-s", "-1"], &["--duration-s"]);
    bad_input(&["emulate", "--rate-hz", "-5"], &["--rate-hz"]);
    bad_input(&["emulate", "--cycles", "-1"], &["--cycles"]);
    bad_input(
        &["monitor", "--timeout-s", "-1"],
        &["--timeout-s", "must be positive"],
    );
    for args in [
        &["emulate", "--duration-s", "-1"][..],
        &["emulate", "--rate-hz", "-5"],
        &["monitor", "--timeout-s", "-1"],
    ] {
        let out = run(args);
        assert!(
            !out.stderr.contains("unexpected argument"),
            "{args:?}: {}",
            out.stderr
        );
    }

    let dir = tempfile::tempdir().expect("temp dir");
    let folder = dir.path().to_str().expect("utf-8");
    let missing = dir.path().join("no-such-folder/run.mcap");
    let missing = missing.to_str().expect("utf-8");
    bad_input(
        &["emulate", "--virtual-time", "--out", missing],
        &["--out", "does not exist"],
    );
    bad_input(
        &["emulate", "--virtual-time", "--out", folder],
        &["--out", "is a folder"],
    );
    let log = dir.path().join("run.mcap");
    let log_s = log.to_str().expect("utf-8");
    bad_input(
        &[
            "emulate",
            "--virtual-time",
            "--out",
            log_s,
            "--junit",
            missing,
        ],
        &["--junit", "does not exist"],
    );
    assert!(!log.exists(), "refused before the run: no log");
    bad_input(
        &["drop", "--model", "reduced", "--out", missing],
        &["--out", "does not exist"],
    );

    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(
        &garbage,
        [0x89u8, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n', 7, 7, 7],
    )
    .expect("write");
    let garbage = garbage.to_str().expect("utf-8");
    bad_input(&["replay", garbage, "--verify"], &[garbage]);
    let candump = dir.path().join("out.log");
    bad_input(
        &[
            "export",
            garbage,
            "--candump",
            candump.to_str().expect("utf-8"),
        ],
        &[garbage],
    );
    let binary = dir.path().join("binary.log");
    std::fs::write(&binary, [0u8, 159, 146, 150, 255, 0, 1]).expect("write");
    let binary = binary.to_str().expect("utf-8");
    bad_input(&["import", binary, "--out", log_s], &[binary]);
    let absent = dir.path().join("absent.log");
    let absent = absent.to_str().expect("utf-8");
    bad_input(&["import", absent, "--out", log_s], &[absent]);
    let empty = dir.path().join("empty.log");
    std::fs::write(&empty, "").expect("write");
    let empty = empty.to_str().expect("utf-8");
    bad_input(
        &["import", empty, "--out", log_s],
        &[empty, "no CAN frames"],
    );
}

/// Issue 22, 8: without publishing nothing goes to the publisher, so nothing is dropped (it
/// reported 600 samples dropped).
#[test]
fn no_publish_drops_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("run.mcap");
    let out = run(&[
        "emulate",
        "--virtual-time",
        "--no-publish",
        "--json",
        "--duration-s",
        "0.3",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let r: serde_json::Value = serde_json::from_str(out.stdout.trim()).expect("JSON");
    assert_eq!(r["shm"]["dropped"], 0, "{}", r["shm"]);
    assert_eq!(r["shm"]["published"], 0, "{}", r["shm"]);
}
