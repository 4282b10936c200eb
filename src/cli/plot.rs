//! `touchdown plot RUN.mcap... --out DIR`: PNG plots of logged drops, and comparisons of
//! several.

use std::path::{Path, PathBuf};

use clap::Args;

use super::CliError;
use crate::log::drop_log::{TOPIC_CONTACT, TOPIC_ROTOR, TOPIC_THERMAL};
use crate::log::read::{LoggedMessage, read_topics};
use crate::log::run_log::TOPIC_EVENTS;
use crate::plot::{Chart, Mark, Series};

/// Arguments of `touchdown plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// MCAP logs of drops; with several, comparison charts are drawn too.
    #[arg(required = true, num_args = 1..)]
    pub runs: Vec<PathBuf>,
    /// Directory for the PNG files (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn number(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(serde_json::Value::as_f64)
}

/// Seconds of log time `t_ns` after `t0_ns` (negative before it).
fn since(t_ns: u64, t0_ns: u64) -> f64 {
    (t_ns as f64 - t0_ns as f64) * 1e-9
}

fn bearing_series(
    messages: &[LoggedMessage],
    array: &str,
    key: &str,
    t0_ns: u64,
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for m in messages {
        let t = since(m.log_time_ns, t0_ns);
        let Some(items) = m.value.get(array).and_then(serde_json::Value::as_array) else {
            continue;
        };
        out.resize_with(out.len().max(items.len()), Vec::new);
        for (b, item) in items.iter().enumerate() {
            if let Some(v) = number(item, key) {
                out[b].push((t, v));
            }
        }
    }
    out
}

const BEARING_NAMES: [&str; 2] = ["A", "B"];

fn name(b: usize) -> String {
    BEARING_NAMES
        .get(b)
        .map_or_else(|| b.to_string(), |s| s.to_string())
}

/// One run's orbit and contact-force series.
struct RunSeries {
    stem: String,
    clearance_um: f64,
    orbits: Vec<Vec<(f64, f64)>>,
    forces: Vec<Vec<(f64, f64)>>,
    temperatures: Vec<Vec<(f64, f64)>>,
}

/// Runs `touchdown plot`.
pub fn run(args: &PlotArgs) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out).map_err(|cause| CliError::Write {
        path: args.out.clone(),
        cause,
    })?;
    let mut all = Vec::new();
    let mut written = Vec::new();
    for path in &args.runs {
        all.push(plot_run(path, &args.out, &mut written, true)?);
    }
    if all.len() > 1 {
        compare(&all, &args.out, &mut written)?;
    }
    let list: String = written
        .iter()
        .map(|p| format!("{}\n", p.display()))
        .collect();
    super::print_stdout(&list)
}

/// The comparison charts of several logged runs, without each run's own charts.
pub(crate) fn compare_runs(runs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>, CliError> {
    let mut written = Vec::new();
    let all = runs
        .iter()
        .map(|r| plot_run(r, out, &mut written, false))
        .collect::<Result<Vec<_>, _>>()?;
    compare(&all, out, &mut written)?;
    Ok(written)
}

/// Orbit, contact-force and ball-temperature charts of several runs on common axes (bearing A).
fn compare(all: &[RunSeries], out: &Path, written: &mut Vec<PathBuf>) -> Result<(), CliError> {
    let clearance_um = all[0].clearance_um;
    let lim = all
        .iter()
        .flat_map(|r| r.orbits.first().into_iter().flatten())
        .fold(clearance_um * 1.2, |m, p| m.max(p.0.abs()).max(p.1.abs()))
        * 1.05;
    let mut series = vec![Series {
        label: "unloaded clearance circle".into(),
        points: circle(clearance_um),
        mark: Mark::Reference,
        color: 0,
    }];
    for (i, r) in all.iter().enumerate() {
        if let Some(o) = r.orbits.first() {
            series.push(Series {
                label: r.stem.clone(),
                points: o.clone(),
                mark: Mark::Line,
                color: i + 1,
            });
        }
    }
    let chart = Chart {
        title: "Journal orbits at bearing A".into(),
        x_label: "x (um)".into(),
        y_label: "y (um)".into(),
        series,
        x_range: Some((-lim, lim)),
        y_range: Some((-lim, lim)),
    };
    let path = out.join("compare-orbit-A.png");
    chart.draw_png(&path, 900, 900)?;
    written.push(path);
    let series = all
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            r.forces.first().map(|f| Series {
                label: r.stem.clone(),
                points: f.clone(),
                mark: Mark::Line,
                color: i + 1,
            })
        })
        .collect();
    let chart = Chart {
        title: "Rotor-inner race contact force at bearing A".into(),
        x_label: "time since power loss (s)".into(),
        y_label: "normal force (N)".into(),
        series,
        x_range: None,
        y_range: None,
    };
    let path = out.join("compare-contact-force-A.png");
    chart.draw_png(&path, 1100, 600)?;
    written.push(path);
    let series: Vec<Series> = all
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            r.temperatures.first().map(|t| Series {
                label: r.stem.clone(),
                points: t.clone(),
                mark: Mark::Line,
                color: i + 1,
            })
        })
        .collect();
    if !series.is_empty() {
        let chart = Chart {
            title: "Ball temperature at bearing A".into(),
            x_label: "time since power loss (s)".into(),
            y_label: "ball temperature (C)".into(),
            series,
            x_range: None,
            y_range: None,
        };
        let path = out.join("compare-ball-temperature-A.png");
        chart.draw_png(&path, 1100, 600)?;
        written.push(path);
    }
    Ok(())
}

fn circle(radius: f64) -> Vec<(f64, f64)> {
    (0..=360)
        .map(|i| f64::from(i).to_radians())
        .map(|a| (radius * a.cos(), radius * a.sin()))
        .collect()
}

/// The charts of one run.
fn plot_run(
    run: &Path,
    out: &Path,
    written: &mut Vec<PathBuf>,
    draw_each: bool,
) -> Result<RunSeries, CliError> {
    let topics = read_topics(
        run,
        &[TOPIC_ROTOR, TOPIC_CONTACT, TOPIC_THERMAL, TOPIC_EVENTS],
    )?;
    let rotor = &topics[TOPIC_ROTOR];
    // A drop log starts at the power loss; a run log's time is shifted to its first.
    let t0_ns = topics[TOPIC_EVENTS]
        .iter()
        .find(|e| e.value.get("kind").and_then(serde_json::Value::as_str) == Some("power_loss"))
        .map_or(0, |e| e.log_time_ns);
    let contact = &topics[TOPIC_CONTACT];
    if rotor.is_empty() {
        return Err(CliError::Usage {
            option: "RUN",
            reason: format!(
                "{} has no {TOPIC_ROTOR} messages: not a touchdown drop log",
                run.display()
            ),
        });
    }
    let clearance_um = clearance_um(run)?;
    let xs = bearing_series(rotor, "journals", "x_um", t0_ns);
    let ys = bearing_series(rotor, "journals", "y_um", t0_ns);
    let stem = run
        .file_stem()
        .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
    let mut orbits = Vec::new();
    for (b, (x, y)) in xs.iter().zip(&ys).enumerate() {
        let orbit: Vec<(f64, f64)> = x.iter().zip(y).map(|(a, b)| (a.1, b.1)).collect();
        orbits.push(orbit.clone());
        let lim = orbit
            .iter()
            .fold(clearance_um * 1.2, |m, p| m.max(p.0.abs()).max(p.1.abs()))
            * 1.05;
        let circle = circle(clearance_um);
        let chart = Chart {
            title: format!("Journal orbit at bearing {}: {stem}", name(b)),
            x_label: "x (um)".into(),
            y_label: "y (um)".into(),
            series: vec![
                Series {
                    label: "unloaded clearance circle".into(),
                    points: circle,
                    mark: Mark::Reference,
                    color: 0,
                },
                Series {
                    label: "journal centre".into(),
                    points: orbit,
                    mark: Mark::Line,
                    color: 1,
                },
            ],
            x_range: Some((-lim, lim)),
            y_range: Some((-lim, lim)),
        };
        let path = out.join(format!("{stem}-orbit-{}.png", name(b)));
        if draw_each {
            chart.draw_png(&path, 800, 800)?;
            written.push(path);
        }
    }
    let forces = bearing_series(contact, "bearings", "contact_force_n", t0_ns);
    let chart = Chart {
        title: format!("Rotor-inner race contact force: {stem}"),
        x_label: "time since power loss (s)".into(),
        y_label: "normal force (N)".into(),
        series: per_bearing(&forces),
        x_range: None,
        y_range: None,
    };
    let path = out.join(format!("{stem}-contact-force.png"));
    if draw_each {
        chart.draw_png(&path, 1100, 600)?;
        written.push(path);
    }
    let mut speed = vec![Series {
        label: "rotor".into(),
        points: rotor
            .iter()
            .filter_map(|m| {
                number(&m.value, "spin_speed_rpm").map(|v| (since(m.log_time_ns, t0_ns), v))
            })
            .collect(),
        mark: Mark::Line,
        color: 0,
    }];
    for (b, points) in bearing_series(contact, "bearings", "inner_speed_rpm", t0_ns)
        .into_iter()
        .enumerate()
    {
        speed.push(Series {
            label: format!("inner race {}", name(b)),
            points,
            mark: Mark::Line,
            color: b + 1,
        });
    }
    let chart = Chart {
        title: format!("Spin speeds: {stem}"),
        x_label: "time since power loss (s)".into(),
        y_label: "speed (rpm)".into(),
        series: speed,
        x_range: None,
        y_range: None,
    };
    let path = out.join(format!("{stem}-speeds.png"));
    if draw_each {
        chart.draw_png(&path, 1100, 600)?;
        written.push(path);
    }
    if draw_each && let Some(path) = whirl_chart(rotor, t0_ns, &stem, out)? {
        written.push(path);
    }
    let temperatures = bearing_series(&topics[TOPIC_THERMAL], "bearings", "balls_c", t0_ns);
    if draw_each && !temperatures.is_empty() {
        let chart = Chart {
            title: format!("Ball temperature: {stem}"),
            x_label: "time since power loss (s)".into(),
            y_label: "ball temperature (C)".into(),
            series: per_bearing(&temperatures),
            x_range: None,
            y_range: None,
        };
        let path = out.join(format!("{stem}-ball-temperature.png"));
        chart.draw_png(&path, 1100, 600)?;
        written.push(path);
    }
    if draw_each && let Some(path) = cycle_histogram(run, &stem, out)? {
        written.push(path);
    }
    Ok(RunSeries {
        temperatures,
        stem,
        clearance_um,
        orbits,
        forces,
    })
}

/// The whirl: each journal's orbit turns (logged as `orbit_turns`, unwrapped at the solver's
/// rate) beside the rotor's spin turns, both from zero at the power loss. A journal that keeps
/// pace with the spin whirls forward synchronously; a falling line is backward whirl. `None`
/// for a log without orbit turns.
fn whirl_chart(
    rotor: &[LoggedMessage],
    t0_ns: u64,
    stem: &str,
    out: &Path,
) -> Result<Option<PathBuf>, CliError> {
    let mut turns = bearing_series(rotor, "journals", "orbit_turns", t0_ns);
    if turns.iter().all(Vec::is_empty) {
        return Ok(None);
    }
    let at_zero = |points: &[(f64, f64)]| {
        points
            .iter()
            .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
            .map_or(0.0, |p| p.1)
    };
    for points in &mut turns {
        let zero = at_zero(points);
        points.iter_mut().for_each(|p| p.1 -= zero);
    }
    // The spin's turns by the trapezoidal rule over the logged speeds.
    let mut spin = Vec::with_capacity(rotor.len());
    let mut total = 0.0;
    let mut last: Option<(f64, f64)> = None;
    for m in rotor {
        let Some(rpm) = number(&m.value, "spin_speed_rpm") else {
            continue;
        };
        let t = since(m.log_time_ns, t0_ns);
        if let Some((t_prev, rpm_prev)) = last {
            total += 0.5 * (rpm + rpm_prev) / 60.0 * (t - t_prev);
        }
        last = Some((t, rpm));
        spin.push((t, total));
    }
    let zero = at_zero(&spin);
    spin.iter_mut().for_each(|p| p.1 -= zero);
    let mut series = vec![Series {
        label: "rotor spin".into(),
        points: spin,
        mark: Mark::Reference,
        color: 0,
    }];
    for (b, points) in turns.into_iter().enumerate() {
        series.push(Series {
            label: format!("journal orbit at {}", name(b)),
            points,
            mark: Mark::Line,
            color: b + 1,
        });
    }
    let chart = Chart {
        title: format!("Whirl: turns of the journal orbits and of the spin: {stem}"),
        x_label: "time since power loss (s)".into(),
        y_label: "turns since power loss".into(),
        series,
        x_range: None,
        y_range: None,
    };
    let path = out.join(format!("{stem}-whirl.png"));
    chart.draw_png(&path, 1100, 600)?;
    Ok(Some(path))
}

/// The rotor–bearing radial clearance from the logged configuration.
fn clearance_um(run: &Path) -> Result<f64, CliError> {
    let config = crate::log::read::run_config(run)?;
    Ok(config
        .auxiliary_bearing
        .map_or(0.0, |ab| ab.radial_clearance_m * 1e6))
}

/// The stress-cycle histogram of each bearing's weakest inner-race segment (the paper's Fig. 18
/// and 25), from the run's summary metadata; `None` when no segment was loaded.
fn cycle_histogram(run: &Path, stem: &str, out: &Path) -> Result<Option<PathBuf>, CliError> {
    let Some(meta) = crate::log::read::metadata(run, "touchdown.summary")? else {
        return Ok(None);
    };
    let Some(summary) = meta
        .get("summary_json")
        .and_then(|s| serde_json::from_str::<serde_json::Value>(s).ok())
    else {
        return Ok(None);
    };
    let mut series = Vec::new();
    for (b, f) in summary
        .get("fatigue")
        .and_then(serde_json::Value::as_array)
        .into_iter()
        .flatten()
        .enumerate()
    {
        let points: Vec<(f64, f64)> = f
            .get("weakest_cycles")
            .and_then(serde_json::Value::as_array)
            .into_iter()
            .flatten()
            .filter_map(|c| Some((c.get(0)?.as_f64()? / 1e6, c.get(1)?.as_f64()?)))
            .collect();
        let points = binned(&points, 40);
        if !points.is_empty() {
            let life = f
                .get("drops_to_failure")
                .and_then(serde_json::Value::as_f64)
                .map_or_else(|| "no damage".to_string(), |d| format!("{d:.3e} drops"));
            series.push(Series {
                label: format!("bearing {}, weakest segment ({life})", name(b)),
                points,
                mark: Mark::Line,
                color: b + 1,
            });
        }
    }
    if series.is_empty() {
        return Ok(None);
    }
    let chart = Chart {
        title: format!("Stress cycles of the weakest inner-race segment: {stem}"),
        x_label: "shear stress range (MPa)".into(),
        y_label: "rainflow cycles per bin".into(),
        series,
        x_range: None,
        y_range: None,
    };
    let path = out.join(format!("{stem}-stress-cycles.png"));
    chart.draw_png(&path, 1000, 620)?;
    Ok(Some(path))
}

/// (range, count) pairs summed into `bins` equal bins from 0 to the largest range, as (bin
/// centre, count) points.
fn binned(cycles: &[(f64, f64)], bins: usize) -> Vec<(f64, f64)> {
    let top = cycles.iter().map(|c| c.0).fold(0.0, f64::max);
    if top <= 0.0 || bins == 0 {
        return Vec::new();
    }
    let width = top / bins as f64;
    let mut counts = vec![0.0; bins];
    for &(range, count) in cycles {
        let k = ((range / width) as usize).min(bins - 1);
        counts[k] += count;
    }
    counts
        .iter()
        .enumerate()
        .map(|(k, &c)| ((k as f64 + 0.5) * width, c))
        .collect()
}

/// One line per bearing, labelled A, B, ...
fn per_bearing(series: &[Vec<(f64, f64)>]) -> Vec<Series> {
    series
        .iter()
        .enumerate()
        .map(|(b, points)| Series {
            label: format!("bearing {}", name(b)),
            points: points.clone(),
            mark: Mark::Line,
            color: b + 1,
        })
        .collect()
}
