//! `touchdown study NAME`: the paper's design studies (sections 8-10), cases in parallel.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::drop::{ModelArg, drops_of, run_logged};
use super::{CliError, in_parallel, job_count, print_stdout};
use crate::config::overrides::Override;
use crate::config::{MachineConfig, SupportKind};
use crate::plot::{Chart, Mark, Series};
use crate::sim::ensemble::{DEFAULT_ANGLES, Ensemble, Figures, angles_deg};
use crate::sim::offline::{DropModel, run_drop};
use crate::sim::validation::PAPER_CLEARANCES_MM;

/// The studies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StudyName {
    /// Section 8: outer race fixed, on the squirrel cage, and on the cage in the damper.
    Supports,
    /// Section 9: damper clearance 0.127, 0.1905, 0.254, 0.381 mm (with fluid inertia), and the
    /// soft support as the no-damper reference.
    Clearance,
    /// Section 10: the clearance sweep with and without fluid inertia.
    Inertia,
}

/// Arguments of `touchdown study`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Which study.
    #[arg(value_enum)]
    pub name: StudyName,
    /// Machine configuration (TOML); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Drops per case, at rotor angles at power loss spread evenly over a turn: the table gives
    /// each figure's median and range over them and the fraction that whirl backward (one
    /// drop cannot show a case's whirl: it is bistable in the angle).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_ANGLES)]
    pub angles: usize,
    /// The model.
    #[arg(long, value_enum, default_value = "high-fidelity")]
    pub model: ModelArg,
    /// Simulated time of each drop; default: drop.duration_s.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Directory for the case logs and the plots; default: study-NAME.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// One JSON object on stdout instead of a Markdown table.
    #[arg(long)]
    pub json: bool,
}

/// One case of a study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Short label, also the log's file stem.
    pub label: String,
    /// Outer-race support.
    pub support: SupportKind,
    /// Damper land clearance, for damper cases.
    pub sfd_clearance_mm: Option<f64>,
    /// Fluid inertia in the damper film.
    pub fluid_inertia: bool,
}

/// One drop of a case, at one rotor angle at power loss.
#[derive(Debug, Clone, Serialize)]
struct AngleDrop {
    angle_deg: f64,
    #[serde(flatten)]
    figures: Figures,
    wall_time_s: f64,
}

/// One case's outcome: its drops over the angles and their ensemble; the first angle's drop
/// is logged.
#[derive(Debug, Clone, Serialize)]
struct CaseResult {
    #[serde(flatten)]
    case: Case,
    log: String,
    #[serde(flatten)]
    ensemble: Ensemble,
    wall_time_s: f64,
    by_angle: Vec<AngleDrop>,
}

fn cases(name: StudyName, config: &MachineConfig) -> Vec<Case> {
    let sfd = |c: f64, inertia: bool| Case {
        label: format!("sfd-{c}mm{}", if inertia { "" } else { "-no-inertia" }),
        support: SupportKind::Sfd,
        sfd_clearance_mm: Some(c),
        fluid_inertia: inertia,
    };
    let plain = |support: SupportKind| Case {
        label: support.name().to_string(),
        support,
        sfd_clearance_mm: None,
        fluid_inertia: false,
    };
    match name {
        StudyName::Supports => {
            let c = config
                .sfd
                .as_ref()
                .map_or(0.254, |s| s.radial_clearance_m * 1e3);
            vec![
                plain(SupportKind::Fixed),
                plain(SupportKind::Soft),
                sfd(c, true),
            ]
        }
        StudyName::Clearance => std::iter::once(plain(SupportKind::Soft))
            .chain(PAPER_CLEARANCES_MM.iter().map(|&c| sfd(c, true)))
            .collect(),
        StudyName::Inertia => std::iter::once(plain(SupportKind::Soft))
            .chain(PAPER_CLEARANCES_MM.iter().map(|&c| sfd(c, true)))
            .chain(PAPER_CLEARANCES_MM.iter().map(|&c| sfd(c, false)))
            .collect(),
    }
}

/// Runs `touchdown study`.
pub fn run(args: &StudyArgs) -> Result<(), CliError> {
    let (config, drop) = drops_of(args.config.as_deref(), args.duration_s)?;
    let cases = cases(args.name, &config);
    if cases.iter().any(|c| c.support == SupportKind::Sfd) && config.sfd.is_none() {
        return Err(CliError::Usage {
            option: "--config",
            reason: "this study needs an [sfd] section".into(),
        });
    }
    let angles = angles_deg(args.angles).map_err(|e| CliError::Usage {
        option: "--angles",
        reason: e.to_string(),
    })?;
    let model = DropModel::from(args.model);
    let case_configs = cases
        .iter()
        .map(|c| case_config(&config, c))
        .collect::<Result<Vec<_>, _>>()?;
    let runs: Vec<(usize, usize)> = (0..cases.len())
        .flat_map(|i| (0..angles.len()).map(move |k| (i, k)))
        .collect();
    let jobs = job_count(args.jobs, runs.len());
    let study = format!("{:?}", args.name).to_lowercase();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("study-{study}")));
    std::fs::create_dir_all(&out).map_err(|cause| CliError::Write {
        path: out.clone(),
        cause,
    })?;

    let total_us = (drop.duration_s * 1e6) as u64 * runs.len() as u64;
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total_us / 1000);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} study [{bar:40}] {pos}/{len} ms simulated over all drops, {elapsed} (eta {eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let done_us = AtomicU64::new(0);
    let results = in_parallel(&runs, jobs, |&(i, k)| {
        let log = (k == 0).then(|| case_log(&out, &cases[i]));
        run_angle(
            &case_configs[i],
            model,
            angles[k],
            log.as_deref(),
            |dt_us| {
                let now = done_us.fetch_add(dt_us, Ordering::Relaxed) + dt_us;
                if let Some(bar) = &progress {
                    bar.set_position(now / 1000);
                }
            },
        )
    });
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let mut drops: Vec<Vec<AngleDrop>> = cases.iter().map(|_| Vec::new()).collect();
    for (&(i, _), r) in runs.iter().zip(results) {
        let failed = |reason: String| CliError::Case {
            command: "study",
            case: cases[i].label.clone(),
            reason,
        };
        match r {
            Some(Ok(d)) => drops[i].push(d),
            Some(Err(e)) => return Err(failed(e.to_string())),
            None => return Err(failed("did not run".into())),
        }
    }
    let done: Vec<CaseResult> = cases
        .iter()
        .zip(drops)
        .map(|(case, drops)| CaseResult {
            case: case.clone(),
            log: case_log(&out, case).display().to_string(),
            ensemble: Ensemble::of(drops.iter().map(|d| &d.figures)),
            wall_time_s: drops.iter().map(|d| d.wall_time_s).sum(),
            by_angle: drops,
        })
        .collect();
    let plots = draw(&study, &done, &out)?;
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            study: &'a str,
            machine: &'a str,
            model: &'static str,
            duration_s: f64,
            angles_deg: &'a [f64],
            cases: &'a [CaseResult],
            plots: Vec<String>,
        }
        let report = Report {
            study: &study,
            machine: &config.name,
            model: model.name(),
            duration_s: drop.duration_s,
            angles_deg: &angles,
            cases: &done,
            plots: plots.iter().map(|p| p.display().to_string()).collect(),
        };
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        return print_stdout(&s);
    }
    print_stdout(&table(
        &study,
        &config.name,
        model,
        drop.duration_s,
        jobs,
        &done,
        &plots,
    ))
}

/// The study's Markdown table: each figure's median [smallest–largest] over the angles, and
/// the drops that whirl backward.
fn table(
    study: &str,
    machine: &str,
    model: DropModel,
    duration_s: f64,
    jobs: usize,
    done: &[CaseResult],
    plots: &[PathBuf],
) -> String {
    let mut t = String::new();
    let angles = done.first().map_or(0, |r| r.ensemble.drops);
    let _ = writeln!(
        t,
        "study {study}: {machine}, {} model, {} cases of {angles} drops of {duration_s:.2} s (rotor angles at power loss over a turn), {jobs} at a time; median [smallest-largest]\n",
        model.name(),
        done.len(),
    );
    let _ = writeln!(
        t,
        "| case | max penetration (um) | max contact force (N) | peak impact / spin-up / sustained (N) | backward whirl (drops) | whirl ratio | max ball temp rise (C) | drops to failure | damage impact / spin-up / sustained (%) | wall (s) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|");
    for r in done {
        let e = &r.ensemble;
        let m = &e.median;
        let life = match (m.drops_to_failure, e.drops_to_failure_range) {
            (Some(d), Some([lo, hi])) => format!("{d:.3e} [{lo:.3e}–{hi:.3e}]"),
            (None, Some([lo, hi])) => format!("none in most [{lo:.3e}–{hi:.3e}]"),
            _ => "no damage".to_string(),
        };
        let [impact_n, spin_up_n, sustained_n] = m.window_max_contact_force_n;
        let [impact, spin_up, sustained] = m.window_damage_share.map(|f| 100.0 * f);
        let _ = writeln!(
            t,
            "| {} | {} | {} | {impact_n:.0} / {spin_up_n:.0} / {sustained_n:.0} | {} | {} | {} | {life} | {impact:.1} / {spin_up:.1} / {sustained:.1} | {:.1} |",
            r.case.label,
            Ensemble::cell(m.max_penetration_um, e.max_penetration_um_range, 1),
            Ensemble::cell(m.max_contact_force_n, e.max_contact_force_n_range, 0),
            e.whirl_cell(),
            Ensemble::cell(m.whirl_ratio, e.whirl_ratio_range, 3),
            Ensemble::cell(m.max_ball_temp_rise_c, e.max_ball_temp_rise_c_range, 2),
            r.wall_time_s
        );
    }
    let _ = writeln!(t);
    for p in plots {
        let _ = writeln!(t, "{}", p.display());
    }
    t
}

/// `config` with the case's support, clearance and fluid inertia, validated.
fn case_config(config: &MachineConfig, case: &Case) -> Result<MachineConfig, CliError> {
    let origin = format!("case {}", case.label);
    let mut overrides = vec![Override::new(&origin, "drop.support", &case.support)?];
    if let Some(c) = case.sfd_clearance_mm {
        overrides.push(Override::new(
            &origin,
            "sfd.radial_clearance_m",
            &(c * 1e-3),
        )?);
    }
    if config.sfd.is_some() {
        overrides.push(Override::new(
            &origin,
            "sfd.fluid_inertia",
            &case.fluid_inertia,
        )?);
    }
    Ok(config.overridden(&overrides)?)
}

/// Where a case's logged drop (its first angle's) goes.
fn case_log(out: &Path, case: &Case) -> PathBuf {
    out.join(format!("{}.mcap", case.label))
}

/// One drop of a case at `angle_deg` in `model`, logged to `log` if given; `progress_us` gets
/// the simulated microseconds as they pass.
fn run_angle(
    config: &MachineConfig,
    model: DropModel,
    angle_deg: f64,
    log: Option<&Path>,
    mut progress_us: impl FnMut(u64),
) -> Result<AngleDrop, CliError> {
    let mut config = config.clone();
    config.rotor.turn_unbalances(angle_deg);
    let options = config.drop.clone().ok_or(CliError::Usage {
        option: "--config",
        reason: "the file has no [drop] section".into(),
    })?;
    let mut last_us = 0u64;
    let mut on_progress = |t: f64| {
        let now = (t * 1e6) as u64;
        progress_us(now.saturating_sub(last_us));
        last_us = now;
    };
    let started = std::time::Instant::now();
    let summary = match log {
        Some(log) => {
            let fluid_inertia = config.sfd.as_ref().is_some_and(|s| s.fluid_inertia);
            run_logged(&config, &options, fluid_inertia, model, log, on_progress)?.0
        }
        None => run_drop(&config, &options, model, |sample, _| {
            on_progress(sample.time_s);
            true
        })?,
    };
    Ok(AngleDrop {
        angle_deg,
        figures: Figures::from(&summary),
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// The paper's comparison plots: each figure over the cases (against clearance where the study
/// sweeps it).
fn draw(study: &str, results: &[CaseResult], out: &Path) -> Result<Vec<PathBuf>, CliError> {
    let mut written = Vec::new();
    let by_clearance =
        |inertia: bool, value: &dyn Fn(&Ensemble) -> Option<f64>| -> Vec<(f64, f64)> {
            results
                .iter()
                .filter(|r| r.case.fluid_inertia == inertia)
                .filter_map(|r| Some((r.case.sfd_clearance_mm?, value(&r.ensemble)?)))
                .collect()
        };
    type Figure<'a> = (&'a str, &'a str, Box<dyn Fn(&Ensemble) -> Option<f64>>);
    let figures: [Figure; 5] = [
        (
            "max-penetration",
            "median max penetration (um)",
            Box::new(|e| Some(e.median.max_penetration_um)),
        ),
        (
            "max-contact-force",
            "median max contact force (N)",
            Box::new(|e| Some(e.median.max_contact_force_n)),
        ),
        (
            "max-ball-temp-rise",
            "median max ball temperature rise (C)",
            Box::new(|e| Some(e.median.max_ball_temp_rise_c)),
        ),
        (
            "drops-to-failure",
            "log10 median drops to failure",
            Box::new(|e| e.median.drops_to_failure.map(f64::log10)),
        ),
        (
            "backward-whirl-fraction",
            "fraction of drops whirling backward",
            Box::new(|e| Some(e.backward_whirl_fraction)),
        ),
    ];
    if results.iter().any(|r| r.case.sfd_clearance_mm.is_some()) && study != "supports" {
        for (stem, label, value) in &figures {
            let mut series = vec![Series {
                label: "with fluid inertia".into(),
                points: by_clearance(true, value.as_ref()),
                mark: Mark::Line,
                color: 1,
            }];
            let without = by_clearance(false, value.as_ref());
            if !without.is_empty() {
                series.push(Series {
                    label: "without fluid inertia".into(),
                    points: without,
                    mark: Mark::Line,
                    color: 2,
                });
            }
            if let Some(soft) = results
                .iter()
                .find(|r| r.case.support == SupportKind::Soft)
                .and_then(|r| value(&r.ensemble))
            {
                let xs: Vec<f64> = results
                    .iter()
                    .filter_map(|r| r.case.sfd_clearance_mm)
                    .collect();
                let (lo, hi) = xs
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                series.push(Series {
                    label: "no damper (soft support)".into(),
                    points: vec![(lo, soft), (hi, soft)],
                    mark: Mark::Reference,
                    color: 0,
                });
            }
            for s in &mut series {
                if s.mark == Mark::Line {
                    s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
                }
            }
            let dots: Vec<Series> = series
                .iter()
                .filter(|s| s.mark == Mark::Line)
                .map(|s| Series {
                    label: String::new(),
                    points: s.points.clone(),
                    mark: Mark::Dots,
                    color: s.color,
                })
                .collect();
            series.extend(dots);
            let chart = Chart {
                title: format!("{label} against damper clearance"),
                x_label: "damper land clearance (mm)".into(),
                y_label: label.to_string(),
                series,
                x_range: None,
                y_range: None,
            };
            let path = out.join(format!("{study}-{stem}.png"));
            chart.draw_png(&path, 1000, 620)?;
            written.push(path);
        }
    }
    let logs: Vec<PathBuf> = results.iter().map(|r| PathBuf::from(&r.log)).collect();
    written.extend(super::plot::compare_runs(&logs, out)?);
    Ok(written)
}
