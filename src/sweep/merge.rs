//! The merged table of a sweep, in case order: `sweep.csv` (the parameters and the scalar
//! figures of each drop) and `sweep.json` (the parameters and each whole summary). Nothing in
//! them depends on where or when a case ran.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::SweepError;
use super::result::{CaseStatus, Manifest, case_status, write_atomic};

/// Format tag of the merged JSON.
pub const MERGED_FORMAT: &str = "touchdown-sweep-merged/1";
/// The merged CSV's file name.
pub const CSV_FILE: &str = "sweep.csv";
/// The merged JSON's file name.
pub const JSON_FILE: &str = "sweep.json";

/// What a sweep directory holds, case by case.
#[derive(Debug, Clone, Default)]
pub struct Collected {
    /// How many cases the plan has.
    pub total: usize,
    /// Complete cases: index and summary, in index order.
    pub complete: Vec<(usize, Value)>,
    /// Cases that ran and failed: index and error.
    pub failed: Vec<(usize, String)>,
    /// Cases without a usable result: index and why (none: no file).
    pub missing: Vec<(usize, Option<String>)>,
}

impl Collected {
    /// Reads the state of every case of `manifest` in `dir`.
    pub fn read(dir: &Path, manifest: &Manifest) -> Self {
        let mut c = Collected {
            total: manifest.cases.len(),
            ..Collected::default()
        };
        for case in &manifest.cases {
            match case_status(dir, &manifest.sweep, manifest.keep_mcap, case) {
                CaseStatus::Complete(s) => c.complete.push((case.index, s)),
                CaseStatus::Failed(e) => c.failed.push((case.index, e)),
                CaseStatus::Missing => c.missing.push((case.index, None)),
                CaseStatus::Stale(why) => c.missing.push((case.index, Some(why))),
            }
        }
        c
    }

    /// Whether every case is complete.
    pub fn is_complete(&self) -> bool {
        self.complete.len() == self.total
    }

    /// The indices of the failed and missing cases, ascending.
    pub fn to_run(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .failed
            .iter()
            .map(|f| f.0)
            .chain(self.missing.iter().map(|m| m.0))
            .collect();
        v.sort_unstable();
        v
    }

    /// One line per failed or missing case (at most `limit`, then a count of the rest).
    pub fn problems(&self, limit: usize) -> String {
        let mut lines: Vec<(usize, String)> = self
            .failed
            .iter()
            .map(|(i, e)| (*i, format!("case {i}: failed: {e}")))
            .chain(self.missing.iter().map(|(i, why)| {
                (
                    *i,
                    match why {
                        None => format!("case {i}: missing"),
                        Some(w) => format!("case {i}: missing: {w}"),
                    },
                )
            }))
            .collect();
        lines.sort_by_key(|l| l.0);
        let mut s = String::new();
        for (_, line) in lines.iter().take(limit) {
            let _ = writeln!(s, "  {line}");
        }
        if lines.len() > limit {
            let _ = writeln!(s, "  ... and {} more", lines.len() - limit);
        }
        s
    }
}

/// A column of the merged CSV: its name and how it is read from a summary.
struct Column {
    name: &'static str,
    value: fn(&Value) -> Value,
}

fn field(name: &'static str) -> impl Fn(&Value) -> Value {
    move |s: &Value| s.get(name).cloned().unwrap_or(Value::Null)
}

/// The scalar figures of a case summary (the medians over its angles, the whirl's count and
/// fraction, the ranges), as CSV columns.
fn columns() -> Vec<Column> {
    macro_rules! plain {
        ($($name:literal),*) => {
            vec![$(Column { name: $name, value: |s| field($name)(s) }),*]
        };
    }
    macro_rules! range {
        ($($key:literal => $lo:literal, $hi:literal),*) => {
            vec![$(
                Column { name: $lo, value: |s| s.get($key).and_then(|r| r.get(0)).cloned().unwrap_or(Value::Null) },
                Column { name: $hi, value: |s| s.get($key).and_then(|r| r.get(1)).cloned().unwrap_or(Value::Null) }
            ),*]
        };
    }
    // An array of the three phases (impact, spin-up, sustained) as three columns.
    macro_rules! windows {
        ($($key:literal => $impact:literal, $spin_up:literal, $sustained:literal),*) => {
            vec![$(
                Column { name: $impact, value: |s| element(s, $key, 0) },
                Column { name: $spin_up, value: |s| element(s, $key, 1) },
                Column { name: $sustained, value: |s| element(s, $key, 2) }
            ),*]
        };
    }
    let mut c = plain!(
        "max_penetration_um",
        "max_contact_force_n",
        "max_ball_temp_rise_c",
        "backward_whirl",
        "whirl_ratio",
        "contact_fraction",
        "final_spin_speed_rpm",
        "drops_to_failure",
        "first_contact_s",
        "whirl_onset_s",
        "sim_time_s",
        "steps",
        "drops",
        "backward_whirl_drops",
        "backward_whirl_fraction",
        "max_contact_force_at_s"
    );
    c.extend(windows!(
        "window_max_contact_force_n" => "impact_max_contact_force_n",
            "spin_up_max_contact_force_n", "sustained_max_contact_force_n",
        "window_damage_share" => "impact_damage_share", "spin_up_damage_share",
            "sustained_damage_share"
    ));
    c.extend(range!(
        "max_penetration_um_range" => "max_penetration_um_min", "max_penetration_um_max",
        "max_contact_force_n_range" => "max_contact_force_n_min", "max_contact_force_n_max",
        "max_ball_temp_rise_c_range" => "max_ball_temp_rise_c_min", "max_ball_temp_rise_c_max",
        "whirl_ratio_range" => "whirl_ratio_min", "whirl_ratio_max",
        "drops_to_failure_range" => "drops_to_failure_min", "drops_to_failure_max"
    ));
    c
}

/// Element `k` of the array `key` of a case summary (the windows: impact, spin-up, sustained).
fn element(s: &Value, key: &str, k: usize) -> Value {
    s.get(key)
        .and_then(|w| w.get(k))
        .cloned()
        .unwrap_or(Value::Null)
}

fn csv_cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) if s.contains([',', '"', '\n']) => {
            format!("\"{}\"", s.replace('"', "\"\""))
        }
        Value::String(s) => s.clone(),
        other => {
            let s = other.to_string();
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s
            }
        }
    }
}

/// The merged CSV: a header, then one row per complete case in index order: `index`, each
/// swept parameter, and the drop's scalar figures (numbers in their shortest exact form).
pub fn merged_csv(manifest: &Manifest, collected: &Collected) -> String {
    let columns = columns();
    let mut s = String::from("index");
    for a in &manifest.axes {
        s.push(',');
        s.push_str(&csv_cell(&Value::String(a.path.clone())));
    }
    for c in &columns {
        s.push(',');
        s.push_str(c.name);
    }
    s.push('\n');
    for (index, summary) in &collected.complete {
        let _ = write!(s, "{index}");
        if let Some(case) = manifest.cases.get(*index) {
            for (_, v) in &case.parameters {
                s.push(',');
                s.push_str(&csv_cell(v));
            }
        }
        for c in &columns {
            s.push(',');
            s.push_str(&csv_cell(&(c.value)(summary)));
        }
        s.push('\n');
    }
    s
}

/// The merged JSON: the sweep, its parameters and one entry per complete case in index order,
/// each with its parameters and whole summary.
pub fn merged_json(manifest: &Manifest, collected: &Collected) -> String {
    let cases: Vec<Value> = collected
        .complete
        .iter()
        .map(|(index, summary)| {
            let parameters: serde_json::Map<String, Value> = manifest
                .cases
                .get(*index)
                .map(|c| c.parameters.iter().cloned().collect())
                .unwrap_or_default();
            serde_json::json!({
                "index": index,
                "parameters": parameters,
                "summary": summary,
            })
        })
        .collect();
    let merged = serde_json::json!({
        "format": MERGED_FORMAT,
        "sweep": manifest.sweep,
        "model": manifest.model,
        "parameters": manifest.axes.iter().map(|a| a.path.clone()).collect::<Vec<_>>(),
        "cases_total": collected.total,
        "cases_complete": collected.complete.len(),
        "cases": cases,
    });
    let mut text = serde_json::to_string_pretty(&merged).unwrap_or_default();
    text.push('\n');
    text
}

/// Writes `sweep.csv` and `sweep.json` into `dir`; returns their paths.
pub fn write_merged(
    dir: &Path,
    manifest: &Manifest,
    collected: &Collected,
) -> Result<[PathBuf; 2], SweepError> {
    let csv = dir.join(CSV_FILE);
    let json = dir.join(JSON_FILE);
    write_atomic(&csv, merged_csv(manifest, collected).as_bytes())?;
    write_atomic(&json, merged_json(manifest, collected).as_bytes())?;
    Ok([csv, json])
}
