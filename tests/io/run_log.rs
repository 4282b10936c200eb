//! The MCAP log of a real-time run, from synthetic solver records: read back by the crate and
//! by the independent Python `mcap` reader, byte-identical state messages for identical records,
//! and the logger thread, including a full disk that must never stall the sender.

use crate::common;

use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use touchdown::emulator::record::{Event, EventKind, LogRecord, StateSample, ThermalSample, flags};
use touchdown::log::LogError;
use touchdown::log::read::{metadata, read_raw_topics, read_topics, run_config};
use touchdown::log::run_log::{
    LoggerReport, RunLog, RunMeta, TOPIC_CONTACT, TOPIC_EVENTS, TOPIC_ROTOR, TOPIC_SFD,
    TOPIC_THERMAL, TOPIC_TIMING, spawn_logger,
};
use touchdown::rt::timing::StepTiming;

const STEPS: u64 = 3000;
const PERIOD_NS: u64 = 100_000;
const THERMAL_EVERY: u64 = 100;
const ALL_TOPICS: [&str; 6] = [
    TOPIC_ROTOR,
    TOPIC_CONTACT,
    TOPIC_SFD,
    TOPIC_THERMAL,
    TOPIC_TIMING,
    TOPIC_EVENTS,
];

fn paper_toml() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml"))
        .expect("configs/paper.toml")
}

fn meta(command_line: &str) -> RunMeta {
    RunMeta {
        config_toml: paper_toml(),
        scenario_toml: String::new(),
        attachments: vec![
            ("paper.toml".into(), paper_toml().into_bytes()),
            ("touchdown.dbc".into(), b"VERSION \"\"\n".to_vec()),
        ],
        rate_hz: 1e9 / PERIOD_NS as f64,
        virtual_time: true,
        command_line: command_line.into(),
        can_bus: None,
    }
}

fn state(k: u64) -> StateSample {
    let t = k as f64 * PERIOD_NS as f64 * 1e-9;
    let x = |b: usize, axis: usize| 1e-4 * (t * 700.0 + b as f64 + axis as f64 * 1.3).sin();
    let contact = k.is_multiple_of(7);
    StateSample {
        step: k,
        sim_time_s: t,
        spin_speed_rad_s: 2094.0 - 10.0 * t,
        spin_angle_rad: (2094.0 * t) % std::f64::consts::TAU,
        journal_xy_m: [[x(0, 0), x(0, 1)], [x(1, 0), x(1, 1)]],
        sensor_xy_m: [[x(0, 0), x(0, 1)], [x(1, 0), x(1, 1)]],
        amb_xy_m: [
            [x(0, 0) * 0.9, x(0, 1) * 0.9],
            [x(1, 0) * 0.9, x(1, 1) * 0.9],
        ],
        amb_current_a: [[0.1, -0.2], [0.3, k as f64 * 1e-3]],
        amb_force_n: [[10.0, -20.0], [30.0, -40.0]],
        orbit_radius_m: [2.5e-4, 2.6e-4],
        orbit_angle_rad: [700.0 * t, -40.0 * t],
        penetration_m: [1e-6, -3e-6],
        contact_force_n: [if contact { 1234.5 } else { 0.0 }, 17.0],
        friction_force_n: [12.5, 0.0],
        slip_m_s: [3.25, -1.0],
        inner_speed_rad_s: [100.0, 200.0],
        outer_xy_m: [[1e-6, -2e-6], [3e-6, -4e-6]],
        sfd_force_n: [[5.0, -6.0], [7.0, -8.0]],
        ball_temperature_rise_c: [0.5, 0.25],
        bus_voltage_v: 300.0 - t,
        flags: flags::POWERED
            | flags::AMPLIFIERS_ENABLED
            | if contact { flags::CONTACT_A } else { 0 },
        substeps: 4,
    }
}

fn timing(k: u64) -> StepTiming {
    StepTiming {
        step: k,
        deadline_ns: 5_000_000_000 + k * PERIOD_NS,
        lateness_ns: 20_000 + k % 50,
        compute_ns: 30_000 + k % 13,
        period_ns: if k == 0 { 0 } else { PERIOD_NS },
        overruns: k / 1000,
    }
}

fn thermal(k: u64) -> ThermalSample {
    let t = k as f64 * PERIOD_NS as f64 * 1e-9;
    ThermalSample {
        sim_time_s: t,
        temperatures_c: [
            [20.0 + t, 21.0, 22.0, 23.0, 24.0],
            [30.0, 31.0, 32.0, 33.0, 34.0 + t],
        ],
    }
}

fn events() -> Vec<Event> {
    vec![
        Event {
            sim_time_s: 0.01,
            kind: EventKind::PowerLoss,
            bearing: None,
            value: None,
        },
        Event {
            sim_time_s: 0.0123,
            kind: EventKind::FirstContact,
            bearing: Some(1),
            value: Some(1234.5),
        },
        Event {
            sim_time_s: 0.2,
            kind: EventKind::Overrun,
            bearing: None,
            value: Some(3.0),
        },
    ]
}

/// The records of a run, in the order the solver would emit them.
fn records() -> Vec<LogRecord> {
    let mut out = Vec::new();
    let mut events = events().into_iter().peekable();
    for k in 0..STEPS {
        let s = state(k);
        out.push(LogRecord::State(s));
        out.push(LogRecord::Timing(timing(k)));
        if k.is_multiple_of(THERMAL_EVERY) {
            out.push(LogRecord::Thermal(thermal(k)));
        }
        while let Some(e) = events.next_if(|e| e.sim_time_s <= s.sim_time_s) {
            out.push(LogRecord::Event(e));
        }
    }
    out
}

const THERMALS: u64 = STEPS / THERMAL_EVERY;
const EVENTS: u64 = 3;
const MESSAGES: u64 = 4 * STEPS + THERMALS + EVENTS;

fn write_log(path: &Path, command_line: &str) -> touchdown::log::run_log::RunLogStats {
    let mut log = RunLog::create(path, &meta(command_line)).expect("create");
    for r in records() {
        log.write(&r).expect("write");
    }
    assert_eq!(log.messages(), MESSAGES);
    log.finish(&serde_json::json!({"steps": STEPS, "overruns": 2}))
        .expect("finish")
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// A number of a parsed message (serde_json's default parser may be off by an ulp, so floats are
/// compared with [`close`]).
fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn written_log_reads_back_per_channel() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let stats = write_log(&path, "touchdown run --virtual-time");
    assert_eq!(stats.path, path);
    assert_eq!(stats.messages, MESSAGES);
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());

    let topics = read_topics(&path, &ALL_TOPICS).unwrap();
    let count = |t: &str| topics[t].len() as u64;
    assert_eq!(
        ALL_TOPICS.map(count),
        [STEPS, STEPS, STEPS, THERMALS, STEPS, EVENTS]
    );

    for (k, m) in topics[TOPIC_ROTOR].iter().enumerate() {
        let s = state(k as u64);
        let v = &m.value;
        assert_eq!(m.log_time_ns, (s.sim_time_s * 1e9).round() as u64);
        assert_eq!(v["step"], k as u64);
        assert!(close(f(&v["time_s"]), s.sim_time_s));
        assert!(close(
            f(&v["spin_speed_rpm"]),
            s.spin_speed_rad_s * 30.0 / std::f64::consts::PI
        ));
        for b in 0..2 {
            let j = &v["journals"][b];
            assert!(close(f(&j["x_um"]), s.journal_xy_m[b][0] * 1e6), "{v}");
            assert!(close(f(&j["y_um"]), s.journal_xy_m[b][1] * 1e6), "{v}");
            assert!(close(f(&j["orbit_radius_um"]), s.orbit_radius_m[b] * 1e6));
            assert!(close(
                f(&j["orbit_turns"]),
                s.orbit_angle_rad[b] / std::f64::consts::TAU
            ));
            assert!(close(f(&j["penetration_um"]), s.penetration_m[b] * 1e6));
            let a = &v["amb"][b];
            assert!(close(f(&a["x_um"]), s.amb_xy_m[b][0] * 1e6));
            assert!(close(f(&a["current_y_a"]), s.amb_current_a[b][1]));
            assert_eq!(f(&a["force_x_n"]), s.amb_force_n[b][0]);
        }
        assert!(close(f(&v["bus_voltage_v"]), s.bus_voltage_v));
        assert_eq!(v["flags"]["powered"], true);
        assert_eq!(v["flags"]["power_good"], false);
        assert_eq!(v["flags"]["amplifiers_enabled"], true);
        assert_eq!(v["flags"]["contact_a"], k.is_multiple_of(7));
        assert_eq!(v["flags"]["contact_b"], false);
    }
    for (k, m) in topics[TOPIC_CONTACT].iter().enumerate() {
        let s = state(k as u64);
        let b = &m.value["bearings"];
        assert_eq!(m.log_time_ns, (s.sim_time_s * 1e9).round() as u64);
        assert_eq!(f(&b[0]["contact_force_n"]), s.contact_force_n[0]);
        assert_eq!(f(&b[0]["friction_force_n"]), 12.5);
        assert_eq!(f(&b[1]["slip_m_s"]), -1.0);
        assert!(close(
            f(&b[1]["inner_speed_rpm"]),
            200.0 * 30.0 / std::f64::consts::PI
        ));
        assert!(close(f(&b[1]["outer_y_um"]), -4.0));
        assert_eq!(f(&b[0]["ball_temperature_rise_c"]), 0.5);
    }
    let sfd = &topics[TOPIC_SFD][STEPS as usize - 1].value;
    assert_eq!(sfd["step"], STEPS - 1);
    assert_eq!(
        (
            f(&sfd["bearings"][1]["fx_n"]),
            f(&sfd["bearings"][1]["fy_n"])
        ),
        (7.0, -8.0)
    );

    for (k, m) in topics[TOPIC_TIMING].iter().enumerate() {
        let t = timing(k as u64);
        assert_eq!(m.log_time_ns, t.deadline_ns);
        assert_eq!(m.value, serde_json::to_value(t).unwrap());
    }
    for (i, m) in topics[TOPIC_THERMAL].iter().enumerate() {
        let t = thermal(i as u64 * THERMAL_EVERY);
        let b = &m.value["bearings"];
        assert_eq!(m.log_time_ns, (t.sim_time_s * 1e9).round() as u64);
        assert!(close(f(&b[0]["inner_race_c"]), t.temperatures_c[0][0]));
        assert_eq!(f(&b[0]["housing_c"]), 23.0);
        assert!(close(f(&b[1]["shaft_c"]), t.temperatures_c[1][4]));
    }
    let ev = &topics[TOPIC_EVENTS];
    assert_eq!(
        ev[0].value,
        serde_json::json!({"time_s": 0.01, "kind": "power_loss"})
    );
    assert_eq!(ev[0].log_time_ns, 10_000_000);
    assert_eq!(
        ev[1].value,
        serde_json::json!({"time_s": 0.0123, "kind": "first_contact", "bearing": 1, "value": 1234.5})
    );
    assert_eq!(ev[1].log_time_ns, 12_300_000);
    assert_eq!(ev[2].value["kind"], "overrun");

    let run = metadata(&path, "touchdown.run")
        .unwrap()
        .expect("touchdown.run");
    assert_eq!(run["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(run["rate_hz"], "10000");
    assert_eq!(run["virtual_time"], "true");
    assert_eq!(run["command_line"], "touchdown run --virtual-time");
    assert_eq!(run["config_toml"], paper_toml());
    run_config(&path).expect("the resolved config parses back");
    let summary = metadata(&path, "touchdown.summary")
        .unwrap()
        .expect("summary");
    let summary: serde_json::Value = serde_json::from_str(&summary["summary_json"]).unwrap();
    assert_eq!(summary, serde_json::json!({"steps": STEPS, "overruns": 2}));

    let bytes = std::fs::read(&path).unwrap();
    let mut attachments = Vec::new();
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Attachment { header, data, .. } = record.unwrap() {
            attachments.push((header.name, header.media_type, data.into_owned()));
        }
    }
    assert_eq!(
        attachments,
        vec![
            (
                "paper.toml".into(),
                "application/toml".into(),
                paper_toml().into_bytes()
            ),
            (
                "touchdown.dbc".into(),
                "text/plain".into(),
                b"VERSION \"\"\n".to_vec()
            ),
        ]
    );
}

#[test]
fn python_mcap_reads_the_run_log() {
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if !venv.exists() {
        eprintln!(
            "skipped: {} is missing (run scripts/setup.sh)",
            venv.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_log(&path, "touchdown run");
    let check = common::check_mcap(&path);
    for (topic, n) in [
        (TOPIC_ROTOR, STEPS),
        (TOPIC_CONTACT, STEPS),
        (TOPIC_SFD, STEPS),
        (TOPIC_THERMAL, THERMALS),
        (TOPIC_TIMING, STEPS),
        (TOPIC_EVENTS, EVENTS),
    ] {
        assert_eq!(check["counts"][topic], n, "{topic}: {check}");
        assert_eq!(
            check["encodings"][topic],
            serde_json::json!(["json", "jsonschema"]),
            "{check}"
        );
    }
    assert_eq!(check["bad_json"], 0, "{check}");
    assert_eq!(check["statistics_message_count"], MESSAGES, "{check}");
    assert_eq!(
        check["metadata"],
        serde_json::json!(["touchdown.run", "touchdown.summary"])
    );
    assert_eq!(
        check["attachments"],
        serde_json::json!(["paper.toml", "touchdown.dbc"])
    );
}

/// Equal records give byte-identical state messages, whatever the run's metadata says.
#[test]
fn identical_records_give_identical_state_messages() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    write_log(&a, "first");
    write_log(&b, "second, other metadata");
    let topics = [
        TOPIC_ROTOR,
        TOPIC_CONTACT,
        TOPIC_SFD,
        TOPIC_THERMAL,
        TOPIC_EVENTS,
    ];
    let (ra, rb) = (
        read_raw_topics(&a, &topics).unwrap(),
        read_raw_topics(&b, &topics).unwrap(),
    );
    for t in topics {
        assert!(!ra[t].is_empty());
        assert!(ra[t] == rb[t], "{t} differs");
    }
}

/// Joins the logger within a watchdog's limit: a hang fails the test instead of stalling it.
fn join_within(handle: std::thread::JoinHandle<LoggerReport>, limit: Duration) -> LoggerReport {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        // The receiver is gone only if the watchdog already fired.
        let _ = tx.send(handle.join());
    });
    rx.recv_timeout(limit)
        .expect("the logger ends once its senders are gone")
        .expect("the logger does not panic")
}

#[test]
fn logger_thread_writes_everything_then_hands_the_log_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let records = records();
    let (tx, rx) = crossbeam_channel::bounded(records.len());
    let bridge = tx.clone();
    let log = RunLog::create(&path, &meta("logger")).unwrap();
    let handle = spawn_logger(rx, log).unwrap();
    assert_eq!(
        handle.thread().name(),
        Some(touchdown::log::run_log::LOGGER_THREAD_NAME)
    );
    let (solver, rest) = records.split_at(records.len() / 2);
    for r in solver {
        tx.try_send(*r).expect("the queue holds every record");
    }
    drop(tx);
    for r in rest {
        bridge.try_send(*r).expect("the queue holds every record");
    }
    drop(bridge);
    let report = join_within(handle, Duration::from_secs(60));
    assert!(report.error.is_none(), "{:?}", report.error);
    assert_eq!(report.records, records.len() as u64);
    assert_eq!(report.messages, MESSAGES);
    let stats = report.log.finish(&serde_json::json!({})).unwrap();
    assert_eq!(stats.messages, MESSAGES);
    let topics = read_topics(&path, &ALL_TOPICS).unwrap();
    assert_eq!(topics[TOPIC_ROTOR].len() as u64, STEPS);
    assert_eq!(topics[TOPIC_TIMING].len() as u64, STEPS);
    assert_eq!(topics[TOPIC_EVENTS].len() as u64, EVENTS);
}

/// Points the file descriptor the process holds open on `path` at /dev/full, where every
/// write fails with ENOSPC: the disk fills up in the middle of a run.
fn fill_disk_under(path: &Path) {
    let target = std::fs::canonicalize(path).unwrap();
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    for entry in std::fs::read_dir("/proc/self/fd").unwrap() {
        let entry = entry.unwrap();
        if std::fs::read_link(entry.path()).ok().as_ref() == Some(&target) {
            let fd: i32 = entry.file_name().to_str().unwrap().parse().unwrap();
            // SAFETY: both descriptors are open; `fd` stays open, now on /dev/full.
            assert!(unsafe { libc::dup2(full.as_raw_fd(), fd) } >= 0);
            return;
        }
    }
    panic!("no open descriptor on {}", target.display());
}

/// A log that cannot even be created on a full disk says so, with the OS error.
#[test]
fn full_disk_at_creation_is_an_io_error() {
    match RunLog::create(Path::new("/dev/full"), &meta("disk full")) {
        Err(e @ LogError::Io { .. }) => {
            assert!(e.to_string().contains("No space left on device"), "{e}")
        }
        Err(e) => panic!("expected ENOSPC, got {e:?}"),
        Ok(_) => panic!("a log on /dev/full cannot be created"),
    }
}

/// When the disk fills up mid-run the logger reports the error and keeps draining: the
/// sender's `try_send` never blocks and the logger ends when the sender is dropped.
#[test]
fn full_disk_is_reported_and_never_blocks_the_sender() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let log = RunLog::create(&path, &meta("disk full")).unwrap();
    fill_disk_under(&path);
    let (tx, rx) = crossbeam_channel::bounded(1024);
    let handle = spawn_logger(rx, log).unwrap();
    // Enough messages to close several 1 MiB chunks.
    const SENT: u64 = 30_000;
    let (mut queued, mut full_count) = (0u64, 0u64);
    for k in 0..SENT {
        match tx.try_send(LogRecord::State(state(k))) {
            Ok(()) => queued += 1,
            Err(crossbeam_channel::TrySendError::Full(_)) => full_count += 1,
            Err(e) => panic!("the logger hung up early: {e}"),
        }
        if k.is_multiple_of(256) {
            std::thread::yield_now();
        }
    }
    assert_eq!(queued + full_count, SENT);
    drop(tx);
    let report = join_within(handle, Duration::from_secs(60));
    assert_eq!(report.records, queued, "every queued record was drained");
    match &report.error {
        Some(LogError::Io { cause, .. }) => {
            assert_eq!(cause.raw_os_error(), Some(libc::ENOSPC), "{cause}")
        }
        other => panic!("expected ENOSPC, got {other:?}"),
    }
    assert!(report.messages < 3 * queued, "{} messages", report.messages);
    // Each state record is three messages; the one that failed and every later one are lost.
    assert_eq!(report.records_lost, queued - report.messages / 3);
    let message = report.error.as_ref().unwrap().to_string();
    assert!(message.contains("No space left on device"), "{message}");
    assert!(report.log.finish(&serde_json::json!({})).is_err());
}
