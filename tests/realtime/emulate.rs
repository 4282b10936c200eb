//! `touchdown emulate`: the run report, determinism in virtual time, the state stream to a
//! second process over iceoryx2, SIGTERM finalizing the log, and the logs read by the Python
//! `mcap` package.

use crate::common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use touchdown::log::read::read_raw_topics;
use touchdown::log::run_log::{TOPIC_CONTACT, TOPIC_EVENTS, TOPIC_ROTOR, TOPIC_SFD, TOPIC_THERMAL};

fn prefix(test: &str) -> String {
    common::iox2_prefix(test)
}

fn emulate(args: &[&str], prefix: &str) -> Command {
    let mut c = common::touchdown_command(&["emulate"], prefix);
    c.args(args);
    c
}

use common::finish;

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// The default run in virtual time: levitated at 20,000 rpm until power goes at 0.2 s, then the
/// drop. The report has the fields the issue names; the drop starts after the bus has fallen
/// below its undervoltage threshold (τ ln(150/100) = 8.1 ms after power loss for the paper's
/// `[amb]`) and the rotor has crossed the 0.3 mm gap (at least √(2c/g) = 7.8 ms of free fall);
/// the log holds every state record the solver sent, none dropped, and the Python `mcap` reader
/// opens it.
#[test]
fn default_run_in_virtual_time_reports_the_drop() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run.mcap");
    let child = emulate(
        &[
            "--virtual-time",
            "--duration-s",
            "0.5",
            "--json",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        &prefix("default"),
    )
    .spawn()
    .expect("spawn");
    let (code, stdout, stderr) = finish(child, Duration::from_secs(120));
    assert_eq!(code, 0, "{stderr}");
    let r = json(&stdout);
    let timing = &r["timing"];
    for key in [
        "period_us",
        "lateness_us_p50",
        "lateness_us_p99",
        "lateness_us_p999",
        "lateness_us_max",
        "compute_us_p50",
        "compute_us_max",
        "overruns",
        "steps",
    ] {
        assert!(timing[key].is_number(), "timing.{key} in {timing}");
    }
    assert_eq!(timing["steps"], 5000);
    assert_eq!(timing["period_us"], 100.0);
    assert_eq!(r["log"]["dropped"], 0);
    assert_eq!(r["log"]["path"], out.to_str().expect("utf-8"));
    let drop = &r["drop"];
    let touchdown = drop["touchdown_time_s"].as_f64().expect("a touchdown");
    let undervoltage_s = 0.02 * (150.0f64 / 100.0).ln();
    let free_fall_s = (2.0 * 0.3e-3 / 9.81f64).sqrt();
    assert!(
        touchdown > 0.2 + undervoltage_s + 0.9 * free_fall_s && touchdown < 0.26,
        "touchdown at {touchdown} s"
    );
    assert!(drop["max_contact_force_n"].as_f64().expect("force") > 1000.0);
    assert!(drop["max_penetration_um"].as_f64().expect("penetration") > 0.0);
    assert!(drop["backward_whirl"].is_boolean());

    let topics = read_raw_topics(&out, &[TOPIC_ROTOR]).expect("the log reads");
    // The initial sample and every 10th of 5000 steps.
    assert_eq!(topics[TOPIC_ROTOR].len(), 501);
    let check = common::check_mcap(&out);
    assert_eq!(check["bad_json"], 0, "{check}");
    assert_eq!(check["counts"][TOPIC_ROTOR], 501, "{check}");
    assert_eq!(check["counts"]["/rt/timing"], 5000, "{check}");
    let metadata = check["metadata"].as_array().expect("metadata");
    assert!(metadata.iter().any(|m| m == "touchdown.run"), "{check}");
    assert!(metadata.iter().any(|m| m == "touchdown.summary"), "{check}");
    let total: u64 = check["counts"]
        .as_object()
        .expect("counts")
        .values()
        .map(|v| v.as_u64().expect("count"))
        .sum();
    assert_eq!(Some(total), r["log"]["messages"].as_u64(), "{check}");
}

/// Two virtual-time runs of the same configuration write byte-identical state channels.
#[test]
fn virtual_time_runs_are_deterministic() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let paths: Vec<_> = (0..2)
        .map(|k| dir.path().join(format!("run{k}.mcap")))
        .collect();
    for (k, p) in paths.iter().enumerate() {
        let child = emulate(
            &[
                "--virtual-time",
                "--duration-s",
                "0.35",
                "--no-publish",
                "--out",
                p.to_str().expect("utf-8"),
            ],
            &prefix(&format!("determinism{k}")),
        )
        .spawn()
        .expect("spawn");
        let (code, _, stderr) = finish(child, Duration::from_secs(120));
        assert_eq!(code, 0, "{stderr}");
    }
    let topics = [
        TOPIC_ROTOR,
        TOPIC_CONTACT,
        TOPIC_SFD,
        TOPIC_THERMAL,
        TOPIC_EVENTS,
    ];
    let a = read_raw_topics(&paths[0], &topics).expect("first log");
    let b = read_raw_topics(&paths[1], &topics).expect("second log");
    for t in topics {
        let (x, y) = (&a[t], &b[t]);
        assert!(!x.is_empty(), "{t} is empty");
        assert_eq!(x.len(), y.len(), "{t}: message counts differ");
        for (m, n) in x.iter().zip(y) {
            assert_eq!(m.log_time_ns, n.log_time_ns, "{t}");
            assert_eq!(m.data, n.data, "{t} at {} ns", m.log_time_ns);
        }
    }
    // The run reached the drop, so the channels carry more than a levitated rotor.
    assert!(
        a[TOPIC_EVENTS].len() >= 3,
        "power loss, power-good lost, first contact"
    );
}

/// A second process, `touchdown monitor`, subscribes over iceoryx2 and receives the state at
/// the decimated rate (every 10th step) without a gap, in real time.
#[test]
fn monitor_receives_the_emulator_state_without_gaps() {
    let _one = common::serial();
    let prefix = prefix("monitor");
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run.mcap");
    let monitor = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["monitor", "--json", "--count", "3000", "--timeout-s", "20"])
        .env("TOUCHDOWN_IOX2_PREFIX", &prefix)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn monitor");
    // Let the monitor open the service first, so it sees the stream from its start.
    std::thread::sleep(Duration::from_millis(500));
    let emulator = emulate(
        &[
            "--duration-s",
            "3.0",
            "--json",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        &prefix,
    )
    .spawn()
    .expect("spawn emulator");
    let (code, stdout, stderr) = finish(emulator, Duration::from_secs(120));
    // INCONCLUSIVE (3) when the VM stalled the emulator around the power loss: what is tested
    // here is the stream.
    assert!(code == 0 || code == 3, "{stderr}");
    let r = json(&stdout);
    assert_eq!(r["shm"]["published"], 3000, "{r}");
    assert_eq!(r["shm"]["dropped"], 0, "{r}");
    let (mcode, mout, merr) = finish(monitor, Duration::from_secs(60));
    assert_eq!(mcode, 0, "{merr}");
    let m = json(&mout);
    assert_eq!(m["received"], 3000, "{m}");
    assert_eq!(m["gaps"], 0, "{m}");
    assert_eq!(m["decimation"], 10, "{m}");
    assert_eq!(m["first_step"], 10, "{m}");
    assert_eq!(m["last_step"], 30000, "{m}");
}

/// SIGTERM in the middle of a real-time run stops the solver, finalizes the log (summary and
/// indexes written: the Python reader opens it; its `touchdown.summary` says who stopped it)
/// and prints the report with an INCONCLUSIVE verdict, exit status 143 = 128 + SIGTERM (issue
/// 22, 3: it was PASS and 0, so a CI job killed by its timeout looked green).
#[test]
fn sigterm_mid_run_leaves_a_valid_log() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run.mcap");
    let child = emulate(
        &[
            "--duration-s",
            "20",
            "--no-publish",
            "--json",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        &prefix("sigterm"),
    )
    .spawn()
    .expect("spawn");
    wait_for_growth(&out, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(500));
    let pid = i32::try_from(child.id()).expect("pid");
    // SAFETY: kill(2) with a child's pid and a valid signal number has no memory effects.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    let (code, stdout, stderr) = finish(child, Duration::from_secs(30));
    assert_eq!(code, 128 + libc::SIGTERM, "{stderr}");
    assert!(stderr.contains("stopped by SIGTERM"), "{stderr}");
    let r = json(&stdout);
    assert_eq!(r["interrupted_by"], "SIGTERM", "{r}");
    assert_eq!(r["verdict"]["status"], "INCONCLUSIVE", "{r}");
    assert!(r["verdict"]["pass"] == false, "{r}");
    let summary = touchdown::log::read::metadata(&out, "touchdown.summary")
        .expect("the log reads")
        .expect("a touchdown.summary");
    let logged: serde_json::Value =
        serde_json::from_str(&summary["summary_json"]).expect("summary JSON");
    assert_eq!(logged["interrupted_by"], "SIGTERM", "{logged}");
    assert_eq!(logged["verdict"]["status"], "INCONCLUSIVE", "{logged}");
    let t = r["sim_time_s"].as_f64().expect("time");
    assert!(t > 0.1 && t < 19.0, "stopped at {t} s");
    let check = common::check_mcap(&out);
    assert_eq!(check["bad_json"], 0, "{check}");
    let steps = r["timing"]["steps"].as_u64().expect("steps");
    assert_eq!(
        check["counts"]["/rt/timing"].as_u64(),
        Some(steps),
        "{check}"
    );
    let metadata = check["metadata"].as_array().expect("metadata");
    assert!(metadata.iter().any(|m| m == "touchdown.summary"), "{check}");
}

fn wait_for_growth(path: &Path, limit: Duration) {
    let started = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) == 0 {
        assert!(
            started.elapsed() < limit,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
