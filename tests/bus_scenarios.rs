//! Every scenario of configs/scenarios, end to end over the in-process CAN bus: the emulator in
//! real time, the bridge, the reference controller on the loopback bus. Each passes with the
//! behaving controller and fails, for the reason its fault stands for, with each `--fault`.
//! The frame counts of both ends agree (the loopback bus loses nothing) and the run log holds
//! every frame the bridge sent and received.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use touchdown::config::MachineConfig;
use touchdown::emulator::run::{CanBus, RunOptions, RunReport, run};
use touchdown::log::run_log::RunMeta;
use touchdown::rig::controller::Fault;
use touchdown::scenario::Scenario;

fn scenarios() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("configs/scenarios")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

fn run_with(path: &Path, fault: Fault, log: &Path) -> (Scenario, RunReport) {
    let config = MachineConfig::paper().expect("paper machine");
    let scenario = Scenario::load_or_default(Some(path)).expect("scenario");
    let options = RunOptions {
        virtual_time: false,
        log_path: log.to_path_buf(),
        meta: RunMeta {
            config_toml: toml::to_string(&config).expect("config TOML"),
            scenario_toml: toml::to_string(&scenario).expect("scenario TOML"),
            attachments: Vec::new(),
            rate_hz: config.rt.rate_hz,
            virtual_time: false,
            command_line: "tests/bus_scenarios.rs".into(),
            can_bus: Some("loopback".into()),
        },
        publish: false,
        can: Some(CanBus::Loopback {
            controller: Some(fault),
        }),
    };
    let report = run(&config, &scenario, &options).expect("run");
    (scenario, report)
}

fn failed(report: &RunReport) -> BTreeSet<&'static str> {
    let v = report.verdict.as_ref().expect("a verdict");
    v.checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect()
}

#[test]
fn every_scenario_passes_with_the_reference_controller_and_fails_with_each_fault() {
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenarios();
    assert!(files.len() >= 6, "{files:?}");
    for path in &files {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        let log = dir.path().join(format!("{name}.mcap"));

        let (scenario, good) = run_with(path, Fault::None, &log);
        assert!(
            good.verdict.as_ref().is_some_and(|v| v.pass),
            "{name}: {:#?}",
            good.verdict
        );
        // The loopback bus is lossless: what one end sent, the other received, in sequence.
        let can = good.can.as_ref().expect("bridge report");
        let ctrl = good.controller.as_ref().expect("controller report");
        assert_eq!(can.frames.tx_frames, ctrl.frames.rx_frames, "{name}");
        assert_eq!(ctrl.frames.tx_frames, can.frames.rx_frames, "{name}");
        assert_eq!(
            (can.frames.bad.total(), can.frames.counter_jumps),
            (0, 0),
            "{name}"
        );
        assert_eq!(ctrl.frames.counter_jumps, 0, "{name}");
        assert_eq!(can.feedback_samples_dropped, 0, "{name}");
        assert!(
            !ctrl.drops.is_empty(),
            "{name}: the controller counted no drop"
        );
        // About 4 feedback frames per millisecond.
        let per_ms = can.frames.tx_frames as f64 / (scenario.duration_s * 1e3);
        assert!((3.0..4.5).contains(&per_ms), "{name}: {per_ms} frames/ms");

        let logged = touchdown::log::read::read_raw_topics(&log, &["/can/rx", "/can/tx"])
            .expect("read the log");
        assert_eq!(
            logged["/can/rx"].len() as u64,
            can.frames.rx_frames,
            "{name}: /can/rx"
        );
        assert_eq!(
            logged["/can/tx"].len() as u64,
            can.frames.tx_frames,
            "{name}: /can/tx"
        );

        let (_, none) = run_with(path, Fault::NoShutdown, &log);
        assert_eq!(
            failed(&none),
            BTreeSet::from(["shutdown_within_ms", "shutdown_reason", "drop_detected"]),
            "{name}: no-shutdown"
        );

        let (_, late) = run_with(path, Fault::LateShutdown { delay_ms: 20.0 }, &log);
        assert_eq!(
            failed(&late),
            BTreeSet::from(["shutdown_within_ms"]),
            "{name}: late-shutdown"
        );

        let (_, mute) = run_with(path, Fault::StoppedHeartbeat { after_s: 0.1 }, &log);
        let f = failed(&mute);
        assert!(
            f.contains("max_heartbeat_gap_ms")
                && f.is_subset(&BTreeSet::from([
                    "max_heartbeat_gap_ms",
                    "heartbeat_timeouts"
                ])),
            "{name}: stopped-heartbeat: {f:?}"
        );
    }
}
