//! Every scenario of configs/scenarios, end to end over the in-process CAN bus: the emulator in
//! real time, the bridge, the reference controller on the loopback bus. Each passes with the
//! behaving controller and fails, for the reason its fault stands for, with each `--fault`.
//! The frame counts of both ends agree (the loopback bus loses nothing) and the run log holds
//! every frame the bridge sent and received.

use crate::common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use touchdown::config::MachineConfig;
use touchdown::rig::controller::Fault;
use touchdown::runtime::run::{RunOptions, RunReport, run};
use touchdown::scenario::Scenario;

fn scenarios() -> Vec<PathBuf> {
    scenario_files("configs/scenarios")
}

/// The scenario files (`*.toml`) of the folder `dir` of the repository, sorted.
pub(crate) fn scenario_files(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("the scenarios' folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// A real-time run of `scenario` (the caller holds [`common::serial`], so it runs alone).
fn run_alone(config: &MachineConfig, scenario: &Scenario, options: &RunOptions) -> RunReport {
    run(config, scenario, options).expect("run")
}

/// Whether the run's verdict holds a check of the controller it cannot trust: the emulator lost
/// real time while it was measured.
fn lost_real_time(report: &RunReport) -> bool {
    report
        .verdict
        .as_ref()
        .is_some_and(|v| v.checks.iter().any(|c| c.untrusted.is_some()))
}

/// Attempts at a run that keeps real time while the controller is measured.
const ATTEMPTS: usize = 4;

/// A run of the scenario at `path` with the reference controller misbehaving as `fault`, whose
/// controller checks can be trusted: a shared VM stalls the emulator now and then, and a run
/// that lost real time where the controller was measured says so (issue 21) instead of
/// blaming the controller, so it is run again, at most [`ATTEMPTS`] times.
pub(crate) fn run_with(path: &Path, fault: Fault, log: &Path) -> (Scenario, RunReport) {
    run_on(path, fault, log, None)
}

/// [`run_with`] on `protocol` (default: the built-in one).
pub(crate) fn run_on(
    path: &Path,
    fault: Fault,
    log: &Path,
    protocol: Option<&touchdown::can::wire::Wire>,
) -> (Scenario, RunReport) {
    let mut config = MachineConfig::paper().expect("paper machine");
    // What the scenarios time is a 5 ms deadline that the reference supervisor meets in well
    // under 1 ms: lateness up to 4 ms cannot turn its result, and a shared VM's overruns alone
    // do not either; past that the run is tried again.
    config.rt.budget.max_lateness_ms = 4.0;
    config.rt.budget.max_overrun_fraction = 1.0;
    let scenario = Scenario::load_or_default(Some(path)).expect("scenario");
    let mut options = common::loopback_run_options(
        &config,
        &scenario,
        log,
        fault,
        "tests/realtime/bus_scenarios.rs",
    );
    if let Some(p) = protocol {
        options.protocol = p.clone();
    }
    let mut report = run_alone(&config, &scenario, &options);
    for attempt in 2..=ATTEMPTS {
        if !lost_real_time(&report) {
            break;
        }
        eprintln!(
            "{}: {fault:?}: lost real time ({:?}); attempt {attempt}",
            path.display(),
            report.verdict.as_ref().map(|v| &v.inconclusive)
        );
        report = run_alone(&config, &scenario, &options);
    }
    assert!(
        !lost_real_time(&report),
        "{}: {fault:?}: lost real time in {ATTEMPTS} runs: {}",
        path.display(),
        explain(&report)
    );
    (scenario, report)
}

/// What a failed assertion needs to tell a timing fault from a logic one: each failed check
/// with what happened, the controller's drops and their causes, and the loop's timing.
pub(crate) fn explain(report: &RunReport) -> String {
    let checks: Vec<String> = report
        .verdict
        .iter()
        .flat_map(|v| &v.checks)
        .filter(|c| !c.pass)
        .map(|c| format!("{}: expected {}, got {}", c.name, c.expected, c.actual))
        .collect();
    format!(
        "failed checks {checks:#?}\ncontroller drops {:#?}\ntiming {:#?}\nwarnings {:?}",
        report.controller.as_ref().map(|c| &c.drops),
        report.timing,
        report.realtime_warnings
    )
}

pub(crate) fn failed(report: &RunReport) -> BTreeSet<&'static str> {
    let v = report.verdict.as_ref().expect("a verdict");
    v.checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect()
}

#[test]
fn every_scenario_passes_with_the_reference_controller_and_fails_with_each_fault() {
    let _one = common::serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let files = scenarios();
    assert!(files.len() >= 6, "{files:?}");
    for path in &files {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("?");
        let log = dir.path().join(format!("{name}.mcap"));

        let (scenario, good) = run_with(path, Fault::None, &log);
        assert!(
            good.verdict.as_ref().is_some_and(|v| v.pass),
            "{name}: {}",
            explain(&good)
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

        // The log replays bit for bit: the same model, the logged commands at their steps.
        let v = touchdown::replay::verify::verify(&log).expect("verify");
        assert_eq!(v.divergence, None, "{name}: {v:#?}");
        assert!(v.commands > 0 && v.messages_compared > 300, "{name}: {v:?}");
        if name == "power-loss.toml" {
            altered_log_diverges_where_it_was_altered(&log, &dir.path().join("altered.mcap"));
        }

        let (_, none) = run_with(path, Fault::NoShutdown, &log);
        assert_eq!(
            failed(&none),
            BTreeSet::from(["shutdown_within_ms", "shutdown_reason", "drop_detected"]),
            "{name}: no-shutdown: {}",
            explain(&none)
        );

        let (_, late) = run_with(path, Fault::LateShutdown { delay_ms: 20.0 }, &log);
        assert_eq!(
            failed(&late),
            BTreeSet::from(["shutdown_within_ms"]),
            "{name}: late-shutdown: {}",
            explain(&late)
        );

        let (_, mute) = run_with(path, Fault::StoppedHeartbeat { after_s: 0.1 }, &log);
        let f = failed(&mute);
        assert!(
            f.contains("max_heartbeat_gap_ms")
                && f.is_subset(&BTreeSet::from([
                    "max_heartbeat_gap_ms",
                    "heartbeat_timeouts"
                ])),
            "{name}: stopped-heartbeat: {f:?}: {}",
            explain(&mute)
        );
    }
}

/// A copy of `log` with one `/rotor/state` message changed (its 501st, at 0.5 s: the first
/// journal's x) is verified: the divergence names that time, channel and field.
fn altered_log_diverges_where_it_was_altered(log: &Path, altered: &Path) {
    use std::collections::BTreeMap;
    let bytes = std::fs::read(log).expect("read log");
    let mut out = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(altered).expect("create"),
    ))
    .expect("writer");
    for record in mcap::read::LinearReader::new(&bytes).expect("reader") {
        if let mcap::records::Record::Metadata(m) = record.expect("record") {
            out.write_metadata(&m).expect("metadata");
        }
    }
    let mut channels = BTreeMap::new();
    let mut rotor = 0;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().expect("schema");
            let sid = out
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .expect("schema");
            out.add_channel(
                sid,
                &m.channel.topic,
                &m.channel.message_encoding,
                &BTreeMap::new(),
            )
            .expect("channel")
        });
        let mut data = m.data.into_owned();
        if m.channel.topic == "/rotor/state" {
            rotor += 1;
            if rotor == 501 {
                let mut v: serde_json::Value = serde_json::from_slice(&data).expect("json");
                let x = v["journals"][0]["x_um"].as_f64().expect("x");
                v["journals"][0]["x_um"] = serde_json::json!(x + 1e-6);
                data = serde_json::to_vec(&v).expect("json");
            }
        }
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &data,
        )
        .expect("write");
    }
    out.finish().expect("finish");
    drop(out);
    let v = touchdown::replay::verify::verify(altered).expect("verify altered");
    let d = v.divergence.expect("the altered message diverges");
    assert_eq!(d.channel, "/rotor/state");
    assert_eq!(d.field, "journals[0].x_um");
    assert!((d.time_s - 0.5).abs() < 1e-9, "{d:?}");
    assert_eq!(
        v.messages_compared,
        3 * 500,
        "every message before it matched"
    );
}

/// Three drop cycles in real time with the reference controller: each touchdown's inner-race
/// damage (eq. 52-58, counted off the solver thread) reaches the controller in `EMU_AB_DAMAGE`
/// to the DBC's resolution, and `EMU_AB_HEALTH.DropsToFailure` after the last one is the life
/// left, (1 − the run's damage) / that drop's damage.
#[test]
fn each_drops_damage_reaches_the_controller_and_the_life_left_follows() {
    let _one = common::serial();
    use touchdown::can::record::CanDirection;
    use touchdown::can::{Message, Protocol};
    use touchdown::log::can_frames::read_can_records;

    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("cycles.mcap");
    let config = MachineConfig::paper().expect("paper machine");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/scenarios/soak-cycle.toml");
    let scenario = Scenario::load_or_default(Some(&path))
        .expect("scenario")
        .repeated(3);
    let options = common::loopback_run_options(
        &config,
        &scenario,
        &log,
        Fault::None,
        "tests/realtime/bus_scenarios.rs",
    );
    let report = run_alone(&config, &scenario, &options);
    let fatigue = &report.fatigue;
    println!("{}", serde_json::to_string(fatigue).expect("JSON"));
    assert_eq!(fatigue.error, None);
    assert_eq!(fatigue.steps_lost, 0);
    assert_eq!(fatigue.touchdowns.len(), 3, "{fatigue:#?}");
    let sum: f64 = fatigue.touchdowns.iter().map(|t| t.damage).sum();
    assert!((fatigue.total_damage - sum).abs() <= 1e-12 * sum);
    let ctrl = report.controller.as_ref().expect("controller report");
    assert_eq!(ctrl.drops.len(), 3, "{:#?}", ctrl.drops);
    for (i, t) in fatigue.touchdowns.iter().enumerate() {
        assert!(t.relevitated && t.damage > 0.0, "{t:?}");
        assert_eq!(
            t.drops_to_failure.expect("a life"),
            1.0 / t.damage,
            "eq. 58"
        );
        let drop = &report.drop.drops[i];
        assert_eq!(drop.damage, Some(t.damage), "drop {i}");
        assert!(t.start_s >= drop.power_good_lost_s, "{t:?} {drop:?}");
        // DropDamage: 32 bits at 1e-9.
        let seen = ctrl.drops[i].damage.expect("damage on CAN");
        assert!(
            (seen - t.damage).abs() <= 1e-9,
            "drop {i}: CAN {seen}, emulator {}",
            t.damage
        );
    }
    let protocol = Protocol::embedded().expect("DBC");
    let last = fatigue.touchdowns.last().expect("touchdown");
    let after_last: Vec<u64> = read_can_records(&log)
        .expect("CAN records")
        .iter()
        .filter(|r| r.direction == CanDirection::Tx && r.sim_time_s > last.end_s + 0.01)
        .filter_map(|r| match protocol.decode(&r.frame).map(|d| d.message) {
            Ok(Message::EmuAbHealth(h)) => Some(h.drops_to_failure),
            _ => None,
        })
        .collect();
    let expected = ((1.0 - fatigue.total_damage) / last.damage)
        .floor()
        .min(65535.0) as u64;
    println!("drops to failure on CAN after the last drop: {after_last:?}, expected {expected}");
    assert!(!after_last.is_empty());
    assert!(after_last.iter().all(|&n| n == expected), "{after_last:?}");
}
