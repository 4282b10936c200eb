//! `touchdown replay`: the sender on the in-process bus (the logged `/can/tx` frames arrive in
//! the logged order, once or pass after pass until stopped) and the command line (`--can` and
//! `--verify` exclusive, `--verify` on a real run, bad input). The replay onto vcan, captured
//! by can-utils' candump, is tests/vcan/replay.rs.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use touchdown::can::Frame;
use touchdown::can::record::{CanDirection, CanRecord};
use touchdown::can::transport::{Link, Loopback, Transport};
use touchdown::emulator::record::LogRecord;
use touchdown::log::run_log::{RunLog, RunMeta};
use touchdown::replay::send::{Schedule, Settings, send};

fn meta() -> RunMeta {
    RunMeta {
        config_toml: String::new(),
        scenario_toml: String::new(),
        attachments: Vec::new(),
        rate_hz: 10_000.0,
        virtual_time: false,
        command_line: "test".into(),
        can_bus: Some("loopback".into()),
    }
}

/// A log of `tx` frames the emulator sent 200 us apart and a few it received.
fn synthetic_log(path: &Path, tx: usize) -> Vec<Frame> {
    let mut log = RunLog::create(path, &meta()).expect("create log");
    let mut frames = Vec::new();
    for i in 0..tx {
        let frame = Frame::standard(0x100 + (i % 5) as u16, &(i as u64).to_le_bytes());
        frames.push(frame);
        let can = |direction, wall_time_ns, frame| {
            LogRecord::Can(CanRecord {
                direction,
                wall_time_ns,
                sim_time_s: i as f64 * 2e-4,
                frame,
            })
        };
        log.write(&can(
            CanDirection::Tx,
            1_700_000_000_000_000_000 + i as u64 * 200_000,
            frame,
        ))
        .expect("write");
        if i % 50 == 0 {
            let rx = Frame::standard(0x200, &[i as u8]);
            log.write(&can(CanDirection::Rx, 1_700_000_000_000_000_000, rx))
                .expect("write");
        }
    }
    log.finish(&serde_json::json!({})).expect("finish");
    frames
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

#[test]
fn replay_on_the_loopback_bus_sends_the_logged_tx_frames_in_order() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("log.mcap");
    let frames = synthetic_log(&path, 300);
    let schedule = Schedule::from_log(&path).expect("schedule");
    assert_eq!(schedule.len(), 300);
    assert_eq!(schedule.span_ns(), 299 * 200_000);
    let bus = Loopback::new();
    let received = runtime().block_on(async {
        let listener = bus.open().expect("listener");
        let settings = Settings {
            rate: 4.0,
            repeat: false,
        };
        let report = send(&bus, &schedule, &settings, || false)
            .await
            .expect("replay");
        assert_eq!(report.frames_sent, 300);
        assert_eq!(report.passes, 1);
        assert_eq!(report.send_errors, 0);
        assert!(!report.stopped);
        assert!(report.worst_lateness_ms >= report.mean_lateness_ms);
        // At rate 4, 59.8 ms of frames take at least 14.95 ms.
        assert!(report.wall_time_s >= 299.0 * 200e-6 / 4.0, "{report:?}");
        let mut got = Vec::new();
        for _ in 0..300 {
            got.push(listener.recv().await.expect("frame"));
        }
        got
    });
    assert_eq!(received, frames);
}

#[test]
fn replay_with_repeat_runs_pass_after_pass_until_stopped() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("log.mcap");
    let frames = synthetic_log(&path, 40);
    let schedule = Schedule::from_log(&path).expect("schedule");
    let bus = Loopback::new();
    let received = AtomicUsize::new(0);
    let want = 40 * 2 + 13;
    let (report, got) = runtime().block_on(async {
        let listener = bus.open().expect("listener");
        let settings = Settings {
            rate: 8.0,
            repeat: true,
        };
        let sender = send(&bus, &schedule, &settings, || {
            received.load(Ordering::SeqCst) >= want
        });
        let receiver = async {
            let mut got = Vec::new();
            while got.len() < want {
                got.push(listener.recv().await.expect("frame"));
                received.store(got.len(), Ordering::SeqCst);
            }
            got
        };
        let (report, got) = tokio::join!(sender, receiver);
        (report.expect("replay"), got)
    });
    assert!(report.stopped);
    assert!(report.passes >= 2, "{report:?}");
    let expected: Vec<Frame> = frames.iter().cycle().take(want).copied().collect();
    assert_eq!(got, expected);
    assert!(report.frames_sent as usize >= want);
}

fn touchdown(args: &[&str]) -> common::Output {
    common::run(args)
}

/// A real-time run of the built-in power loss with its in-process controller, for its log. The
/// scenario drops the built-in 5 ms shutdown deadline, which a real-time run on a shared VM can
/// miss (6.8 ms seen once in CI) and which `bus_scenarios` and `rig_controller` test; what is
/// tested here is the replay of whatever the run logged.
fn real_run(dir: &Path) -> PathBuf {
    let out = dir.join("run.mcap");
    let scenario = dir.join("power-loss.toml");
    std::fs::write(
        &scenario,
        "name = \"power loss, for its log\"\nduration_s = 0.3\n[[events]]\nat_s = 0.2\nkind = \"power_loss\"\n[expect]\nshutdown_reason = \"power_loss\"\ndrop_detected = true\n",
    )
    .expect("scenario");
    let o = touchdown(&[
        "emulate",
        "--scenario",
        scenario.to_str().expect("utf-8"),
        "--duration-s",
        "0.3",
        "--no-publish",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    // INCONCLUSIVE (3) when the VM stalled the emulator around the power loss: the log is
    // what is replayed either way.
    assert!(o.code == 0 || o.code == 3, "{}", o.stderr);
    out
}

#[test]
fn replay_command_line() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let run = real_run(dir.path());
    let run_s = run.to_str().expect("utf-8");

    // --verify on a real-time run with the in-process controller: the same bytes.
    let o = touchdown(&["replay", run_s, "--verify", "--json"]);
    assert_eq!(o.code, 0, "{}{}", o.stdout, o.stderr);
    let report: serde_json::Value = serde_json::from_str(&o.stdout).expect("JSON report");
    assert_eq!(report["divergence"], serde_json::Value::Null);
    assert_eq!(report["steps"], 3000);
    assert!(report["messages_compared"].as_u64().expect("count") > 100);
    let o = touchdown(&["replay", run_s, "--verify"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.contains("identical to the log"), "{}", o.stdout);

    // --can and --verify exclude each other; one is needed; --rate and --loop go with --can.
    for args in [
        &["replay", run_s, "--can", "vcan0", "--verify"][..],
        &["replay", run_s],
        &["replay", run_s, "--verify", "--rate", "2"],
        &["replay", run_s, "--verify", "--loop"],
    ] {
        let o = touchdown(args);
        assert_eq!(o.code, 2, "{args:?}: {}", o.stderr);
    }
    let o = touchdown(&["replay", run_s, "--can", "vcan0", "--rate", "0"]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr.contains("--rate: 0 is not a positive number"),
        "{}",
        o.stderr
    );

    // A log without /can/tx frames has nothing to replay; an imported candump log has no
    // model to verify.
    let empty = dir.path().join("empty.mcap");
    RunLog::create(&empty, &meta())
        .expect("create")
        .finish(&serde_json::json!({}))
        .expect("finish");
    let o = touchdown(&["replay", empty.to_str().expect("utf-8"), "--can", "vcan0"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("no /can/tx frames to replay"),
        "{}",
        o.stderr
    );
    let o = touchdown(&["replay", empty.to_str().expect("utf-8"), "--verify"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("has no config_toml"), "{}", o.stderr);
}
