//! Scenarios: parsing with key paths in the errors, the verdict against expectations, and the
//! JUnit XML read back by an independent XML parser (Python's `xml.etree`).

use crate::common;

use std::process::Command;

use touchdown::can::ShutdownReason;
use touchdown::config::Source;
use touchdown::emulator::DropReport;
use touchdown::emulator::verdict::Verdict;
use touchdown::scenario::Scenario;

fn parse(text: &str) -> Result<Scenario, String> {
    Scenario::from_toml_str(text, Source::BuiltIn).map_err(|e| e.to_string())
}

#[test]
fn bad_scenarios_name_the_key() {
    let cases = [
        (
            "name = \"x\"\nduration_s = 1.0\n[expect]\nmax_force_n = 3.0\n",
            "max_force_n",
        ),
        (
            "name = \"x\"\nduration_s = 1.0\n[[events]]\nat_s = 0.5\nkind = \"spin_to\"\n",
            "events[0].speed_rpm",
        ),
        (
            "name = \"x\"\nduration_s = 1.0\n[[events]]\nat_s = 2.0\nkind = \"power_loss\"\n",
            "events[0].at_s",
        ),
        (
            "name = \"x\"\nduration_s = 1.0\n[[events]]\nat_s = 0.5\nkind = \"meteor\"\n",
            "events[0].kind",
        ),
        (
            "name = \"x\"\nduration_s = 1.0\n[expect]\nshutdown_within_ms = -1.0\n",
            "expect.shutdown_within_ms",
        ),
    ];
    for (text, key) in cases {
        let e = parse(text).expect_err(text);
        assert!(e.contains(key), "{e} should name {key}");
    }
    let s = parse(
        "name = \"x\"\nduration_s = 1.0\n[[events]]\nat_s = 0.7\nkind = \"power_restore\"\n[[events]]\nat_s = 0.2\nkind = \"power_loss\"\n",
    )
    .expect("valid");
    assert_eq!(s.power_loss_s(), Some(0.2), "events run in time order");
}

fn report() -> DropReport {
    DropReport {
        power_loss_s: Some(0.2),
        touchdown_time_s: Some(0.2193),
        max_contact_force_n: 37_000.0,
        max_penetration_um: 190.0,
        backward_whirl: true,
        whirl_ratio: -0.25,
        max_ball_temp_rise_c: 13.0,
        final_spin_speed_rpm: 19_700.0,
        power_good_lost_s: Some(0.2082),
        drop_start_s: Some(0.2),
        can_silence_s: None,
        shutdown_s: Some(0.2112),
        shutdown_reason: Some(ShutdownReason::PowerLoss),
        shutdown_latency_ms: Some(3.0),
        controller_heartbeat_max_gap_ms: Some(101.0),
        controller_heartbeat_timeouts: 0,
        controller_rx_timeouts: 0,
        drops: Vec::new(),
    }
}

const EXPECTING: &str = "name = \"a <drop> & 'whirl'\"\nduration_s = 1.0\n[expect]\nshutdown_within_ms = 5.0\ndrop_detected = true\nbackward_whirl = false\nmax_contact_force_n = 40000.0\nmax_ball_temp_rise_c = 20.0\n";

#[test]
fn the_verdict_holds_each_expectation_at_its_limit() {
    let scenario = parse(EXPECTING).expect("valid");
    let v = Verdict::evaluate(&scenario, &report(), scenario.duration_s, true);
    let by_name = |n: &str| v.checks.iter().find(|c| c.name == n).expect(n).pass;
    assert!(by_name("shutdown_within_ms"));
    assert!(by_name("drop_detected"));
    assert!(!by_name("backward_whirl"), "it whirls, and must not");
    assert!(by_name("max_contact_force_n"));
    assert!(by_name("max_ball_temp_rise_c"));
    assert!(!v.pass);

    let mut late = report();
    late.shutdown_s = Some(0.2082 + 5.001e-3);
    late.backward_whirl = false;
    let v = Verdict::evaluate(&scenario, &late, scenario.duration_s, true);
    assert_eq!(
        v.checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name)
            .collect::<Vec<_>>(),
        ["shutdown_within_ms"]
    );
    let mut none = report();
    none.shutdown_latency_ms = None;
    none.shutdown_s = None;
    none.shutdown_reason = None;
    none.backward_whirl = false;
    let v = Verdict::evaluate(&scenario, &none, scenario.duration_s, true);
    let failed: Vec<_> = v
        .checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect();
    assert_eq!(failed, ["shutdown_within_ms", "drop_detected"]);
    let mut hot = report();
    hot.backward_whirl = false;
    hot.max_contact_force_n = 40_000.5;
    hot.max_ball_temp_rise_c = 20.0;
    let v = Verdict::evaluate(&scenario, &hot, scenario.duration_s, true);
    let failed: Vec<_> = v
        .checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect();
    assert_eq!(
        failed,
        ["max_contact_force_n"],
        "20.0 °C is within a 20 °C limit"
    );
}

#[test]
fn latency_counts_from_the_named_trigger_and_the_link_checks_hold() {
    let scenario = parse(
        "name = \"t\"\nduration_s = 1.0\n[expect]\nshutdown_within_ms = 5.0\nshutdown_after = \"touchdown\"\nshutdown_reason = \"fault\"\nmax_heartbeat_gap_ms = 100.0\nheartbeat_timeouts = 1\nrx_timeouts = 2\n",
    )
    .expect("valid");
    let mut r = report();
    // Touchdown at 0.2193 s; a shutdown 4 ms later for a fault.
    r.shutdown_s = Some(0.2233);
    r.shutdown_reason = Some(ShutdownReason::Fault);
    r.controller_heartbeat_timeouts = 1;
    r.controller_rx_timeouts = 2;
    r.controller_heartbeat_max_gap_ms = Some(100.0);
    let v = Verdict::evaluate(&scenario, &r, scenario.duration_s, true);
    assert!(v.pass, "{v:#?}");
    // A shutdown before the trigger does not count as one after it.
    r.shutdown_s = Some(0.21);
    r.controller_heartbeat_max_gap_ms = Some(100.5);
    r.shutdown_reason = Some(ShutdownReason::PowerLoss);
    r.controller_heartbeat_timeouts = 0;
    r.controller_rx_timeouts = 1;
    let v = Verdict::evaluate(&scenario, &r, scenario.duration_s, true);
    let failed: Vec<_> = v
        .checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect();
    assert_eq!(
        failed,
        [
            "shutdown_within_ms",
            "shutdown_reason",
            "max_heartbeat_gap_ms",
            "heartbeat_timeouts",
            "rx_timeouts"
        ]
    );
    assert!(
        v.checks[0].actual.contains("before touchdown"),
        "{}",
        v.checks[0].actual
    );
}

#[test]
fn without_a_controller_its_expectations_are_skipped_not_failed() {
    let scenario = parse(EXPECTING).expect("valid");
    let mut r = report();
    r.shutdown_s = None;
    r.backward_whirl = false;
    let v = Verdict::evaluate(&scenario, &r, scenario.duration_s, false);
    assert_eq!(v.skipped, ["shutdown_within_ms", "drop_detected"]);
    let held: Vec<_> = v.checks.iter().map(|c| c.name).collect();
    assert_eq!(
        held,
        [
            "backward_whirl",
            "max_contact_force_n",
            "max_ball_temp_rise_c"
        ]
    );
    assert!(v.pass);
    assert!(v.junit_xml().contains("skipped=\"2\""));
}

#[test]
fn injected_faults_need_their_durations_and_amplitudes() {
    let base = "name = \"x\"\nduration_s = 1.0\n[[events]]\nat_s = 0.1\n";
    for (event, key) in [
        ("kind = \"can_silence\"\n", "events[0].duration_s"),
        (
            "kind = \"sensor_noise\"\nduration_s = 0.1\n",
            "events[0].amplitude_um",
        ),
        (
            "kind = \"power_loss\"\nduration_s = 0.1\n",
            "events[0].duration_s",
        ),
        (
            "kind = \"sensor_stuck\"\nduration_s = 0.1\namplitude_um = 3.0\n",
            "events[0].amplitude_um",
        ),
        (
            "kind = \"heartbeat_loss\"\nduration_s = -1.0\n",
            "events[0].duration_s",
        ),
    ] {
        let e = parse(&format!("{base}{event}")).expect_err(event);
        assert!(e.contains(key), "{e} should name {key}");
    }
    let e = parse("name = \"x\"\nduration_s = 1.0\n[expect]\nshutdown_reason = \"panic\"\n")
        .expect_err("bad reason");
    assert!(
        e.contains("expect.shutdown_reason") && e.contains("power_loss"),
        "{e}"
    );
    parse(&format!(
        "{base}kind = \"sensor_noise\"\nduration_s = 0.1\namplitude_um = 5.0\n"
    ))
    .expect("valid noise");
}

#[test]
fn junit_xml_parses_and_counts_the_failures() {
    let scenario = parse(EXPECTING).expect("valid");
    let xml = Verdict::evaluate(&scenario, &report(), scenario.duration_s, true).junit_xml();
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("verdict.xml");
    std::fs::write(&path, &xml).expect("write");
    let script = "import sys, xml.etree.ElementTree as E\nr = E.parse(sys.argv[1]).getroot()\ns = r.find('testsuite')\nprint(s.get('name'), s.get('tests'), s.get('failures'), len(s.findall('testcase')), len(s.findall('testcase/failure')), s.find('testcase/failure') is not None and s.findall('testcase')[2].find('failure') is not None)";
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(&path)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "a <drop> & 'whirl' 5 1 5 1 True",
        "{xml}"
    );
}

/// A controller that never requests a shutdown fails a scenario that expects one, for that
/// reason: exit 1, and the JUnit file says why. Without a controller (virtual time) the same
/// expectation is skipped, said so, and the run passes on the rest.
#[test]
fn emulate_exits_nonzero_when_a_scenario_fails() {
    let failing = common::write_temp(
        "no-shutdown.toml",
        "name = \"no shutdown\"\nduration_s = 0.35\n[[events]]\nat_s = 0.1\nkind = \"power_loss\"\n[expect]\nshutdown_within_ms = 5.0\nmax_contact_force_n = 1.0e6\n",
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let junit = dir.path().join("v.xml");
    let log = dir.path().join("run.mcap");
    // A controller that never sends a shutdown fails whatever the timing; a real-time budget
    // this loose keeps a stalled VM (38.7 % overruns, 10 ms late, seen in CI) from making the
    // run INCONCLUSIVE instead.
    let machine = dir.path().join("machine.toml");
    std::fs::write(
        &machine,
        format!(
            "{}\n[rt.budget]\nmax_lateness_ms = 1000.0\nmax_overrun_fraction = 1.0\n",
            touchdown::config::PAPER_TOML
        ),
    )
    .expect("machine file");
    let no_shutdown = || {
        common::run(&[
            "emulate",
            "--config",
            machine.to_str().expect("utf-8"),
            "--fault",
            "no-shutdown",
            "--no-publish",
            "--scenario",
            failing.path_str(),
            "--junit",
            junit.to_str().expect("utf-8"),
            "--out",
            log.to_str().expect("utf-8"),
        ])
    };
    let out = no_shutdown();
    assert_eq!(out.code, 1, "{}{}", out.stdout, out.stderr);
    assert!(
        out.stderr.contains("shutdown_within_ms") && out.stderr.contains("no shutdown request"),
        "{}",
        out.stderr
    );
    let xml = std::fs::read_to_string(&junit).expect("junit written");
    assert!(xml.contains("failures=\"1\""), "{xml}");
    let out = common::run(&[
        "emulate",
        "--virtual-time",
        "--no-publish",
        "--scenario",
        failing.path_str(),
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    assert!(out.stdout.contains("verdict: PASS"), "{}", out.stdout);
    assert!(
        out.stdout
            .contains("skipped (no controller in this run): shutdown_within_ms"),
        "{}",
        out.stdout
    );
}

/// Issue 22, 2: a run cut short before its scenario's power loss (`--duration-s 0.1`, power lost
/// at 0.2 s) exercised none of the drop's checks: its verdict is INCONCLUSIVE, exit 3, each
/// check marked not exercised, the JUnit file counting them as errors — it was PASS and exit 0.
/// The whole default run still passes with every check exercised.
#[test]
fn a_run_that_ends_before_its_power_loss_is_inconclusive_not_a_pass() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("short.mcap");
    let junit = dir.path().join("short.xml");
    let path = |p: &std::path::Path| p.to_str().expect("utf-8").to_string();
    let args = |duration: &str| {
        vec![
            "emulate".to_string(),
            "--virtual-time".into(),
            "--no-publish".into(),
            "--json".into(),
            "--duration-s".into(),
            duration.into(),
            "--out".into(),
            path(&log),
            "--junit".into(),
            path(&junit),
        ]
    };
    let short: Vec<String> = args("0.1");
    let out = common::run(&short.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(
        out.stderr.contains("inconclusive") && out.stderr.contains("power_loss at 0.200 s"),
        "{}",
        out.stderr
    );
    let r: serde_json::Value = serde_json::from_str(out.stdout.trim()).expect("JSON report");
    let v = &r["verdict"];
    assert_eq!(v["status"], "INCONCLUSIVE", "{v}");
    assert_eq!(v["pass"], false, "{v}");
    let checks = v["checks"].as_array().expect("checks");
    assert!(!checks.is_empty(), "{v}");
    for c in checks {
        assert_eq!(c["exercised"], false, "{c}");
        assert_eq!(c["pass"], false, "{c}");
    }
    let xml = std::fs::read_to_string(&junit).expect("JUnit");
    assert!(
        xml.contains(&format!("errors=\"{}\"", checks.len() + 1)) && xml.contains("failures=\"0\""),
        "{xml}"
    );

    let whole: Vec<String> = args("1");
    let out = common::run(&whole.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.code, 0, "{}", out.stderr);
    let r: serde_json::Value = serde_json::from_str(out.stdout.trim()).expect("JSON report");
    assert_eq!(r["verdict"]["status"], "PASS", "{r}");
    for c in r["verdict"]["checks"].as_array().expect("checks") {
        assert_eq!(c["exercised"], true, "{c}");
    }
}

/// Issue 21, 3, in virtual time (deterministic): a clock that jumps 10 ms at 0.3 s makes the
/// steps from there wake late, from exactly 10 ms down to 0, and catch up. The run records one
/// stretch of lost real time there, its 80 steps over the 2 ms bound and the 99 overruns of the
/// catch-up (each of its steps but the last ends after the next deadline); within the budget (25 % of the steps) the verdict still passes, past a budget of
/// 0.5 % it is INCONCLUSIVE with the figures, exit 3.
#[test]
fn lost_real_time_is_recorded_and_past_its_budget_the_run_is_inconclusive() {
    let jump = "[test_hooks.clock_jump]\nat_s = 0.3\njump_ms = 10.0\n";
    let run = common::emulate_paper_with(jump, &["--virtual-time"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lost = &run.report["real_time"];
    let spans = lost["spans"].as_array().expect("spans");
    assert_eq!(spans.len(), 1, "{lost}");
    assert!(
        (spans[0]["from_s"].as_f64().expect("from") - 0.3001).abs() < 1e-9,
        "{lost}"
    );
    assert_eq!(spans[0]["max_lateness_us"], 10_000.0, "{lost}");
    assert_eq!(spans[0]["steps"], 80, "{lost}");
    assert_eq!(lost["overruns"], 99, "{lost}");
    let steps = lost["steps"].as_u64().expect("steps");
    assert!(
        (9000..=9001).contains(&steps),
        "the steps after 0.1 s: {lost}"
    );
    assert_eq!(run.report["verdict"]["status"], "PASS");

    let strict = format!("[rt.budget]\nmax_overrun_fraction = 0.005\n\n{jump}");
    let run = common::emulate_paper_with(&strict, &["--virtual-time"]);
    assert_eq!(run.code, 3, "{}", run.stderr);
    let v = &run.report["verdict"];
    assert_eq!(v["status"], "INCONCLUSIVE", "{v}");
    let why = v["inconclusive"][0].as_str().expect("a reason");
    assert!(
        why.contains(&format!("lost real time: 99 of {steps} steps"))
            && why.contains("the budget is 0.5 %"),
        "{why}"
    );
    assert!(run.stderr.contains("lost real time"), "{}", run.stderr);
}
