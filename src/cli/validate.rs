//! `touchdown validate-reduced`: the reduced real-time model against the high-fidelity drop on
//! the same cases (the paper's soft and damper supports and the damper clearance sweep).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::drop::{film_for, positive_duration, support_name};
use super::{CliError, in_parallel, job_count, print_stdout};
use crate::config::{MachineConfig, SupportKind};
use crate::sim::drop::{DropSummary, DropSystem, simulate};
use crate::sim::reduced::{ReducedRun, drop_summary};

/// Peak contact force: reduced within this fraction of the high-fidelity value.
pub const FORCE_TOLERANCE: f64 = 0.15;
/// Largest penetration: reduced within this fraction.
pub const PENETRATION_TOLERANCE: f64 = 0.10;
/// Inner-race life in drops (eq. 58): reduced within this factor either way. Life goes as
/// Δτ^-m with Δτ ∝ Q^(1/3) (eq. 52-55; m = 10 for [`crate::model::fatigue::SnCurve::AISI_52100_SHEAR`]),
/// so the force tolerance allows 1.15^(10/3) = 1.59.
pub const LIFE_FACTOR: f64 = 1.6;

/// The damper clearances of the sweep (the paper's sections 9-10), in mm.
const CLEARANCES_MM: [f64; 4] = [0.127, 0.1905, 0.254, 0.381];

/// Which cases to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CaseSet {
    /// The fixed and soft supports, the damper, and the damper clearance sweep.
    All,
    /// The outer race fixed.
    Fixed,
    /// The squirrel cage alone.
    Soft,
    /// The damper at the configured clearance.
    Sfd,
    /// The damper clearance sweep.
    Clearance,
}

/// Arguments of `touchdown validate-reduced`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Machine configuration (TOML); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Which cases.
    #[arg(long, value_enum, default_value = "all")]
    pub cases: CaseSet,
    /// Simulated time of each drop; default: drop.duration_s.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// One JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One case.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Case {
    label: String,
    support: SupportKind,
    sfd_clearance_mm: Option<f64>,
}

/// A case's two summaries and the agreement.
#[derive(Debug, Clone, Serialize)]
struct Comparison {
    #[serde(flatten)]
    case: Case,
    high_fidelity: Figures,
    reduced: Figures,
    /// (reduced − high fidelity) / high fidelity.
    contact_force_error: f64,
    penetration_error: f64,
    /// Reduced over high-fidelity drops to failure (1 when neither is damaged, null when only
    /// one is).
    life_ratio: Option<f64>,
    same_whirl_verdict: bool,
    pass: bool,
    reduced_steps: u64,
    reduced_substeps: u64,
    high_fidelity_wall_s: f64,
    reduced_wall_s: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Figures {
    max_contact_force_n: f64,
    max_penetration_um: f64,
    backward_whirl: bool,
    whirl_ratio: f64,
    first_contact_s: Option<f64>,
    /// Inner-race life in drops like this one (eq. 58), the weaker race's.
    drops_to_failure: Option<f64>,
}

impl From<&DropSummary> for Figures {
    fn from(s: &DropSummary) -> Self {
        Self {
            max_contact_force_n: s.max_contact_force_n,
            max_penetration_um: s.max_penetration_um,
            backward_whirl: s.backward_whirl,
            whirl_ratio: s.whirl_ratio,
            first_contact_s: s.first_contact_s.iter().flatten().copied().reduce(f64::min),
            drops_to_failure: s.drops_to_failure,
        }
    }
}

fn cases(set: CaseSet, config: &MachineConfig) -> Vec<Case> {
    let plain = |support: SupportKind| Case {
        label: support_name(support).into(),
        support,
        sfd_clearance_mm: None,
    };
    let soft = plain(SupportKind::Soft);
    let nominal = config.sfd.as_ref().map(|s| s.radial_clearance_m * 1e3);
    let sfd = |c: f64| Case {
        label: format!("sfd-{c}mm"),
        support: SupportKind::Sfd,
        sfd_clearance_mm: Some(c),
    };
    match set {
        CaseSet::Fixed => vec![plain(SupportKind::Fixed)],
        CaseSet::Soft => vec![soft],
        CaseSet::Sfd => nominal.map(sfd).into_iter().collect(),
        CaseSet::Clearance => CLEARANCES_MM.iter().map(|&c| sfd(c)).collect(),
        CaseSet::All => {
            let mut all = vec![plain(SupportKind::Fixed), soft];
            all.extend(nominal.map(sfd));
            all.extend(
                CLEARANCES_MM
                    .iter()
                    .filter(|&&c| nominal.is_none_or(|n| (n - c).abs() > 1e-9))
                    .map(|&c| sfd(c)),
            );
            all
        }
    }
}

fn run_case(
    config: &MachineConfig,
    drop: &crate::config::DropConfig,
    case: &Case,
) -> Result<Comparison, CliError> {
    let mut config = config.clone();
    let mut drop = drop.clone();
    drop.support = case.support;
    if let (Some(c), Some(sfd)) = (case.sfd_clearance_mm, config.sfd.as_mut()) {
        sfd.radial_clearance_m = c * 1e-3;
    }
    let fluid_inertia = config.sfd.as_ref().is_some_and(|s| s.fluid_inertia);
    let started = Instant::now();
    let film = if case.support == SupportKind::Sfd {
        film_for(&config, fluid_inertia)?
    } else {
        None
    };
    let mut system = DropSystem::new(&config, &drop, film)?;
    let (hf, _) = simulate(&mut system, &drop, |_, _| true)?;
    let high_fidelity_wall_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let (reduced, run): (DropSummary, ReducedRun) =
        drop_summary(&config, &drop).map_err(|e| CliError::Usage {
            option: "validate-reduced",
            reason: format!("case {}: {e}", case.label),
        })?;
    let reduced_wall_s = started.elapsed().as_secs_f64();
    let error = |r: f64, h: f64| if h != 0.0 { (r - h) / h } else { f64::NAN };
    let contact_force_error = error(reduced.max_contact_force_n, hf.max_contact_force_n);
    let penetration_error = error(reduced.max_penetration_um, hf.max_penetration_um);
    let same_whirl_verdict = reduced.backward_whirl == hf.backward_whirl;
    let life_ratio = match (reduced.drops_to_failure, hf.drops_to_failure) {
        (Some(r), Some(h)) => Some(r / h),
        (None, None) => Some(1.0),
        _ => None,
    };
    let life_agrees = life_ratio.is_some_and(|r| (1.0 / LIFE_FACTOR..=LIFE_FACTOR).contains(&r));
    Ok(Comparison {
        case: case.clone(),
        high_fidelity: Figures::from(&hf),
        reduced: Figures::from(&reduced),
        contact_force_error,
        penetration_error,
        life_ratio,
        same_whirl_verdict,
        pass: contact_force_error.abs() <= FORCE_TOLERANCE
            && penetration_error.abs() <= PENETRATION_TOLERANCE
            && life_agrees
            && same_whirl_verdict,
        reduced_steps: run.steps,
        reduced_substeps: run.substeps,
        high_fidelity_wall_s,
        reduced_wall_s,
    })
}

/// Runs `touchdown validate-reduced`; exits 1 when a case disagrees.
pub fn run(args: &ValidateArgs) -> Result<(), CliError> {
    let config = MachineConfig::load_or_paper(args.config.as_deref())?;
    let mut drop = config.drop.clone().ok_or(CliError::Usage {
        option: "--config",
        reason: "the file has no [drop] section".into(),
    })?;
    if let Some(t) = args.duration_s {
        drop.duration_s = positive_duration(t)?;
    }
    let cases = cases(args.cases, &config);
    if cases.is_empty()
        || (cases.iter().any(|c| c.support == SupportKind::Sfd) && config.sfd.is_none())
    {
        return Err(CliError::Usage {
            option: "--cases",
            reason: "these cases need an [sfd] section in the configuration".into(),
        });
    }
    let jobs = job_count(args.jobs, cases.len());
    let results = in_parallel(&cases, jobs, |case| run_case(&config, &drop, case));
    let mut done = Vec::new();
    for (case, r) in cases.iter().zip(results) {
        match r {
            Some(Ok(c)) => done.push(c),
            Some(Err(e)) => return Err(e),
            None => {
                return Err(CliError::Usage {
                    option: "validate-reduced",
                    reason: format!("case {} did not run", case.label),
                });
            }
        }
    }
    let pass = done.iter().all(|c| c.pass);
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            machine: &'a str,
            duration_s: f64,
            force_tolerance: f64,
            penetration_tolerance: f64,
            life_factor: f64,
            pass: bool,
            cases: &'a [Comparison],
        }
        let report = Report {
            machine: &config.name,
            duration_s: drop.duration_s,
            force_tolerance: FORCE_TOLERANCE,
            penetration_tolerance: PENETRATION_TOLERANCE,
            life_factor: LIFE_FACTOR,
            pass,
            cases: &done,
        };
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        print_stdout(&s)?;
    } else {
        let mut t = String::new();
        let _ = writeln!(
            t,
            "reduced model against the high-fidelity drop: {}, {:.2} s drops (tolerances: force {:.0}%, penetration {:.0}%, life in drops within a factor {LIFE_FACTOR}, same whirl verdict)\n",
            config.name,
            drop.duration_s,
            FORCE_TOLERANCE * 100.0,
            PENETRATION_TOLERANCE * 100.0
        );
        let _ = writeln!(
            t,
            "| case | support | peak force HF / reduced (N) | error | penetration HF / reduced (um) | error | drops to failure HF / reduced | backward whirl HF / reduced | verdict |"
        );
        let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|");
        for c in &done {
            let yes = |b: bool| if b { "yes" } else { "no" };
            let life = |d: Option<f64>| d.map_or("none".to_string(), |d| format!("{d:.3e}"));
            let _ = writeln!(
                t,
                "| {} | {} | {:.0} / {:.0} | {:+.1}% | {:.1} / {:.1} | {:+.1}% | {} / {} | {} / {} | {} |",
                c.case.label,
                support_name(c.case.support),
                c.high_fidelity.max_contact_force_n,
                c.reduced.max_contact_force_n,
                c.contact_force_error * 100.0,
                c.high_fidelity.max_penetration_um,
                c.reduced.max_penetration_um,
                c.penetration_error * 100.0,
                life(c.high_fidelity.drops_to_failure),
                life(c.reduced.drops_to_failure),
                yes(c.high_fidelity.backward_whirl),
                yes(c.reduced.backward_whirl),
                if c.pass { "agrees" } else { "DISAGREES" }
            );
        }
        print_stdout(&t)?;
    }
    if pass {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "{} of {} cases disagree beyond the tolerances",
            done.iter().filter(|c| !c.pass).count(),
            done.len()
        )))
    }
}
