//! Plots of a sweep: each output against each swept parameter, one series per combination of
//! the other list and range axes (when there are at most [`MAX_SERIES`]), joined by lines
//! unless the sweep has random axes. Boolean and text parameters are drawn at their position in
//! the axis's list. With two or more list or range axes and no random one, also heat maps of
//! each output over the first two, one per combination of the other axes' values.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::SweepError;
use super::merge::Collected;
use super::plan::AxisKind;
use super::result::Manifest;
use crate::plot::{Chart, HeatMap, Mark, Series};

/// Most series in one plot; beyond, the points are drawn as one unlabelled series.
pub const MAX_SERIES: usize = 6;

/// The outputs plotted: summary key, axis label, and whether it is drawn as log10.
const OUTPUTS: [(&str, &str, bool); 6] = [
    ("max_penetration_um", "max penetration (um)", false),
    ("max_contact_force_n", "max contact force (N)", false),
    (
        "max_ball_temp_rise_c",
        "max ball temperature rise (C)",
        false,
    ),
    ("whirl_ratio", "whirl ratio (negative: backward)", false),
    ("drops_to_failure", "log10 drops to failure", true),
    (
        "backward_whirl_fraction",
        "fraction of drops whirling backward",
        false,
    ),
];

fn file_part(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A parameter value for a label: text as it is, a number to four significant digits.
fn short(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) if n.is_f64() => n.as_f64().map_or_else(|| n.to_string(), significant),
        other => other.to_string(),
    }
}

/// `x` to four significant digits, without trailing zeros.
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let magnitude = x.abs().log10().floor();
    if !(-4.0..6.0).contains(&magnitude) {
        return format!("{x:.3e}");
    }
    let decimals = (3.0 - magnitude).max(0.0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A y range with room above the data for the legend (upper left), one line per labelled
/// series; none (fitted) without a legend.
fn headroom_for_legend(series: &[Series]) -> Option<(f64, f64)> {
    let labelled = series.iter().filter(|s| !s.label.is_empty()).count();
    if labelled == 0 {
        return None;
    }
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
    if lo > hi {
        return None;
    }
    let span = if hi > lo {
        hi - lo
    } else {
        lo.abs().max(1.0) * 0.1
    };
    Some((
        lo - 0.04 * span,
        hi + span * (0.06 + 0.08 * labelled as f64),
    ))
}

/// Draws every plot into `dir/plots`; returns the files written (none without complete cases).
pub fn draw(
    dir: &Path,
    manifest: &Manifest,
    collected: &Collected,
) -> Result<Vec<PathBuf>, SweepError> {
    let mut written = Vec::new();
    if collected.complete.is_empty() {
        return Ok(written);
    }
    let out = dir.join("plots");
    super::result::create_dir(&out)?;
    let random = manifest.axes.iter().any(|a| a.kind == AxisKind::Random);
    for (a, axis) in manifest.axes.iter().enumerate() {
        let numeric = axis.kind == AxisKind::Random || axis.values.iter().all(Value::is_number);
        let x_of = |v: &Value| -> Option<f64> {
            if numeric {
                v.as_f64()
            } else {
                axis.values.iter().position(|w| w == v).map(|k| k as f64)
            }
        };
        let x_label = if numeric {
            axis.path.clone()
        } else {
            let legend: Vec<String> = axis
                .values
                .iter()
                .enumerate()
                .map(|(k, v)| format!("{k} = {}", short(v)))
                .collect();
            format!("{} ({})", axis.path, legend.join(", "))
        };
        // The other grid axes: their values name a series.
        let others: Vec<usize> = (0..manifest.axes.len())
            .filter(|&b| b != a && manifest.axes[b].kind != AxisKind::Random)
            .collect();
        for (key, label, log) in OUTPUTS {
            let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
            for (index, summary) in &collected.complete {
                let Some(case) = manifest.cases.get(*index) else {
                    continue;
                };
                let Some(x) = case.parameters.get(a).and_then(|(_, v)| x_of(v)) else {
                    continue;
                };
                let Some(mut y) = summary.get(key).and_then(Value::as_f64) else {
                    continue;
                };
                if log {
                    y = y.log10();
                }
                if !(x.is_finite() && y.is_finite()) {
                    continue;
                }
                let name = others
                    .iter()
                    .filter_map(|&b| case.parameters.get(b))
                    .map(|(p, v)| format!("{p} = {}", short(v)))
                    .collect::<Vec<_>>()
                    .join(", ");
                match groups.iter_mut().find(|g| g.0 == name) {
                    Some(g) => g.1.push((x, y)),
                    None => groups.push((name, vec![(x, y)])),
                }
            }
            if groups.is_empty() {
                continue;
            }
            if groups.len() > MAX_SERIES {
                let all = groups.into_iter().flat_map(|g| g.1).collect();
                groups = vec![(String::new(), all)];
            }
            let mut series = Vec::new();
            for (k, (name, mut points)) in groups.into_iter().enumerate() {
                points.sort_by(|p, q| p.0.total_cmp(&q.0));
                if !random {
                    series.push(Series {
                        label: name.clone(),
                        points: points.clone(),
                        mark: Mark::Line,
                        color: k,
                    });
                }
                series.push(Series {
                    label: if random { name } else { String::new() },
                    points,
                    mark: Mark::Dots,
                    color: k,
                });
            }
            let y_range = headroom_for_legend(&series);
            let chart = Chart {
                title: format!("{}: {label} against {}", manifest.sweep, axis.path),
                x_label: x_label.clone(),
                y_label: label.to_string(),
                series,
                x_range: None,
                y_range,
            };
            let path = out.join(format!("{key}-vs-{}.png", file_part(&axis.path)));
            chart.draw_png(&path, 1000, 620)?;
            written.push(path);
        }
    }
    if !random {
        written.extend(heat_maps(&out, manifest, collected)?);
    }
    Ok(written)
}

/// The heat maps of a grid sweep: each output over the first two axes (columns, rows), one map
/// per combination of the other axes' values.
fn heat_maps(
    out: &Path,
    manifest: &Manifest,
    collected: &Collected,
) -> Result<Vec<PathBuf>, SweepError> {
    let mut written = Vec::new();
    let [x_axis, y_axis, rest @ ..] = manifest.axes.as_slice() else {
        return Ok(written);
    };
    let position =
        |axis: &super::result::ManifestAxis, v: &Value| axis.values.iter().position(|w| w == v);
    // The other axes' combinations, in the order the cases first show them.
    let mut facets: Vec<Vec<Value>> = Vec::new();
    for case in &manifest.cases {
        let facet: Vec<Value> = case
            .parameters
            .iter()
            .skip(2)
            .map(|(_, v)| v.clone())
            .collect();
        if !facets.contains(&facet) {
            facets.push(facet);
        }
    }
    for (key, label, log) in OUTPUTS {
        for facet in &facets {
            let mut values = vec![vec![f64::NAN; x_axis.values.len()]; y_axis.values.len()];
            let mut any = false;
            for (index, summary) in &collected.complete {
                let Some(case) = manifest.cases.get(*index) else {
                    continue;
                };
                let here: Vec<&Value> = case.parameters.iter().skip(2).map(|(_, v)| v).collect();
                if here.iter().zip(facet).any(|(a, b)| *a != b) {
                    continue;
                }
                let (Some((_, xv)), Some((_, yv))) =
                    (case.parameters.first(), case.parameters.get(1))
                else {
                    continue;
                };
                let (Some(c), Some(r)) = (position(x_axis, xv), position(y_axis, yv)) else {
                    continue;
                };
                if let Some(mut v) = summary.get(key).and_then(Value::as_f64) {
                    if log {
                        v = v.log10();
                    }
                    values[r][c] = v;
                    any = true;
                }
            }
            if !any {
                continue;
            }
            let named: Vec<String> = rest
                .iter()
                .zip(facet)
                .map(|(a, v)| format!("{} = {}", a.path, short(v)))
                .collect();
            let title = if named.is_empty() {
                format!("{}: {label}", manifest.sweep)
            } else {
                format!("{}: {label}, {}", manifest.sweep, named.join(", "))
            };
            let suffix: String = rest
                .iter()
                .zip(facet)
                .map(|(a, v)| format!("-{}={}", file_part(&a.path), file_part(&short(v))))
                .collect();
            let map = HeatMap {
                title,
                x_label: x_axis.path.clone(),
                y_label: y_axis.path.clone(),
                columns: x_axis.values.iter().map(short).collect(),
                rows: y_axis.values.iter().map(short).collect(),
                values,
                decimals: if key == "max_contact_force_n" { 0 } else { 2 },
            };
            let path = out.join(format!(
                "heat-{key}-{}-by-{}{suffix}.png",
                file_part(&x_axis.path),
                file_part(&y_axis.path)
            ));
            map.draw_png(&path, 1000, 700)?;
            written.push(path);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_take_four_significant_digits() {
        assert_eq!(significant(0.003_152_199_999_999_999), "0.003152");
        assert_eq!(significant(0.996_813_164_038_277_2), "0.9968");
        assert_eq!(significant(3.1522), "3.152");
        assert_eq!(significant(0.000_190_5), "0.0001905");
        assert_eq!(significant(20.0), "20");
        assert_eq!(significant(12_345.0), "12345");
        assert_eq!(significant(2.5e-7), "2.500e-7");
        assert_eq!(short(&serde_json::json!(5)), "5");
        assert_eq!(short(&serde_json::json!("sfd")), "sfd");
    }
}
