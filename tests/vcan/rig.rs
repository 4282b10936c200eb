//! The emulator and the reference controller as separate processes on real vcan: scenarios
//! pass with the behaving controller (on the built-in protocol and on the second one of
//! configs/protocols) and fail with each fault; malformed traffic from a third
//! process changes no verdict and shows in the bad-frame counters exactly; an interface taken
//! down and up again is reopened while the emulator keeps running; the bridge's frame path and
//! its log lose no frame.
//!
//! Needs `vcan0` and `vcan1` (`scripts/test-vcan.sh` runs it in a QEMU guest where the kernel
//! has no CAN). The guest runs under software emulation, so the emulator runs without
//! SCHED_FIFO (`--no-realtime`), slower than real time, and the guest's stalls reach the
//! simulated clock: with the behaving controller a shutdown must come, after power-good falls,
//! but its 5 ms deadline is the in-process test's to hold ([`failed_outcomes`]). The CAN-silence
//! scenario is left to the in-process test: its expectation is the controller's wall-clock
//! feedback timeout, which the emulated guest's stalls would trip at any time.

use crate::common;

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_touchdown");

/// Waits until the emulator `pid` runs its CAN bridge (its model is built: seconds in the
/// emulated guest), then a moment more for the link to open.
fn wait_for_bridge(pid: u32) {
    let started = Instant::now();
    let tasks = format!("/proc/{pid}/task");
    loop {
        let running = std::fs::read_dir(&tasks).is_ok_and(|d| {
            d.flatten().any(|t| {
                std::fs::read_to_string(t.path().join("comm"))
                    .is_ok_and(|c| c.trim() == "touchdown-can")
            })
        });
        if running {
            std::thread::sleep(Duration::from_millis(500));
            return;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no bridge thread in {pid}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn scenario(name: &str) -> String {
    format!("{}/configs/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The second protocol's DBC and map (configs/protocols), as `--dbc`/`--map` arguments.
fn vendor_protocol() -> [String; 4] {
    let root = env!("CARGO_MANIFEST_DIR");
    [
        "--dbc".into(),
        format!("{root}/configs/protocols/amb-vendor.dbc"),
        "--map".into(),
        format!("{root}/configs/protocols/amb-vendor.map.toml"),
    ]
}

fn controller(iface: &str, fault: &str, protocol: &[String]) -> Child {
    Command::new(BIN)
        .args(["rig-controller", "--can", iface, "--fault", fault, "--json"])
        .args(protocol)
        // The emulated guest stalls for tens of milliseconds at times.
        .args(["--feedback-timeout-ms", "500"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start rig-controller")
}

fn stop(child: Child) -> Output {
    // SIGTERM: the controller ends its run and prints its report.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    child.wait_with_output().expect("controller output")
}

fn emulate(
    iface: &str,
    scenario: &str,
    out: &Path,
    protocol: &[String],
) -> (Option<i32>, Value, String) {
    let o = Command::new(BIN)
        .args(["emulate", "--can", iface, "--scenario", scenario])
        .args(protocol)
        .args(["--no-publish", "--no-realtime", "--json", "--out"])
        .arg(out)
        .output()
        .expect("run emulate");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let report: Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("emulate's JSON: {e}; stderr: {stderr}"));
    (o.status.code(), report, stderr)
}

fn failed_checks(report: &Value) -> Vec<String> {
    report["verdict"]["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["name"].as_str().unwrap_or("?").to_string())
        .collect()
}

/// The failed checks that are outcomes, not timing. The software-emulated guest keeps counts,
/// sequences and outcomes but not time (rig/README.md): its stalls reach the simulated clock
/// scaled by the run's real-time factor, so a shutdown request that came, after its trigger,
/// later than the deadline is the guest's timing; one that never came or came before its
/// trigger stays a failure.
fn failed_outcomes(report: &Value) -> Vec<String> {
    let late_but_sequenced = report["verdict"]["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .any(|c| {
            c["name"] == "shutdown_within_ms"
                && c["actual"]
                    .as_str()
                    .is_some_and(|a| a.starts_with("shutdown requested after"))
        });
    failed_checks(report)
        .into_iter()
        .filter(|c| !(c == "shutdown_within_ms" && late_but_sequenced))
        .collect()
}

/// The exit code `emulate` gives its verdict: 0 PASS, 1 FAIL, 3 INCONCLUSIVE.
fn verdict_exit_code(report: &Value) -> i32 {
    match report["verdict"]["status"].as_str() {
        Some("PASS") => 0,
        Some("FAIL") => 1,
        Some("INCONCLUSIVE") => 3,
        other => panic!("no verdict status ({other:?}): {report}"),
    }
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn scenarios_over_vcan_pass_and_fail_with_each_fault() {
    let _one = common::serial();
    common::require_vcan("vcan0");
    let dir = tempfile::tempdir().expect("tempdir");
    let vendor = vendor_protocol();
    let cases: &[(&str, &str, &[&str], &[String])] = &[
        ("power-loss.toml", "none", &[], &[]),
        // The second protocol: Motorola, extended ids, CAN FD, counters and CRCs. (Sensor noise,
        // which is the emulator's and not the bus's, is left to the in-process test.)
        ("power-loss.toml", "none", &[], &vendor),
        (
            "power-loss.toml",
            "no-shutdown",
            &["shutdown_within_ms", "shutdown_reason", "drop_detected"],
            &[],
        ),
        // 1 s of wall clock: the guest runs at 0.03-0.15x real time, so the in-process test's
        // 20 ms would be under 5 ms of simulated time here; 1 s is 30 ms or more.
        (
            "power-loss.toml",
            "late-shutdown:1000",
            &["shutdown_within_ms"],
            &[],
        ),
        ("amplifier-trip.toml", "none", &[], &[]),
        ("heartbeat-loss.toml", "none", &[], &[]),
        ("spin-up.toml", "none", &[], &[]),
    ];
    for (k, (file, fault, expected, protocol)) in cases.iter().enumerate() {
        let t = Instant::now();
        let ctrl = controller("vcan0", fault, protocol);
        let out = dir.path().join(format!("{k}-{file}-{fault}.mcap"));
        let (code, report, stderr) = emulate("vcan0", &scenario(file), &out, protocol);
        let ctrl = stop(ctrl);
        let ctrl: Value = serde_json::from_slice(&ctrl.stdout).expect("controller JSON");
        let failed = failed_checks(&report);
        eprintln!(
            "{file} --fault {fault}{}: exit {code:?}, failed {failed:?}, {:.1} s wall, real-time factor {:.2}",
            if protocol.is_empty() {
                ""
            } else {
                " (amb-vendor)"
            },
            t.elapsed().as_secs_f64(),
            report["timing"]["real_time_factor"]
        );
        // The guest runs at 0.1-0.2x real time: every step overruns, so the timed checks are
        // untrusted (their results stand as measured) and the verdict is INCONCLUSIVE, exit 3,
        // unless an untimed check fails (exit 1).
        assert_eq!(
            code,
            Some(verdict_exit_code(&report)),
            "{file} {fault}: {stderr}"
        );
        if expected.is_empty() {
            assert_eq!(
                failed_outcomes(&report),
                *expected,
                "{file} {fault}: {stderr}"
            );
        } else {
            assert_eq!(failed, *expected, "{file} {fault}: {stderr}");
            assert_ne!(code, Some(0), "{file} {fault}: {stderr}");
        }
        // Both ends count the same frames: vcan lost none.
        let can = &report["can"]["frames"];
        assert_eq!(
            u(&can["tx_frames"]),
            u(&ctrl["frames"]["rx_frames"]),
            "{file}"
        );
        // The controller starts first: the bridge hears its frames from the bridge's start on,
        // every one of them by the rolling counters.
        assert!(u(&can["rx_frames"]) > 0, "{file}");
        assert_eq!(u(&can["frames_lost_by_counters"]), 0, "{file}");
        assert_eq!(u(&can["counter_jumps"]), 0, "{file}");
        assert_eq!(u(&ctrl["frames"]["counter_jumps"]), 0, "{file}");
        if expected.is_empty() {
            assert!(!ctrl["drops"].as_array().expect("drops").is_empty());
        }
    }
    // The stopped heartbeat, measured in simulated time, is caught whatever the guest's speed.
    let ctrl = controller("vcan0", "stopped-heartbeat:0.0", &[]);
    let (_, report, _) = emulate(
        "vcan0",
        &scenario("power-loss.toml"),
        &dir.path().join("mute.mcap"),
        &[],
    );
    stop(ctrl);
    // The timed checks are untrusted in the guest (it runs behind real time); the heartbeat's
    // are judged.
    let failed: Vec<String> = failed_checks(&report)
        .into_iter()
        .filter(|name| {
            report["verdict"]["checks"]
                .as_array()
                .expect("checks")
                .iter()
                .any(|c| c["name"] == name.as_str() && c["untrusted"].is_null())
        })
        .collect();
    assert!(
        failed.contains(&"max_heartbeat_gap_ms".to_string())
            && failed
                .iter()
                .all(|f| f == "max_heartbeat_gap_ms" || f == "heartbeat_timeouts"),
        "{failed:?}"
    );
}

#[test]
fn malformed_traffic_from_a_third_process_changes_no_verdict() {
    let _one = common::serial();
    common::require_vcan("vcan0");
    let dir = tempfile::tempdir().expect("tempdir");
    let ctrl = controller("vcan0", "none", &[]);
    let out = dir.path().join("noisy.mcap");
    // A 5 s run, so that the emulator outlives the noise at any real-time factor the guest
    // gives it (0.15-0.65x measured): its counts are of every frame sent.
    let mut emu = Command::new(BIN)
        .args(["emulate", "--can", "vcan0", "--scenario"])
        .arg(scenario("power-loss.toml"))
        .args([
            "--duration-s",
            "5",
            "--no-publish",
            "--no-realtime",
            "--json",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .spawn()
        .expect("start emulate");
    // Send the noise while the emulator runs.
    wait_for_bridge(emu.id());
    let traffic = Command::new(BIN)
        .args([
            "can-traffic",
            "--can",
            "vcan0",
            "--frames",
            "5000",
            "--seed",
            "7",
        ])
        .args(["--burst", "8", "--json"])
        .output()
        .expect("can-traffic");
    assert!(traffic.status.success());
    let sent: Value = serde_json::from_slice(&traffic.stdout).expect("traffic JSON");
    // Issue 22, 5: CAN FD frames from an independent tool, 8 bytes on a protocol id: the
    // kernel hands them only to FD sockets, and a classic socket never saw them.
    const CANGEN_FD_FRAMES: u64 = 1000;
    let cangen = Command::new("cangen")
        .args(["vcan0", "-f", "-I", "200", "-L", "8", "-g", "0", "-n"])
        .arg(CANGEN_FD_FRAMES.to_string())
        .output()
        .expect("cangen (can-utils)");
    assert!(
        cangen.status.success(),
        "{}",
        String::from_utf8_lossy(&cangen.stderr)
    );
    assert!(
        emu.try_wait().expect("poll emulate").is_none(),
        "the emulator ended before the noise did, so its counts miss frames"
    );
    let mut stdout = String::new();
    use std::io::Read as _;
    emu.stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut stdout)
        .expect("read");
    let status = emu.wait().expect("emulate exits");
    let ctrl: Value = serde_json::from_slice(&stop(ctrl).stdout).expect("controller JSON");
    let report: Value = serde_json::from_str(&stdout).expect("emulate JSON");
    eprintln!(
        "malformed: sent {sent}; bridge bad {}",
        report["can"]["frames"]["bad"]
    );
    assert_eq!(
        failed_outcomes(&report),
        Vec::<String>::new(),
        "{:?}",
        report["verdict"]
    );
    assert!(status.code().is_some(), "{status:?}");
    assert_eq!(u(&sent["send_errors"]), 0);
    for end in [&report["can"]["frames"], &ctrl["frames"]] {
        let bad = &end["bad"];
        assert_eq!(
            u(&bad["unknown_id"]),
            u(&sent["unknown_standard_id"]) + u(&sent["extended_id"])
        );
        assert_eq!(u(&bad["wrong_length"]), u(&sent["wrong_length"]));
        assert_eq!(u(&bad["remote"]), u(&sent["remote"]));
        assert_eq!(u(&bad["out_of_range"]), u(&sent["out_of_range"]));
        assert!(u(&sent["fd"]) > 0, "{sent}");
        assert_eq!(u(&bad["fd"]), u(&sent["fd"]) + CANGEN_FD_FRAMES, "{bad}");
    }
    assert_eq!(u(&report["can"]["frames"]["bad"]["wrong_direction"]), 0);
}

#[test]
fn an_interface_taken_down_is_reopened_and_the_emulator_keeps_running() {
    let _one = common::serial();
    common::require_vcan("vcan1");
    let dir = tempfile::tempdir().expect("tempdir");
    let plain = dir.path().join("plain.toml");
    std::fs::write(&plain, "name = \"no expectations\"\nduration_s = 1.5\n").expect("write");
    let mut emu = Command::new(BIN)
        .args(["emulate", "--can", "vcan1", "--scenario"])
        .arg(&plain)
        .args(["--no-publish", "--no-realtime", "--json", "--out"])
        .arg(dir.path().join("link.mcap"))
        .stdout(Stdio::piped())
        .spawn()
        .expect("start emulate");
    let ip = |state: &str| {
        let ok = Command::new("ip")
            .args(["link", "set", "vcan1", state])
            .status()
            .expect("ip")
            .success();
        assert!(ok, "ip link set vcan1 {state}");
    };
    wait_for_bridge(emu.id());
    ip("down");
    std::thread::sleep(Duration::from_millis(500));
    ip("up");
    let mut stdout = String::new();
    use std::io::Read as _;
    emu.stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut stdout)
        .expect("read");
    assert!(emu.wait().expect("exit").success());
    let report: Value = serde_json::from_str(&stdout).expect("emulate JSON");
    let link = &report["can"]["link"];
    eprintln!("link: {link}");
    assert!(u(&link["failures"]) >= 1, "{link}");
    assert!(u(&link["opened"]) >= 2, "{link}");
    assert!((report["sim_time_s"].as_f64().expect("time") - 1.5).abs() < 1e-6);
}

/// The bridge's frame path (`bench-can`) at the feedback rate of the default 1 kHz sample
/// rate each way, with its MCAP log: every frame arrives, by the per-message counts and the
/// rolling counters at both ends, and every one is logged. The frames per second it reaches
/// are a timing figure, which the emulated guest cannot give; `scripts/bench-can.sh` measures
/// them.
#[test]
fn the_bridge_and_its_log_lose_no_frame_either_way() {
    let _one = common::serial();
    common::require_vcan("vcan0");
    const FRAMES_PER_S: u64 = 4_000;
    const SECONDS: u64 = 3;
    let dir = tempfile::tempdir().expect("tempdir");
    let o = Command::new(BIN)
        .args([
            "bench-can",
            "--can",
            "vcan0",
            "--seconds",
            &SECONDS.to_string(),
        ])
        .args(["--frames-per-s", &FRAMES_PER_S.to_string(), "--out"])
        .arg(dir.path().join("bench.mcap"))
        .output()
        .expect("bench-can");
    let f: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "bench-can JSON: {e}: {}",
            String::from_utf8_lossy(&o.stderr)
        )
    });
    eprintln!(
        "frame path at {FRAMES_PER_S} frames/s each way: bridge tx {:.0} frames/s, rx {:.0} frames/s, lost {} to the bridge, {} to the peer, {} log messages",
        f["bridge_tx_frames_per_s"],
        f["bridge_rx_frames_per_s"],
        f["frames_lost_to_bridge"],
        f["frames_lost_to_peer"],
        f["log_messages"]
    );
    assert!(o.status.success(), "{f}");
    assert_eq!(u(&f["frames_lost_to_bridge"]), 0, "{f}");
    assert_eq!(u(&f["frames_lost_to_peer"]), 0, "{f}");
    let offered = FRAMES_PER_S * SECONDS;
    let bridge = &f["bridge"]["frames"];
    assert_eq!(
        u(&f["peer"]["tx_by_message"]["CTRL_HEARTBEAT"]),
        offered,
        "{f}"
    );
    assert_eq!(
        u(&bridge["rx_by_message"]["CTRL_HEARTBEAT"]),
        offered,
        "{f}"
    );
    // Four feedback frames per sample, a sample per four frames offered.
    for m in ["EMU_POS_A", "EMU_POS_B", "EMU_POWER", "EMU_TOUCHDOWN"] {
        assert_eq!(u(&bridge["tx_by_message"][m]), offered / 4, "{m}: {f}");
        assert_eq!(u(&f["peer"]["rx_by_message"][m]), offered / 4, "{m}: {f}");
    }
    // The log carries every raw frame, both ways, besides its other channels.
    let frames = u(&bridge["rx_frames"]) + u(&bridge["tx_frames"]);
    assert!(u(&f["log_messages"]) >= frames, "{frames} frames: {f}");
}
