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
    /// PASS, FAIL or INCONCLUSIVE.
    pub status: Status,
    /// Why the run does not show that the checks hold, when it does not.
    pub inconclusive: Vec<String>,
    /// The status is PASS.
    pub pass: bool,
}

/// The expectations that are about the controller.
const CONTROLLER_CHECKS: [&str; 5] = [
    "shutdown_within_ms",
    "shutdown_reason",
    "drop_detected",
    "max_heartbeat_gap_ms",
    "heartbeat_timeouts",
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

    /// Marks the verdict INCONCLUSIVE for `reason` (a run stopped by a signal) unless an
    /// exercised check fails.
    pub fn cannot_vouch(&mut self, reason: String) {
        self.inconclusive.push(reason);
        self.settle();
    }

    /// The status from the checks and the reasons.
    fn settle(&mut self) {
        self.status = if self.checks.iter().any(|c| c.exercised && !c.pass) {
            Status::Fail
        } else if self.checks.iter().any(|c| !c.exercised) || !self.inconclusive.is_empty() {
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
            });
        }
        if let Some(want) = e.heartbeat_timeouts {
            checks.push(Check {
                name: "heartbeat_timeouts",
                expected: format!("{want} controller heartbeat timeout(s) seen by the emulator"),
                actual: format!("{}", report.controller_heartbeat_timeouts),
                pass: report.controller_heartbeat_timeouts == want,
                exercised: true,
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
            });
        }
        if let Some(limit) = e.max_contact_force_n {
            checks.push(Check {
                name: "max_contact_force_n",
                expected: format!("peak contact force at most {limit} N"),
                actual: format!("{:.0} N", report.max_contact_force_n),
                pass: report.max_contact_force_n <= limit,
                exercised: dropped,
            });
        }
        if let Some(limit) = e.max_ball_temp_rise_c {
            checks.push(Check {
                name: "max_ball_temp_rise_c",
                expected: format!("ball temperature rise at most {limit} °C"),
                actual: format!("{:.2} °C", report.max_ball_temp_rise_c),
                pass: report.max_ball_temp_rise_c <= limit,
                exercised: dropped,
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
        let failures = self
            .checks
            .iter()
            .filter(|c| c.exercised && !c.pass)
            .count();
        let run_error = self.status == Status::Inconclusive;
        let errors = self.checks.iter().filter(|c| !c.exercised).count() + usize::from(run_error);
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
            let element = match (c.exercised, c.pass) {
                (true, true) => {
                    x += "</testcase>\n";
                    continue;
                }
                (true, false) => "failure",
                (false, _) => "error",
            };
            x += &format!(
                "\n      <{element} message=\"{}\">expected {}; got {}</{element}>\n    </testcase>\n",
                xml_escape(&c.actual),
                xml_escape(&c.expected),
                xml_escape(&c.actual)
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
