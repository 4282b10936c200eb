//! `touchdown study NAME`: the paper's design studies (sections 8-10), cases in parallel.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::drop::{drops_of, run_logged};
use super::{CliError, in_parallel, job_count, print_stdout};
use crate::config::overrides::Override;
use crate::config::{MachineConfig, SupportKind};
use crate::plot::{Chart, Mark, Series};
use crate::sim::trace::DropSummary;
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

/// One case's outcome.
#[derive(Debug, Clone, Serialize)]
struct CaseResult {
    #[serde(flatten)]
    case: Case,
    log: String,
    #[serde(flatten)]
    summary: DropSummary,
    wall_time_s: f64,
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
    let case_configs = cases
        .iter()
        .map(|c| case_config(&config, c))
        .collect::<Result<Vec<_>, _>>()?;
    let jobs = job_count(args.jobs, cases.len());
    let study = format!("{:?}", args.name).to_lowercase();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("study-{study}")));
    std::fs::create_dir_all(&out).map_err(|cause| CliError::Write {
        path: out.clone(),
        cause,
    })?;

    let total_us = (drop.duration_s * 1e6) as u64 * cases.len() as u64;
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total_us / 1000);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} study [{bar:40}] {pos}/{len} ms simulated over all cases, {elapsed} (eta {eta})")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let done_us = AtomicU64::new(0);
    let indices: Vec<usize> = (0..cases.len()).collect();
    let results = in_parallel(&indices, jobs, |&i| {
        run_case(&case_configs[i], &cases[i], &out, |dt_us| {
            let now = done_us.fetch_add(dt_us, Ordering::Relaxed) + dt_us;
            if let Some(bar) = &progress {
                bar.set_position(now / 1000);
            }
        })
    });
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let mut done = Vec::new();
    for (case, r) in cases.iter().zip(results) {
        match r {
            Some(Ok(r)) => done.push(r),
            Some(Err(e)) => {
                return Err(CliError::Case {
                    command: "study",
                    case: case.label.clone(),
                    reason: e.to_string(),
                });
            }
            None => {
                return Err(CliError::Case {
                    command: "study",
                    case: case.label.clone(),
                    reason: "did not run".into(),
                });
            }
        }
    }
    let plots = draw(&study, &done, &out)?;
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            study: &'a str,
            machine: &'a str,
            duration_s: f64,
            cases: &'a [CaseResult],
            plots: Vec<String>,
        }
        let report = Report {
            study: &study,
            machine: &config.name,
            duration_s: drop.duration_s,
            cases: &done,
            plots: plots.iter().map(|p| p.display().to_string()).collect(),
        };
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        return print_stdout(&s);
    }
    let mut t = String::new();
    let _ = writeln!(
        t,
        "study {study}: {}, {} cases of {:.2} s, {jobs} at a time\n",
        config.name,
        done.len(),
        drop.duration_s
    );
    let _ = writeln!(
        t,
        "| case | max penetration (um) | max contact force (N) | backward whirl | whirl ratio | max ball temp rise (C) | drops to failure | wall (s) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
    for r in &done {
        let s = &r.summary;
        let life = s
            .drops_to_failure
            .map_or_else(|| "no damage".to_string(), |d| format!("{d:.3e}"));
        let _ = writeln!(
            t,
            "| {} | {:.1} | {:.0} | {} | {:.3} | {:.2} | {life} | {:.1} |",
            r.case.label,
            s.max_penetration_um,
            s.max_contact_force_n,
            if s.backward_whirl { "yes" } else { "no" },
            s.whirl_ratio,
            s.max_ball_temp_rise_c,
            r.wall_time_s
        );
    }
    let _ = writeln!(t);
    for p in plots {
        let _ = writeln!(t, "{}", p.display());
    }
    print_stdout(&t)
}

/// `config` with the case's support and clearance, validated.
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
    Ok(config.overridden(&overrides)?)
}

fn run_case(
    config: &MachineConfig,
    case: &Case,
    out: &Path,
    mut progress_us: impl FnMut(u64),
) -> Result<CaseResult, CliError> {
    let options = config.drop.clone().ok_or(CliError::Usage {
        option: "--config",
        reason: "the file has no [drop] section".into(),
    })?;
    let log = out.join(format!("{}.mcap", case.label));
    let mut last_us = 0u64;
    let (summary, wall_time_s) = run_logged(
        config,
        &options,
        case.fluid_inertia,
        crate::sim::offline::DropModel::HighFidelity,
        &log,
        |t| {
            let now = (t * 1e6) as u64;
            progress_us(now.saturating_sub(last_us));
            last_us = now;
        },
    )?;
    Ok(CaseResult {
        case: case.clone(),
        log: log.display().to_string(),
        summary,
        wall_time_s,
    })
}

/// The paper's comparison plots: each figure over the cases (against clearance where the study
/// sweeps it).
fn draw(study: &str, results: &[CaseResult], out: &Path) -> Result<Vec<PathBuf>, CliError> {
    let mut written = Vec::new();
    let by_clearance =
        |inertia: bool, value: &dyn Fn(&DropSummary) -> Option<f64>| -> Vec<(f64, f64)> {
            results
                .iter()
                .filter(|r| r.case.fluid_inertia == inertia)
                .filter_map(|r| Some((r.case.sfd_clearance_mm?, value(&r.summary)?)))
                .collect()
        };
    type Figure<'a> = (&'a str, &'a str, Box<dyn Fn(&DropSummary) -> Option<f64>>);
    let figures: [Figure; 4] = [
        (
            "max-penetration",
            "max penetration (um)",
            Box::new(|s| Some(s.max_penetration_um)),
        ),
        (
            "max-contact-force",
            "max contact force (N)",
            Box::new(|s| Some(s.max_contact_force_n)),
        ),
        (
            "max-ball-temp-rise",
            "max ball temperature rise (C)",
            Box::new(|s| Some(s.max_ball_temp_rise_c)),
        ),
        (
            "drops-to-failure",
            "log10 drops to failure",
            Box::new(|s| s.drops_to_failure.map(f64::log10)),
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
                .and_then(|r| value(&r.summary))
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
