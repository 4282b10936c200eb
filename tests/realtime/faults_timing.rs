//! Timing faults (issue 10): the `slow_step` test hook makes every 50th step of a 1 kHz real-time
//! run sleep 5 ms (five periods), under each overrun policy; the abort policy's run has the
//! reference controller on the in-process bus, to see the fault (the others run without it: on
//! a shared machine whose host stalls the CPU for milliseconds, its 20 ms feedback watchdog
//! shuts the run down for a fault now and then, which is not what they test). The tests assert counts, never wall-clock speed (timing on a shared
//! machine is noisy: every bound is an "at least", except the abort policy's exact count).
//!
//! `cargo test --release --test faults_timing -- --nocapture` prints the counts.

use crate::common;

use std::path::Path;

use serde_json::Value;

const RATE_HZ: f64 = 1000.0;
const DURATION_S: f64 = 0.5;
const EVERY_STEPS: u64 = 50;
const SLEEP_MS: f64 = 5.0;
/// Steps of the run, and slow steps among them (steps 49, 99, ..., 499).
const STEPS: u64 = 500;
const SLOW_STEPS: u64 = STEPS / EVERY_STEPS;

/// A real-time run at 1 kHz with the slow-step hook and `overrun` as `[rt.overrun]`, with the
/// in-process reference controller or without.
fn emulate(overrun: &str, controller: bool) -> common::EmulateRun {
    common::emulate_paper_with(
        // The runs overrun on purpose: a budget that lets them (what the budget does is
        // tested below).
        &format!(
            "[rt.overrun]\n{overrun}\n\n[rt.budget]\nmax_overrun_fraction = 1.0\n\n\
             [test_hooks.slow_step]\nevery_steps = {EVERY_STEPS}\nsleep_ms = {SLEEP_MS}\n"
        ),
        &[
            "--rate-hz",
            &RATE_HZ.to_string(),
            "--duration-s",
            &DURATION_S.to_string(),
            "--controller",
            if controller { "reference" } else { "none" },
        ],
    )
}

fn count(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// The log opens with the Python `mcap` reader, has its summary, one timing record per step
/// run, and its last state sample at `sim_time_s`.
fn assert_log_complete(log: &Path, steps: u64, sim_time_s: f64) -> Value {
    let check = common::check_mcap(log);
    assert_eq!(check["bad_json"], 0, "{check}");
    assert_eq!(check["counts"]["/rt/timing"], steps, "{check}");
    let metadata = check["metadata"].as_array().expect("metadata");
    assert!(metadata.iter().any(|m| m == "touchdown.summary"), "{check}");
    let rotor = touchdown::log::read::read_topics(log, &["/rotor/state", "/events"])
        .expect("the crate's reader opens the log");
    let last = rotor["/rotor/state"].last().expect("state samples");
    let t = last.value["time_s"].as_f64().expect("time");
    assert!(
        (t - sim_time_s).abs() < 1e-9,
        "last state at {t} s, run ended at {sim_time_s} s"
    );
    check
}

/// Catch-up: every step is taken (model time stays tied to the wall clock: no tick dropped),
/// each slow step overruns, and the overruns are counted and reported.
#[test]
fn catch_up_takes_every_step_and_counts_the_overruns() {
    let _one = common::serial();
    let run = emulate("kind = \"catch_up\"", false);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let t = &run.report["timing"];
    let overruns = count(&t["overruns"]);
    println!(
        "catch_up: steps {}, overruns {overruns}, skipped {}",
        t["steps"], t["skipped_ticks"]
    );
    assert_eq!(count(&t["steps"]), STEPS, "{t}");
    assert_eq!(count(&t["skipped_ticks"]), 0, "{t}");
    assert!(overruns >= SLOW_STEPS, "{t}");
    assert!((run.report["sim_time_s"].as_f64().expect("sim") - DURATION_S).abs() < 1e-9);
    assert!(
        t["wall_s"].as_f64().expect("wall") >= DURATION_S * 0.99,
        "{t}"
    );
    assert_log_complete(&run.log, STEPS, DURATION_S);
}

/// Skip: each slow step drops the ticks it covered (at least 5 of 1 ms for a 5 ms sleep), so
/// the run's steps are fewer than the ticks it spanned by the skipped count it reports.
#[test]
fn skip_drops_the_missed_ticks_and_reports_them() {
    let _one = common::serial();
    let run = emulate("kind = \"skip\"", false);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let t = &run.report["timing"];
    let skipped = count(&t["skipped_ticks"]);
    println!(
        "skip: steps {}, overruns {}, skipped {skipped}",
        t["steps"], t["overruns"]
    );
    assert_eq!(count(&t["steps"]), STEPS, "{t}");
    assert!(count(&t["overruns"]) >= SLOW_STEPS, "{t}");
    let per_slow = (SLEEP_MS * 1e-3 * RATE_HZ) as u64;
    assert!(skipped >= SLOW_STEPS * per_slow, "{t}");
    // The ticks spanned are the steps and the skipped ticks: the wall clock ran at least that.
    let ticks = STEPS + skipped;
    assert!(
        t["wall_s"].as_f64().expect("wall") >= (ticks - 1) as f64 / RATE_HZ * 0.99,
        "{t}"
    );
    assert_log_complete(&run.log, STEPS, DURATION_S);
}

/// Abort after 3: the first slow step (index 49) overruns and so do the catch-up steps after
/// it, and the run stops at exactly 3 overruns, in the step of the third (as the log's
/// per-step count shows), with an error that says so, a finalized log ending on that step, and
/// `EMU_HEARTBEAT.State = fault` seen by the controller. A shared machine may overrun on its
/// own before the slow step (its host stealing the CPU for milliseconds): then the run stops
/// earlier, still at the third.
#[test]
fn abort_after_n_stops_at_exactly_n_overruns() {
    let _one = common::serial();
    let limit = 3;
    let run = emulate(&format!("kind = \"abort_after\"\nlimit = {limit}"), true);
    assert_ne!(run.code, 0, "the run must fail");
    let t = &run.report["timing"];
    let steps = count(&t["steps"]);
    println!(
        "abort_after {limit}: steps {steps}, overruns {}",
        t["overruns"]
    );
    assert_eq!(count(&t["overruns"]), limit, "{t}");
    // The log's records count the overruns before each step: the last step is the one that
    // reached the limit, and the steps before the first slow one that overran on their own
    // were counted too.
    let timing = touchdown::log::read::read_topics(&run.log, &["/rt/timing"]).expect("timing");
    let records = &timing["/rt/timing"];
    let before = |i: usize| count(&records[i].value["overruns"]);
    let last = records.len() - 1;
    // (`step` is the model's step count after the step.)
    assert_eq!(count(&records[last].value["step"]), steps);
    assert_eq!(before(last), limit - 1, "the abort came after the limit");
    let on_their_own = (1..records.len().min(EVERY_STEPS as usize))
        .filter(|&i| before(i) > before(i - 1))
        .count();
    // At the latest when the first slow step and the catch-up steps after it have overrun
    // `limit` times; not before it unless steps overran on their own.
    assert!(steps < EVERY_STEPS + limit, "{steps} steps");
    if on_their_own == 0 {
        assert!(steps >= EVERY_STEPS, "{steps} steps");
    } else {
        println!("{on_their_own} overruns before the first slow step, on the machine's account");
    }
    let error = run.report["error"].as_str().expect("an error");
    let expected = format!(
        "aborted at step {}: {limit} overruns reached the limit of the abort-after-{limit} policy",
        steps - 1
    );
    assert_eq!(error, expected);
    assert!(run.stderr.contains(&expected), "{}", run.stderr);
    let sim = run.report["sim_time_s"].as_f64().expect("sim");
    assert!((sim - steps as f64 / RATE_HZ).abs() < 1e-9, "{sim}");
    assert_log_complete(&run.log, steps, sim);
    let events = touchdown::log::read::read_topics(&run.log, &["/events"]).expect("events");
    let last = &events["/events"].last().expect("events").value;
    assert_eq!(last["kind"], "overrun_limit", "{last}");
    assert_eq!(last["value"].as_f64(), Some(limit as f64), "{last}");
    assert_eq!(run.report["controller"]["emulator_state"], "fault");
}

/// A check of the verdict in a report, by name.
fn verdict_check(report: &Value, name: &str) -> Value {
    report["verdict"]["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no check {name}: {report}"))
        .clone()
}

/// The checks of the controller that are timed in simulated time.
const TIMED_CHECKS: [&str; 3] = ["shutdown_within_ms", "shutdown_reason", "drop_detected"];

/// Issue 21, 3: the emulator's clock jumps 10 ms just before power-good falls (the `clock_jump`
/// hook: lateness injected through the clock trait), as a stalled machine looks to the loop.
/// The controller's timed checks were measured while the emulator lost real time, so the
/// verdict is INCONCLUSIVE with the figures, exit 3, and never a FAIL of the controller: the
/// shutdown's latency measured across the jump is about 10 ms against its 5 ms, which was
/// `verdict: FAIL` on 62c8080. The model's checks are judged as ever.
#[test]
fn a_run_that_lost_real_time_where_the_controller_was_measured_is_inconclusive() {
    let _one = common::serial();
    let run = common::emulate_paper_with(
        "[test_hooks.clock_jump]\nat_s = 0.2075\njump_ms = 10.0\n",
        &["--controller", "reference"],
    );
    println!("lost real time: {}", run.report["real_time"]);
    assert_eq!(run.code, 3, "{}", run.stderr);
    assert!(run.stderr.contains("inconclusive"), "{}", run.stderr);
    assert_eq!(run.report["verdict"]["status"], "INCONCLUSIVE");
    for name in TIMED_CHECKS {
        let c = verdict_check(&run.report, name);
        assert!(
            c["untrusted"]
                .as_str()
                .is_some_and(|u| u.contains("lost real time")),
            "{c}"
        );
    }
    for name in ["max_contact_force_n", "max_ball_temp_rise_c"] {
        let c = verdict_check(&run.report, name);
        assert!(c["untrusted"].is_null() && c["pass"] == true, "{c}");
    }
    // The jump lies in a span; a stall of the VM's own just before it merges into that span,
    // so the span may start earlier than the jump.
    let spans = run.report["real_time"]["spans"].as_array().expect("spans");
    assert!(
        spans.iter().any(|s| {
            let from = s["from_s"].as_f64().expect("from");
            let to = s["to_s"].as_f64().expect("to");
            from < 0.2080 && to >= 0.2075 && s["max_lateness_us"].as_f64() >= Some(9_900.0)
        }),
        "{spans:?}"
    );
}

/// Issue 21, 3: the same jump where no controller check is measured (at 0.6 s, after the
/// shutdown) is recorded as lost real time and costs the verdict nothing: a run that kept real
/// time around its power loss passes. A shared VM can stall there on its own, so a run that
/// lost real time around the power loss is tried again, at most 4 times.
#[test]
fn lost_real_time_away_from_the_controllers_checks_still_passes() {
    let _one = common::serial();
    let mut run = None;
    for _ in 0..4 {
        // The budget of a 5 ms deadline met in under 1 ms (as in bus_scenarios), so that a
        // shared VM's own stalls rarely reach the power loss.
        let r = common::emulate_paper_with(
            "[rt.budget]\nmax_lateness_ms = 4.0\nmax_overrun_fraction = 1.0\n\n\
             [test_hooks.clock_jump]\nat_s = 0.6\njump_ms = 10.0\n",
            &["--controller", "reference"],
        );
        let trusted = TIMED_CHECKS
            .iter()
            .all(|n| verdict_check(&r.report, n)["untrusted"].is_null());
        run = Some(r);
        if trusted {
            break;
        }
    }
    let run = run.expect("a run");
    println!("lost real time: {}", run.report["real_time"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(
        run.report["verdict"]["status"], "PASS",
        "{}",
        run.report["verdict"]
    );
    let spans = run.report["real_time"]["spans"].as_array().expect("spans");
    assert!(
        spans.iter().any(|s| {
            let from = s["from_s"].as_f64().expect("from");
            let to = s["to_s"].as_f64().expect("to");
            from < 0.6005 && to >= 0.6 && s["max_lateness_us"].as_f64() >= Some(9_900.0)
        }),
        "{spans:?}"
    );
}
