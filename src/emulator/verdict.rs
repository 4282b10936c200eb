//! A scenario's verdict: the emulator's [`DropReport`] held to the scenario's expectations,
//! check by check, as JSON or JUnit XML.

use serde::Serialize;

use super::DropReport;
use crate::scenario::{Scenario, Trigger};

/// One expectation held to the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Which expectation (its key).
    pub name: &'static str,
    /// What was expected.
    pub expected: String,
    /// What happened.
    pub actual: String,
    /// Whether it holds.
    pub pass: bool,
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
    /// All hold (true when there are none).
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
    /// Holds `report` to the scenario's expectations; without a controller (`with_controller`
    /// false: no CAN bus) those about the controller are skipped, not failed.
    pub fn evaluate(scenario: &Scenario, report: &DropReport, with_controller: bool) -> Self {
        let mut v = Self::hold(scenario, report);
        if !with_controller {
            v.skipped = v
                .checks
                .iter()
                .map(|c| c.name)
                .filter(|n| CONTROLLER_CHECKS.contains(n))
                .collect();
            v.checks.retain(|c| !CONTROLLER_CHECKS.contains(&c.name));
            v.pass = v.checks.iter().all(|c| c.pass);
        }
        v
    }

    fn hold(scenario: &Scenario, report: &DropReport) -> Self {
        let e = &scenario.expect;
        let ms = |v: Option<f64>| v.map_or_else(|| "none".to_string(), |v| format!("{v:.3} ms"));
        let mut checks = Vec::new();
        if let Some(limit) = e.shutdown_within_ms {
            let trigger_s = match e.shutdown_after {
                Trigger::PowerGoodLost => report.power_good_lost_s,
                Trigger::Touchdown => report.touchdown_time_s,
                Trigger::CanSilence => report.can_silence_s,
            };
            let latency = match (trigger_s, report.shutdown_s) {
                (Some(t), Some(at)) if at >= t => Some((at - t) * 1e3),
                _ => None,
            };
            let trigger = e.shutdown_after.describe();
            checks.push(Check {
                name: "shutdown_within_ms",
                expected: format!("a shutdown request within {limit} ms of {trigger}"),
                actual: match (trigger_s, report.shutdown_s, latency) {
                    (None, _, _) => format!("no {trigger}"),
                    (Some(_), None, _) => format!("no shutdown request after {trigger}"),
                    (Some(_), Some(at), None) => {
                        format!("the shutdown request came before {trigger}, at {at:.4} s")
                    }
                    (Some(_), Some(_), l) => format!("shutdown requested after {}", ms(l)),
                },
                pass: latency.is_some_and(|l| l <= limit),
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
            });
        }
        if let Some(want) = e.heartbeat_timeouts {
            checks.push(Check {
                name: "heartbeat_timeouts",
                expected: format!("{want} controller heartbeat timeout(s) seen by the emulator"),
                actual: format!("{}", report.controller_heartbeat_timeouts),
                pass: report.controller_heartbeat_timeouts == want,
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
            });
        }
        if let Some(limit) = e.max_contact_force_n {
            checks.push(Check {
                name: "max_contact_force_n",
                expected: format!("peak contact force at most {limit} N"),
                actual: format!("{:.0} N", report.max_contact_force_n),
                pass: report.max_contact_force_n <= limit,
            });
        }
        if let Some(limit) = e.max_ball_temp_rise_c {
            checks.push(Check {
                name: "max_ball_temp_rise_c",
                expected: format!("ball temperature rise at most {limit} °C"),
                actual: format!("{:.2} °C", report.max_ball_temp_rise_c),
                pass: report.max_ball_temp_rise_c <= limit,
            });
        }
        Self {
            scenario: scenario.name.clone(),
            pass: checks.iter().all(|c| c.pass),
            checks,
            skipped: Vec::new(),
        }
    }

    /// The verdict as JUnit XML: one test suite, one test case per expectation, a `<failure>`
    /// with the expected and actual values for each that fails.
    pub fn junit_xml(&self) -> String {
        let failures = self.checks.iter().filter(|c| !c.pass).count();
        let tests = self.checks.len() + self.skipped.len();
        let skipped = self.skipped.len();
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        x += &format!(
            "<testsuites tests=\"{tests}\" failures=\"{failures}\">\n  <testsuite name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" skipped=\"{skipped}\">\n",
            xml_escape(&self.scenario),
        );
        for c in &self.checks {
            x += &format!(
                "    <testcase classname=\"touchdown.scenario\" name=\"{}\">",
                xml_escape(c.name)
            );
            if c.pass {
                x += "</testcase>\n";
            } else {
                x += &format!(
                    "\n      <failure message=\"{}\">expected {}; got {}</failure>\n    </testcase>\n",
                    xml_escape(&c.actual),
                    xml_escape(&c.expected),
                    xml_escape(&c.actual)
                );
            }
        }
        for name in &self.skipped {
            x += &format!(
                "    <testcase classname=\"touchdown.scenario\" name=\"{}\"><skipped message=\"no controller in the run\"/></testcase>\n",
                xml_escape(name)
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
