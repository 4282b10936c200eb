//! A scenario's verdict: the emulator's [`DropReport`] held to the scenario's expectations,
//! check by check, as JSON or JUnit XML.
//!
//! A check holds only what the run exercised: one whose trigger never happened (no power-good
//! falling in a run cut short before its power loss) is not exercised, and neither passes nor
//! fails. A verdict is FAIL when an exercised check fails, INCONCLUSIVE when none fails but a
//! check was not exercised or the run cannot vouch for itself (a signal stopped it), PASS
//! otherwise.

use serde::Serialize;

use super::DropReport;
use crate::rt::timing::LostTime;
use crate::scenario::{Injection, Scenario, Trigger};

/// One expectation held to the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Which expectation (its key).
    pub name: &'static str,
    /// What was expected.
    pub expected: String,
    /// What happened.
    pub actual: String,
    /// Whether it holds (false when not exercised).
    pub pass: bool,
    /// Whether the run exercised it: its trigger happened.
    pub exercised: bool,
    /// Why its result cannot be trusted, when it cannot: the emulator lost real time while it
    /// was measured. Its result stands as measured, but neither passes nor fails the run.
    pub untrusted: Option<String>,
}

/// What a verdict says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Status {
    /// Every check was exercised and holds.
    Pass,
    /// An exercised check fails.
    Fail,
    /// No check fails, but the run does not show that they hold (see `Verdict::inconclusive`).
    Inconclusive,
}

impl Status {
    /// `PASS`, `FAIL`, `INCONCLUSIVE`.
    pub fn label(self) -> &'static str {
        match self {
            Status::Pass => "PASS",
            Status::Fail => "FAIL",
            Status::Inconclusive => "INCONCLUSIVE",
        }
    }
}

/// A scenario's verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The scenario.
    pub scenario: String,
    /// Every expectation, in a fixed order.
    pub checks: Vec<Check>,
    /// Expectations of the controller not held because the run had none (no CAN bus).
    pub skipped: Vec<&'static str>,
    /// What the shutdown's latency is measured from.
    #[serde(skip)]
    shutdown_after: Trigger,
    /// The shutdown's deadline after it, when the scenario sets one.
    #[serde(skip)]
    shutdown_within_ms: Option<f64>,
    /// PASS, FAIL or INCONCLUSIVE.
    pub status: Status,
    /// Why the run does not show that the checks hold, when it does not.
    pub inconclusive: Vec<String>,
    /// The status is PASS.
    pub pass: bool,
}

/// How long before a timed check's trigger lost real time still counts against it: the
/// reference supervisor's feedback watchdog (`rig::controller::Periods`), so a stall that
/// starts the controller's reaction is inside.
const TIMED_CHECK_LEAD_S: f64 = 0.02;

/// The expectations that are about the controller.
const CONTROLLER_CHECKS: [&str; 6] = [
    "shutdown_within_ms",
    "shutdown_reason",
    "drop_detected",
    "max_heartbeat_gap_ms",
    "heartbeat_timeouts",
    "rx_timeouts",
];

impl Verdict {
    /// Holds `report` of a run that reached `end_s` to the scenario's expectations; without a
    /// controller (`with_controller` false: no CAN bus) those about the controller are skipped,
    /// not failed.
    pub fn evaluate(
        scenario: &Scenario,
        report: &DropReport,
        end_s: f64,
        with_controller: bool,
    ) -> Self {
        let mut v = Self::hold(scenario, report);
        if !with_controller {
            v.skipped = v
                .checks
                .iter()
                .map(|c| c.name)
                .filter(|n| CONTROLLER_CHECKS.contains(n))
                .collect();
            v.checks.retain(|c| !CONTROLLER_CHECKS.contains(&c.name));
        }
        if v.checks.iter().any(|c| !c.exercised) {
            let missed: Vec<String> = scenario
                .events
                .iter()
                .filter(|e| e.at_s > end_s)
                .map(|e| format!("{} at {:.3} s", e.kind.name(), e.at_s))
                .collect();
            let names: Vec<&str> = v
                .checks
                .iter()
                .filter(|c| !c.exercised)
                .map(|c| c.name)
                .collect();
            v.inconclusive.push(format!(
                "not exercised: {}: the run ended at {end_s:.3} s{}",
                names.join(", "),
                if missed.is_empty() {
                    String::new()
                } else {
                    format!(", before the scenario's {}", missed.join(", "))
                }
            ));
        }
        v.settle();
        v
    }

    /// Holds the checks of the controller that are timed in simulated time (the shutdown's
    /// latency and reason, whether the drop was seen) to the real time the run kept, `lost`: a
    /// check measured while a step woke later than the bound, from
    /// [`TIMED_CHECK_LEAD_S`] before its trigger to the shutdown (without one, to when it was
    /// due; the run's end at `end_s` at the latest), or any such check in a run whose overrun
    /// fraction exceeds `max_overrun_fraction`, is untrusted. The heartbeat checks are timed on the bridge's wall clock and the model's
    /// checks in simulated time, which lost real time does not change.
    pub fn judge_real_time(
        &mut self,
        report: &DropReport,
        lost: &LostTime,
        max_overrun_fraction: f64,
        end_s: f64,
    ) {
        let overrun = lost.overrun_fraction() > max_overrun_fraction;
        if overrun {
            self.inconclusive.push(format!(
                "the emulator lost real time: {} of {} steps after the first {:.3} s overran \
                 ({:.1} %, the budget is {:.1} %)",
                lost.overruns,
                lost.steps,
                lost.startup_allowance_s,
                100.0 * lost.overrun_fraction(),
                100.0 * max_overrun_fraction
            ));
        }
        let trigger_s = match self.shutdown_after {
            Trigger::PowerGoodLost => report.power_good_lost_s,
            Trigger::Touchdown => report.touchdown_time_s,
            Trigger::CanSilence => report.can_silence_s,
        };
        // The window ends with the shutdown, or when it was due (the run's end without a
        // deadline): lost time after that changes neither what came nor what did not.
        let due_s = self
            .shutdown_within_ms
            .map_or(f64::INFINITY, |ms| ms * 1e-3);
        let window_end_s = |from_s: f64| {
            report
                .shutdown_s
                .filter(|&s| s >= from_s)
                .unwrap_or(from_s + due_s)
                .min(end_s)
        };
        for c in &mut self.checks {
            let from_s = match c.name {
                "shutdown_within_ms" | "shutdown_reason" => trigger_s,
                "drop_detected" => report.drop_start_s,
                _ => continue,
            };
            if !c.exercised {
                continue;
            }
            if overrun {
                c.untrusted = Some(format!(
                    "the emulator lost real time: it overran on {:.1} % of its steps",
                    100.0 * lost.overrun_fraction()
                ));
                continue;
            }
            let Some(from_s) = from_s else { continue };
            if let Some(span) = lost.worst_in(from_s - TIMED_CHECK_LEAD_S, window_end_s(from_s)) {
                let why = format!(
                    "measured while the emulator lost real time: steps up to {:.2} ms late \
                     (the budget is {:.2} ms) from {:.4} s to {:.4} s",
                    span.max_lateness_us / 1e3,
                    lost.max_lateness_us / 1e3,
                    span.from_s,
                    span.to_s
                );
                self.inconclusive.push(format!("{}: {why}", c.name));
                c.untrusted = Some(why);
            }
        }
        self.settle();
    }

    /// Marks the verdict INCONCLUSIVE for `reason` (a run stopped by a signal) unless an
    /// exercised check fails.
    pub fn cannot_vouch(&mut self, reason: String) {
        self.inconclusive.push(reason);
        self.settle();
    }

    /// The status from the checks and the reasons.
    fn settle(&mut self) {
        self.status = if self
            .checks
            .iter()
            .any(|c| c.exercised && !c.pass && c.untrusted.is_none())
        {
            Status::Fail
        } else if self
            .checks
            .iter()
            .any(|c| !c.exercised || c.untrusted.is_some())
            || !self.inconclusive.is_empty()
        {
            Status::Inconclusive
        } else {
            Status::Pass
        };
        self.pass = self.status == Status::Pass;
    }

    fn hold(scenario: &Scenario, report: &DropReport) -> Self {
        let e = &scenario.expect;
        // Checks about the drop need one: if the timeline takes the rotor's support away, they
        // are exercised once it has touched down; a timeline without such an event is held over
        // the whole run.
        let drops = scenario
            .events
            .iter()
            .any(|e| matches!(e.kind, Injection::PowerLoss | Injection::AmplifierTrip));
        let dropped = !drops || report.touchdown_time_s.is_some();
        let shutdown_trigger_s = match e.shutdown_after {
            Trigger::PowerGoodLost => report.power_good_lost_s,
            Trigger::Touchdown => report.touchdown_time_s,
            Trigger::CanSilence => report.can_silence_s,
        };
        let ms = |v: Option<f64>| v.map_or_else(|| "none".to_string(), |v| format!("{v:.3} ms"));
        let mut checks = Vec::new();
        if let Some(limit) = e.shutdown_within_ms {
            let latency = match (shutdown_trigger_s, report.shutdown_s) {
                (Some(t), Some(at)) if at >= t => Some((at - t) * 1e3),
                _ => None,
            };
            let trigger = e.shutdown_after.describe();
            checks.push(Check {
                name: "shutdown_within_ms",
                expected: format!("a shutdown request within {limit} ms of {trigger}"),
                actual: match (shutdown_trigger_s, report.shutdown_s, latency) {
                    (None, _, _) => format!("no {trigger}"),
                    (Some(_), None, _) => format!("no shutdown request after {trigger}"),
                    (Some(_), Some(at), None) => {
                        format!("the shutdown request came before {trigger}, at {at:.4} s")
                    }
                    (Some(_), Some(_), l) => format!("shutdown requested after {}", ms(l)),
                },
                pass: latency.is_some_and(|l| l <= limit),
                exercised: shutdown_trigger_s.is_some(),
                untrusted: None,
            });
        }
        if let Some(want) = &e.shutdown_reason {
            let got = report.shutdown_reason.map(|r| r.dbc_name());
            checks.push(Check {
                name: "shutdown_reason",
                expected: format!("a shutdown request for {want}"),
                actual: got.map_or_else(
                    || "no shutdown request".to_string(),
                    |r| format!("a shutdown request for {r}"),
                ),
                pass: got == Some(want.as_str()),
                exercised: shutdown_trigger_s.is_some() || got.is_some(),
                untrusted: None,
            });
        }
        if let Some(want) = e.drop_detected {
            let detected = match (report.drop_start_s, report.shutdown_s) {
                (Some(start), Some(at)) => report.touchdown_time_s.is_some() && at >= start,
                _ => false,
            };
            checks.push(Check {
                name: "drop_detected",
                expected: format!("drop detected by the controller: {want}"),
                actual: format!(
                    "touchdown {}, shutdown request {}",
                    report
                        .touchdown_time_s
                        .map_or("none".to_string(), |t| format!("at {t:.4} s")),
                    report.shutdown_s.map_or("none".to_string(), |t| format!(
                        "at {t:.4} s ({})",
                        report.shutdown_reason.map_or("?", |r| r.dbc_name())
                    )),
                ),
                pass: detected == want,
                exercised: dropped,
                untrusted: None,
            });
        }
        if let Some(limit) = e.max_heartbeat_gap_ms {
            let gap = report.controller_heartbeat_max_gap_ms;
            checks.push(Check {
                name: "max_heartbeat_gap_ms",
                expected: format!("controller heartbeats at most {limit} ms apart"),
                actual: gap.map_or_else(
                    || "no controller heartbeat seen".to_string(),
                    |g| format!("longest gap {g:.1} ms"),
                ),
                pass: gap.is_some_and(|g| g <= limit),
                exercised: true,
                untrusted: None,
            });
        }
        if let Some(want) = e.heartbeat_timeouts {
            checks.push(Check {
                name: "heartbeat_timeouts",
                expected: format!("{want} controller heartbeat timeout(s) seen by the emulator"),
                actual: format!("{}", report.controller_heartbeat_timeouts),
                pass: report.controller_heartbeat_timeouts == want,
                exercised: true,
                untrusted: None,
            });
        }
        if let Some(want) = e.rx_timeouts {
            checks.push(Check {
                name: "rx_timeouts",
                expected: format!(
                    "{want} receive timeout(s) of the controller's messages seen by the emulator"
                ),
                actual: format!("{}", report.controller_rx_timeouts),
                pass: report.controller_rx_timeouts == want,
                exercised: true,
                untrusted: None,
            });
        }
        if let Some(want) = e.backward_whirl {
            checks.push(Check {
                name: "backward_whirl",
                expected: format!("backward whirl: {want}"),
                actual: format!(
                    "backward whirl: {} (whirl ratio {:.3})",
                    report.backward_whirl, report.whirl_ratio
                ),
                pass: report.backward_whirl == want,
                exercised: dropped,
                untrusted: None,
            });
        }
        if let Some(limit) = e.max_contact_force_n {
            checks.push(Check {
                name: "max_contact_force_n",
                expected: format!("peak contact force at most {limit} N"),
                actual: format!("{:.0} N", report.max_contact_force_n),
                pass: report.max_contact_force_n <= limit,
                exercised: dropped,
                untrusted: None,
            });
        }
        if let Some(limit) = e.max_ball_temp_rise_c {
            checks.push(Check {
                name: "max_ball_temp_rise_c",
                expected: format!("ball temperature rise at most {limit} °C"),
                actual: format!("{:.2} °C", report.max_ball_temp_rise_c),
                pass: report.max_ball_temp_rise_c <= limit,
                exercised: dropped,
                untrusted: None,
            });
        }
        for c in &mut checks {
            if !c.exercised {
                c.pass = false;
                c.actual = format!("not exercised ({})", c.actual);
            }
        }
        Self {
            scenario: scenario.name.clone(),
            checks,
            skipped: Vec::new(),
            shutdown_after: e.shutdown_after,
            shutdown_within_ms: e.shutdown_within_ms,
            status: Status::Pass,
            inconclusive: Vec::new(),
            pass: true,
        }
    }

    /// The verdict as JUnit XML: one test suite, one test case per expectation, a `<failure>`
    /// with the expected and actual values for each that fails, an `<error>` for each not
    /// exercised, and when the run cannot vouch for itself one more test case, `run`, with an
    /// `<error>` giving why.
    pub fn junit_xml(&self) -> String {
        let judged = |c: &Check| c.exercised && c.untrusted.is_none();
        let failures = self.checks.iter().filter(|c| judged(c) && !c.pass).count();
        let run_error = self.status == Status::Inconclusive;
        let errors = self.checks.iter().filter(|c| !judged(c)).count() + usize::from(run_error);
        let tests = self.checks.len() + self.skipped.len() + usize::from(run_error);
        let skipped = self.skipped.len();
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        x += &format!(
            "<testsuites tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\">\n  <testsuite name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\">\n",
            xml_escape(&self.scenario),
        );
        for c in &self.checks {
            x += &format!(
                "    <testcase classname=\"touchdown.scenario\" name=\"{}\">",
                xml_escape(c.name)
            );
            let element = match (judged(c), c.pass) {
                (true, true) => {
                    x += "</testcase>\n";
                    continue;
                }
                (true, false) => "failure",
                (false, _) => "error",
            };
            let untrusted = c
                .untrusted
                .as_ref()
                .map_or(String::new(), |u| format!(" (untrusted: {u})"));
            x += &format!(
                "\n      <{element} message=\"{}\">expected {}; got {}{}</{element}>\n    </testcase>\n",
                xml_escape(&c.actual),
                xml_escape(&c.expected),
                xml_escape(&c.actual),
                xml_escape(&untrusted)
            );
        }
        for name in &self.skipped {
            x += &format!(
                "    <testcase classname=\"touchdown.scenario\" name=\"{}\"><skipped message=\"no controller in the run\"/></testcase>\n",
                xml_escape(name)
            );
        }
        if run_error {
            let why = xml_escape(&self.inconclusive.join("; "));
            x += &format!(
                "    <testcase classname=\"touchdown.scenario\" name=\"run\">\n      <error message=\"INCONCLUSIVE: {why}\">{why}</error>\n    </testcase>\n"
            );
        }
        x += "  </testsuite>\n</testsuites>\n";
        x
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}
