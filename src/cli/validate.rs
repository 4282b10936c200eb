//! `touchdown validate-reduced`: the reduced real-time model against the high-fidelity drop on
//! the same cases ([`crate::sim::validation`]), in parallel, as a table or JSON.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::drop::drops_of;
use super::{CliError, in_parallel, job_count, print_stdout};
use crate::config::{BallDynamics, MachineConfig, RtConfig, SupportKind};
use crate::sim::ensemble::{DEFAULT_ANGLES, Ensemble, Figures, angles_deg};
use crate::sim::validation::{
    CaseSet, Comparison, FORCE_TOLERANCE, LIFE_FACTOR, PENETRATION_TOLERANCE, PhasedDrop,
    ValidationError, case_config, cases, compare, random_cases, run_phased_drop,
};

/// Which cases to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CasesArg {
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

impl From<CasesArg> for CaseSet {
    fn from(c: CasesArg) -> Self {
        match c {
            CasesArg::All => CaseSet::All,
            CasesArg::Fixed => CaseSet::Fixed,
            CasesArg::Soft => CaseSet::Soft,
            CasesArg::Sfd => CaseSet::Sfd,
            CasesArg::Clearance => CaseSet::Clearance,
        }
    }
}

/// Arguments of `touchdown validate-reduced`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Machine configuration (TOML); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Which of the paper's cases (default: all, or none with --random).
    #[arg(long, value_enum)]
    pub cases: Option<CasesArg>,
    /// Also N cases drawn at random: any support, damper clearance 0.1-0.5 mm, damper oil
    /// 0.003-3.15 Pa·s, bearing oil 1-20 cSt, drop speed 10,000-20,000 rpm.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub random: usize,
    /// Seed of the --random draw: the same seed draws the same cases.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Simulated time of each drop; default: drop.duration_s.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Drops per case, at rotor angles at power loss spread evenly over a turn; the models'
    /// medians over them are compared (a drop's whirl-onset peak depends on that angle).
    #[arg(long, value_name = "K", default_value_t = DEFAULT_ANGLES)]
    pub phases: usize,
    /// A report of an earlier `validate-reduced --json`: where a case's configuration (but its
    /// name and [rt] section) and rotor angle match one of its drops, that drop's high-fidelity
    /// figures are reused and only the reduced model runs. Made by the same version of the
    /// high fidelity, it gives the same verdicts in a fraction of the time.
    #[arg(long, value_name = "REPORT.json")]
    pub reference: Option<PathBuf>,
    /// One JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// What a case's high-fidelity drops depend on: its configuration but its name and the
/// real-time section, as FNV-1a 64 of its JSON.
fn high_fidelity_key(config: &MachineConfig) -> String {
    let mut c = config.clone();
    c.name.clear();
    c.rt = RtConfig::default();
    let json = serde_json::to_string(&c).unwrap_or_default();
    format!("{:016x}", crate::sweep::fnv1a_64(json.as_bytes()))
}

/// The high-fidelity drops of a reference report by case key and rotor angle (its bits).
type ReferenceDrops = HashMap<(String, u64), (Figures, f64)>;

/// Reads the high-fidelity drops of a `validate-reduced --json` report.
fn read_reference(path: &Path) -> Result<ReferenceDrops, CliError> {
    let text = std::fs::read_to_string(path).map_err(|cause| CliError::Read {
        path: path.to_path_buf(),
        cause,
    })?;
    let bad = |reason: String| CliError::Usage {
        option: "--reference",
        reason: format!("{}: {reason}", path.display()),
    };
    let report: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let cases = report["cases"]
        .as_array()
        .ok_or_else(|| bad("no \"cases\" array: not a validate-reduced --json report".into()))?;
    let mut drops = ReferenceDrops::new();
    for (k, case) in cases.iter().enumerate() {
        let Some(key) = case["high_fidelity_key"].as_str() else {
            return Err(bad(format!("case {k} has no high_fidelity_key")));
        };
        for (d, drop) in case["drops"].as_array().into_iter().flatten().enumerate() {
            let at = |field: &str| format!("case {k} ({key}), drop {d}: {field}");
            let phase_deg = drop["phase_deg"]
                .as_f64()
                .ok_or_else(|| bad(at("no phase_deg")))?;
            let figures: Figures = serde_json::from_value(drop["high_fidelity"].clone())
                .map_err(|e| bad(at(&format!("high_fidelity: {e}"))))?;
            let wall_s = drop["high_fidelity_wall_s"].as_f64().unwrap_or(0.0);
            drops.insert((key.to_string(), phase_deg.to_bits()), (figures, wall_s));
        }
    }
    Ok(drops)
}

/// Runs `touchdown validate-reduced`; exits 1 when a case disagrees.
pub fn run(args: &ValidateArgs) -> Result<(), CliError> {
    let (config, drop) = drops_of(args.config.as_deref(), args.duration_s)?;
    let mut cases = match (args.cases, args.random) {
        (Some(set), _) => cases(set.into(), &config),
        (None, 0) => cases(CaseSet::All, &config),
        (None, _) => Vec::new(),
    };
    cases.extend(random_cases(args.random, args.seed));
    if cases.is_empty()
        || (cases.iter().any(|c| c.support == SupportKind::Sfd) && config.sfd.is_none())
    {
        return Err(CliError::Usage {
            option: "--cases",
            reason: "these cases need an [sfd] section in the configuration".into(),
        });
    }
    let phases = angles_deg(args.phases).map_err(|e| CliError::Usage {
        option: "--phases",
        reason: e.to_string(),
    })?;
    let case_configs = cases
        .iter()
        .map(|c| case_config(&config, c))
        .collect::<Result<Vec<_>, _>>()?;
    let keys: Vec<String> = case_configs.iter().map(high_fidelity_key).collect();
    let reference = match &args.reference {
        Some(path) => read_reference(path)?,
        None => ReferenceDrops::new(),
    };
    let runs: Vec<(usize, f64)> = (0..cases.len())
        .flat_map(|i| phases.iter().map(move |&p| (i, p)))
        .collect();
    let jobs = job_count(args.jobs, runs.len());
    let results = in_parallel(&runs, jobs, |&(i, phase_deg)| {
        let given = reference
            .get(&(keys[i].clone(), phase_deg.to_bits()))
            .copied();
        run_phased_drop(&case_configs[i], &cases[i], phase_deg, given)
    });
    let mut drops: Vec<Vec<PhasedDrop>> = cases.iter().map(|_| Vec::new()).collect();
    for (&(i, phase_deg), r) in runs.iter().zip(results) {
        let case = &cases[i];
        match r {
            Some(Ok(d)) => drops[i].push(d),
            Some(Err(e)) => {
                return Err(CliError::Case {
                    command: "validate-reduced",
                    case: format!("{} at phase {phase_deg} deg", case.label),
                    reason: match e {
                        ValidationError::Drop { cause, .. } => cause.to_string(),
                        other => other.to_string(),
                    },
                });
            }
            None => {
                return Err(CliError::Case {
                    command: "validate-reduced",
                    case: format!("{} at phase {phase_deg} deg", case.label),
                    reason: "did not run".into(),
                });
            }
        }
    }
    let done: Vec<Comparison> = cases
        .iter()
        .zip(drops)
        .zip(&keys)
        .map(|((case, d), key)| Comparison {
            high_fidelity_key: key.clone(),
            ..compare(case, d)
        })
        .collect();
    let reused = done
        .iter()
        .flat_map(|c| &c.drops)
        .filter(|d| d.high_fidelity_reused)
        .count();
    let pass = done.iter().all(|c| c.pass);
    if args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            machine: &'a str,
            duration_s: f64,
            force_tolerance: f64,
            penetration_tolerance: f64,
            life_factor: f64,
            phases: usize,
            random_cases: usize,
            seed: u64,
            high_fidelity_drops_reused: usize,
            high_fidelity_balls: BallDynamics,
            pass: bool,
            cases: &'a [Comparison],
        }
        let report = Report {
            machine: &config.name,
            duration_s: drop.duration_s,
            force_tolerance: FORCE_TOLERANCE,
            penetration_tolerance: PENETRATION_TOLERANCE,
            life_factor: LIFE_FACTOR,
            phases: phases.len(),
            random_cases: args.random,
            seed: args.seed,
            high_fidelity_drops_reused: reused,
            high_fidelity_balls: drop.balls,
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
            "reduced model against the high-fidelity drop: {}, {:.2} s drops at {} rotor angle(s) at power loss per case, medians compared (tolerances: force {:.0}%, penetration {:.0}%, life in drops within a factor {LIFE_FACTOR}, same whirl verdict)\n",
            config.name,
            drop.duration_s,
            phases.len(),
            FORCE_TOLERANCE * 100.0,
            PENETRATION_TOLERANCE * 100.0
        );
        if let Some(path) = &args.reference {
            let _ = writeln!(
                t,
                "high-fidelity drops reused from {}: {reused} of {}\n",
                path.display(),
                runs.len()
            );
        }
        if drop.balls == BallDynamics::QuasiStatic {
            let _ = writeln!(
                t,
                "the high-fidelity balls quasi-static ([drop] balls), their mass on the outer race\n"
            );
        }
        let _ = writeln!(
            t,
            "each figure the median [smallest–largest] over the angles\n\n| case | support | peak force HF; reduced (N) | error | penetration HF; reduced (um) | error | drops to failure HF / reduced | backward whirl HF / reduced (drops) | whirl ratio HF; reduced | verdict |"
        );
        let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|");
        for c in &done {
            let (h, r) = (&c.high_fidelity, &c.reduced);
            let life = |d: Option<f64>| d.map_or("none".to_string(), |d| format!("{d:.3e}"));
            let force = |e: &Ensemble| {
                Ensemble::cell(e.median.max_contact_force_n, e.max_contact_force_n_range, 0)
            };
            let penetration = |e: &Ensemble| {
                Ensemble::cell(e.median.max_penetration_um, e.max_penetration_um_range, 1)
            };
            let ratio = |e: &Ensemble| Ensemble::cell(e.median.whirl_ratio, e.whirl_ratio_range, 3);
            let _ = writeln!(
                t,
                "| {} | {} | {}; {} | {:+.1}% | {}; {} | {:+.1}% | {} / {} | {} / {} | {}; {} | {} |",
                c.case.label,
                c.case.support.name(),
                force(h),
                force(r),
                c.contact_force_error * 100.0,
                penetration(h),
                penetration(r),
                c.penetration_error * 100.0,
                life(h.median.drops_to_failure),
                life(r.median.drops_to_failure),
                h.whirl_cell(),
                r.whirl_cell(),
                ratio(h),
                ratio(r),
                if c.pass { "agrees" } else { "DISAGREES" }
            );
        }
        for c in done.iter().filter(|c| c.reduced_failures > 0) {
            let others = if c.reduced_failures == c.drops.len() {
                "no figures"
            } else {
                "its figures are of the others"
            };
            let _ = writeln!(
                t,
                "\n{}: the reduced drop failed at {} of {} angles, {others}:",
                c.case.label,
                c.reduced_failures,
                c.drops.len()
            );
            for d in &c.drops {
                if let Some(why) = &d.reduced_failure {
                    let _ = writeln!(t, "- at {} deg: {why}", d.phase_deg);
                }
            }
        }
        let drawn: Vec<&Comparison> = done
            .iter()
            .filter(|c| !c.case.settings().is_empty())
            .collect();
        if !drawn.is_empty() {
            let _ = writeln!(t, "\nwhat each case sets beyond its support:\n");
            for c in drawn {
                let _ = writeln!(t, "- {}: {}", c.case.label, c.case.settings());
            }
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
