//! touchdown's replay and can-utils on real vcan: `touchdown replay --can vcan0` captured by
//! `candump -L vcan0` gives the logged `/can/tx` frames in the logged order, and `canplayer`
//! playing an export onto vcan0 (the emulator's lines only, by interface assignment) is what
//! `touchdown rig-controller --can vcan0` counts, message by message.
//!
//! The run log is made by the test itself: `touchdown emulate` in real time for 0.3 s with
//! the in-process reference controller (no vcan needed), once for both tests. The replay runs
//! at `--rate 2.0` to save guest time. Needs `vcan0` (`scripts/test-vcan.sh` runs it in a QEMU
//! guest where the kernel has no CAN). The guest runs under software emulation, so nothing here asserts timing: sequences and counts only.

use crate::common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;
use touchdown::can::Protocol;
use touchdown::can::record::CanDirection;
use touchdown::log::can_frames::read_can_records;
use touchdown::log::candump::{Line, parse_line};

const BIN: &str = env!("CARGO_BIN_EXE_touchdown");

/// A watchdog against a hung child or a frame that never comes (not a timing assertion).
const WATCHDOG: Duration = Duration::from_secs(300);

/// The id of the test's own marker frames: no protocol message.
const MARKER_ID: u32 = 0x7FF;

/// The run log both tests replay: made once, kept for the life of the test process.
fn run_log() -> &'static Path {
    static LOG: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, path) = LOG.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("run.mcap");
        let t = Instant::now();
        let o = Command::new(BIN)
            .args([
                "emulate",
                "--duration-s",
                "0.3",
                "--no-publish",
                "--no-realtime",
            ])
            .args(["--json", "--out"])
            .arg(&path)
            .output()
            .expect("run emulate");
        // The verdict may fail in an emulated guest (its checks are in wall time): only the
        // log matters here.
        let report: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
            panic!(
                "emulate's JSON: {e}; stderr: {}",
                String::from_utf8_lossy(&o.stderr)
            )
        });
        eprintln!(
            "run log: emulate exit {:?}, {} CAN frames sent, {:.1} s wall",
            o.status.code(),
            report["can"]["frames"]["tx_frames"],
            t.elapsed().as_secs_f64()
        );
        (dir, path)
    });
    path
}

/// The log's `/can/tx` frames in wall-time order (a stable sort) as (id, data).
fn logged_tx(path: &Path) -> Vec<(u32, Vec<u8>)> {
    let mut tx: Vec<_> = read_can_records(path)
        .expect("read the log")
        .into_iter()
        .filter(|r| r.direction == CanDirection::Tx)
        .collect();
    tx.sort_by_key(|r| r.wall_time_ns);
    tx.iter()
        .map(|r| (r.frame.id, r.frame.payload().to_vec()))
        .collect()
}

/// `candump -L` on an interface, its lines read on a thread.
struct Candump {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Candump {
    fn start(iface: &str) -> Candump {
        // An 8 MiB receive buffer: the emulated guest's candump falls behind a burst.
        let mut child = Command::new("candump")
            .args(["-L", "-r", "8388608", iface])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start candump (can-utils: scripts/setup.sh installs it)");
        let stdout = child.stdout.take().expect("candump stdout");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Candump { child, lines }
    }

    /// Reads lines into `seen` until one satisfies `done`; false if none came within `wait`.
    fn read_until(
        &self,
        seen: &mut Vec<String>,
        wait: Duration,
        done: impl Fn(&str) -> bool,
    ) -> bool {
        let until = Instant::now() + wait;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    let last = done(&line);
                    seen.push(line);
                    if last {
                        return true;
                    }
                }
                Err(_) => return false,
            }
        }
    }

    /// Sends marker frames until candump shows one: its socket is then open.
    fn wait_ready(&self, iface: &str) {
        let started = Instant::now();
        let mut seen = Vec::new();
        while !self.read_until(&mut seen, Duration::from_secs(2), |l| {
            l.ends_with(&format!(" {MARKER_ID:03X}#00"))
        }) {
            cansend(iface, &format!("{MARKER_ID:03X}#00"));
            assert!(started.elapsed() < WATCHDOG, "candump never showed a frame");
        }
    }

    fn stop(mut self) {
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let _ = self.child.wait();
    }
}

fn cansend(iface: &str, frame: &str) {
    let status = Command::new("cansend")
        .args([iface, frame])
        .status()
        .expect("run cansend (can-utils)");
    assert!(status.success(), "cansend {iface} {frame}: {status}");
}

/// The frames of candump lines, without the test's markers, as (id, data).
fn captured_frames(lines: &[String], iface: &str) -> Vec<(u32, Vec<u8>)> {
    lines
        .iter()
        .filter_map(|l| match parse_line(l) {
            Ok(Line::Frame(e)) => {
                assert_eq!(e.interface, iface, "{l}");
                (e.frame.id != MARKER_ID).then(|| (e.frame.id, e.frame.payload().to_vec()))
            }
            Ok(Line::Skipped) => panic!("candump wrote {l:?} (frames dropped?)"),
            other => panic!("candump line {l:?}: {other:?}"),
        })
        .collect()
}

#[test]
fn replay_onto_vcan0_is_captured_by_candump_in_the_logged_order() {
    let _one = common::serial();
    common::require_vcan("vcan0");
    let log = run_log();
    let expected = logged_tx(log);
    assert!(expected.len() > 500, "{} frames", expected.len());
    let capture = Candump::start("vcan0");
    capture.wait_ready("vcan0");

    let t = Instant::now();
    let o = Command::new(BIN)
        .args(["replay", log.to_str().expect("utf-8"), "--can", "vcan0"])
        .args(["--rate", "2.0", "--json"])
        .output()
        .expect("run replay");
    assert!(
        o.status.success(),
        "replay: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report: Value = serde_json::from_slice(&o.stdout).expect("replay's JSON");
    eprintln!(
        "replay at rate 2.0: {} frames sent in {:.3} s ({:.1} s with start-up), worst lateness {:.3} ms, mean {:.3} ms",
        report["frames_sent"],
        report["wall_time_s"].as_f64().unwrap_or(f64::NAN),
        t.elapsed().as_secs_f64(),
        report["worst_lateness_ms"].as_f64().unwrap_or(f64::NAN),
        report["mean_lateness_ms"].as_f64().unwrap_or(f64::NAN),
    );
    assert_eq!(report["frames_sent"], expected.len() as u64);
    assert_eq!(report["send_errors"], 0);

    // A closing marker: once candump shows it, it has shown everything before it.
    cansend("vcan0", &format!("{MARKER_ID:03X}#FF"));
    let mut lines = Vec::new();
    assert!(
        capture.read_until(&mut lines, WATCHDOG, |l| l
            .ends_with(&format!(" {MARKER_ID:03X}#FF"))),
        "candump never showed the closing marker"
    );
    capture.stop();
    let got = captured_frames(&lines, "vcan0");
    eprintln!("candump -L vcan0 captured {} frames", got.len());
    if let Some(i) = got.iter().zip(&expected).position(|(a, b)| a != b) {
        panic!(
            "captured frame {i} is {:03X?}, the log's is {:03X?}",
            got[i], expected[i]
        );
    }
    assert_eq!(got.len(), expected.len());
}

#[test]
fn canplayer_plays_an_export_that_the_rig_controller_counts() {
    let _one = common::serial();
    common::require_vcan("vcan0");
    let log = run_log();
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("run.log");
    let o = Command::new(BIN)
        .args(["export", log.to_str().expect("utf-8"), "--candump"])
        .arg(&file)
        .output()
        .expect("run export");
    assert!(
        o.status.success(),
        "export: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    // What the file holds under vcan0 (the emulator's frames), per message.
    let protocol = Protocol::embedded().expect("protocol");
    let text = std::fs::read_to_string(&file).expect("export");
    let mut expected: BTreeMap<String, u64> = BTreeMap::new();
    let (mut tx_lines, mut rx_lines) = (0u64, 0u64);
    for line in text.lines() {
        let Ok(Line::Frame(e)) = parse_line(line) else {
            panic!("export line {line:?}");
        };
        match e.interface.as_str() {
            "vcan0" => {
                tx_lines += 1;
                let name = protocol.kind_of(e.frame.id).map_or("other", |k| k.name());
                *expected.entry(name.to_string()).or_default() += 1;
            }
            "vcan0-rx" => rx_lines += 1,
            other => panic!("export label {other:?}"),
        }
    }
    assert!(
        tx_lines > 500 && rx_lines > 0,
        "{tx_lines} tx, {rx_lines} rx lines"
    );

    let controller = Command::new(BIN)
        .args(["rig-controller", "--can", "vcan0", "--json"])
        .args(["--feedback-timeout-ms", "500"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start rig-controller");
    // Its heartbeat (CTRL_HEARTBEAT, 0x2F0) on the bus: its socket is open.
    let probe = Candump::start("vcan0");
    let mut seen = Vec::new();
    assert!(
        probe.read_until(&mut seen, WATCHDOG, |l| l.contains(" 2F0#")),
        "no heartbeat from rig-controller"
    );
    probe.stop();

    // The emulator's lines only: canplayer sends the lines of assigned interfaces.
    let t = Instant::now();
    let played = Command::new("canplayer")
        .args(["-I"])
        .arg(&file)
        .arg("vcan0=vcan0")
        .status()
        .expect("run canplayer (can-utils)");
    assert!(played.success(), "canplayer: {played}");
    eprintln!(
        "canplayer played {tx_lines} of {} lines in {:.1} s",
        tx_lines + rx_lines,
        t.elapsed().as_secs_f64()
    );
    // SIGTERM: the controller takes in what is queued, then reports.
    unsafe {
        libc::kill(controller.id() as i32, libc::SIGTERM);
    }
    let out = controller.wait_with_output().expect("controller output");
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "rig-controller's JSON: {e}; stderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let frames = &report["frames"];
    let counted: BTreeMap<String, u64> =
        serde_json::from_value(frames["rx_by_message"].clone()).expect("rx_by_message");
    eprintln!(
        "rig-controller received {} frames: {counted:?}",
        frames["rx_frames"]
    );
    assert_eq!(counted, expected);
    assert_eq!(frames["rx_frames"], tx_lines);
    // In order and complete: the rolling counters never jumped.
    assert_eq!(frames["counter_jumps"], 0);
}
