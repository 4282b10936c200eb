//! `touchdown validate-reduced`: the reduced real-time model against the high-fidelity drop on
//! the same cases (the paper's soft and damper supports and the damper clearance sweep).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::drop::{positive_duration, support_name};
use super::{CliError, in_parallel, job_count, print_stdout};
use crate::config::{BallDynamics, MachineConfig, SupportKind};
use crate::sim::drop::DropSummary;
use crate::sim::offline::{self, DropModel};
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
    /// Drops per case, at rotor angles at power loss spread evenly over a turn; the models'
    /// medians over them are compared (a drop's whirl-onset peak depends on that angle).
    #[arg(long, value_name = "K", default_value_t = DEFAULT_PHASES)]
    pub phases: usize,
    /// One JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Drops per case by default.
pub const DEFAULT_PHASES: usize = 8;

/// The drop phases of `--phases K`: 360° k / K for k < K.
fn phases(count: usize) -> Result<Vec<f64>, CliError> {
    if !(1..=360).contains(&count) {
        return Err(CliError::Usage {
            option: "--phases",
            reason: format!("must be 1 to 360, got {count}"),
        });
    }
    Ok((0..count)
        .map(|k| 360.0 * k as f64 / count as f64)
        .collect())
}

/// One case.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Case {
    label: String,
    support: SupportKind,
    sfd_clearance_mm: Option<f64>,
}

/// One drop of a case, at one rotor angle at power loss, through both models.
#[derive(Debug, Clone, Serialize)]
struct PhasedDrop {
    /// The rotor's angle at power loss: every unbalance turned by this from the configuration.
    phase_deg: f64,
    high_fidelity: Figures,
    reduced: Figures,
    reduced_steps: u64,
    reduced_substeps: u64,
    high_fidelity_wall_s: f64,
    reduced_wall_s: f64,
}

/// A case's drops in both models and the agreement of their medians.
#[derive(Debug, Clone, Serialize)]
struct Comparison {
    #[serde(flatten)]
    case: Case,
    high_fidelity: Ensemble,
    reduced: Ensemble,
    /// (reduced − high fidelity) / high fidelity, of the medians.
    contact_force_error: f64,
    penetration_error: f64,
    /// Reduced over high-fidelity median drops to failure (1 when neither is damaged, null when
    /// only one is).
    life_ratio: Option<f64>,
    same_whirl_verdict: bool,
    pass: bool,
    reduced_steps: u64,
    reduced_substeps: u64,
    high_fidelity_wall_s: f64,
    reduced_wall_s: f64,
    drops: Vec<PhasedDrop>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Figures {
    max_contact_force_n: f64,
    max_penetration_um: f64,
    backward_whirl: bool,
    whirl_ratio: f64,
    first_contact_s: Option<f64>,
    /// The backward whirl's first full turn (none without one).
    whirl_onset_s: Option<f64>,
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
            whirl_onset_s: s.whirl_onset_s,
            drops_to_failure: s.drops_to_failure,
        }
    }
}

/// One model's drops of a case: the medians of the figures over the drop phases (a backward
/// whirl when more than half of the drops end in one), and the spread of the peaks.
#[derive(Debug, Clone, Copy, Serialize)]
struct Ensemble {
    #[serde(flatten)]
    median: Figures,
    /// Smallest and largest peak contact force over the drops.
    max_contact_force_n_range: [f64; 2],
    max_penetration_um_range: [f64; 2],
    /// Drops that end in a backward whirl.
    backward_whirl_drops: usize,
}

/// Median of the values (the mean of the middle two for an even count); `None` when empty.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

impl Ensemble {
    fn of<'a>(drops: impl Iterator<Item = &'a Figures> + Clone) -> Self {
        let collect = |f: fn(&Figures) -> Option<f64>| drops.clone().filter_map(f).collect();
        let range = |f: fn(&Figures) -> f64| {
            drops
                .clone()
                .map(f)
                .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], v| {
                    [lo.min(v), hi.max(v)]
                })
        };
        let count = drops.clone().count();
        let backward_whirl_drops = drops.clone().filter(|d| d.backward_whirl).count();
        let damaged = drops
            .clone()
            .filter(|d| d.drops_to_failure.is_some())
            .count();
        Self {
            median: Figures {
                max_contact_force_n: median(collect(|d| Some(d.max_contact_force_n)))
                    .unwrap_or(f64::NAN),
                max_penetration_um: median(collect(|d| Some(d.max_penetration_um)))
                    .unwrap_or(f64::NAN),
                backward_whirl: 2 * backward_whirl_drops > count,
                whirl_ratio: median(collect(|d| Some(d.whirl_ratio))).unwrap_or(f64::NAN),
                first_contact_s: median(collect(|d| d.first_contact_s)),
                whirl_onset_s: median(collect(|d| d.whirl_onset_s)),
                drops_to_failure: if 2 * damaged > count {
                    median(collect(|d| d.drops_to_failure))
                } else {
                    None
                },
            },
            max_contact_force_n_range: range(|d| d.max_contact_force_n),
            max_penetration_um_range: range(|d| d.max_penetration_um),
            backward_whirl_drops,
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

fn run_drop(
    config: &MachineConfig,
    drop: &crate::config::DropConfig,
    case: &Case,
    phase_deg: f64,
) -> Result<PhasedDrop, CliError> {
    let mut config = config.clone();
    let mut drop = drop.clone();
    drop.support = case.support;
    if let (Some(c), Some(sfd)) = (case.sfd_clearance_mm, config.sfd.as_mut()) {
        sfd.radial_clearance_m = c * 1e-3;
    }
    config.rotor.turn_unbalances(phase_deg);
    let started = Instant::now();
    let hf = offline::run_drop(&config, &drop, DropModel::HighFidelity, |_, _| true)?;
    let high_fidelity_wall_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let (reduced, run): (DropSummary, ReducedRun) =
        drop_summary(&config, &drop).map_err(|e| CliError::Usage {
            option: "validate-reduced",
            reason: format!("case {} at phase {phase_deg} deg: {e}", case.label),
        })?;
    Ok(PhasedDrop {
        phase_deg,
        high_fidelity: Figures::from(&hf),
        reduced: Figures::from(&reduced),
        reduced_steps: run.steps,
        reduced_substeps: run.substeps,
        high_fidelity_wall_s,
        reduced_wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The agreement of a case's drops: the models' medians against the tolerances.
fn compare(case: &Case, drops: Vec<PhasedDrop>) -> Comparison {
    let high_fidelity = Ensemble::of(drops.iter().map(|d| &d.high_fidelity));
    let reduced = Ensemble::of(drops.iter().map(|d| &d.reduced));
    let (h, r) = (&high_fidelity.median, &reduced.median);
    let error = |r: f64, h: f64| if h != 0.0 { (r - h) / h } else { f64::NAN };
    let contact_force_error = error(r.max_contact_force_n, h.max_contact_force_n);
    let penetration_error = error(r.max_penetration_um, h.max_penetration_um);
    let same_whirl_verdict = r.backward_whirl == h.backward_whirl;
    let life_ratio = match (r.drops_to_failure, h.drops_to_failure) {
        (Some(r), Some(h)) => Some(r / h),
        (None, None) => Some(1.0),
        _ => None,
    };
    let life_agrees = life_ratio.is_some_and(|r| (1.0 / LIFE_FACTOR..=LIFE_FACTOR).contains(&r));
    Comparison {
        case: case.clone(),
        contact_force_error,
        penetration_error,
        life_ratio,
        same_whirl_verdict,
        pass: contact_force_error.abs() <= FORCE_TOLERANCE
            && penetration_error.abs() <= PENETRATION_TOLERANCE
            && life_agrees
            && same_whirl_verdict,
        reduced_steps: drops.iter().map(|d| d.reduced_steps).sum(),
        reduced_substeps: drops.iter().map(|d| d.reduced_substeps).sum(),
        high_fidelity_wall_s: drops.iter().map(|d| d.high_fidelity_wall_s).sum(),
        reduced_wall_s: drops.iter().map(|d| d.reduced_wall_s).sum(),
        high_fidelity,
        reduced,
        drops,
    }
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
    let phases = phases(args.phases)?;
    let runs: Vec<(usize, f64)> = (0..cases.len())
        .flat_map(|i| phases.iter().map(move |&p| (i, p)))
        .collect();
    let jobs = job_count(args.jobs, runs.len());
    let results = in_parallel(&runs, jobs, |&(i, phase_deg)| {
        run_drop(&config, &drop, &cases[i], phase_deg)
    });
    let mut drops: Vec<Vec<PhasedDrop>> = cases.iter().map(|_| Vec::new()).collect();
    for (&(i, phase_deg), r) in runs.iter().zip(results) {
        let case = &cases[i];
        match r {
            Some(Ok(d)) => drops[i].push(d),
            Some(Err(e)) => return Err(e),
            None => {
                return Err(CliError::Usage {
                    option: "validate-reduced",
                    reason: format!("case {} at phase {phase_deg} deg did not run", case.label),
                });
            }
        }
    }
    let done: Vec<Comparison> = cases
        .iter()
        .zip(drops)
        .map(|(case, d)| compare(case, d))
        .collect();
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
        if drop.balls == BallDynamics::QuasiStatic {
            let _ = writeln!(
                t,
                "the high-fidelity balls quasi-static ([drop] balls), their mass on the outer race\n"
            );
        }
        let _ = writeln!(
            t,
            "| case | support | peak force HF / reduced (N) | range HF; reduced (N) | error | penetration HF / reduced (um) | error | drops to failure HF / reduced | backward whirl HF / reduced (drops) | verdict |"
        );
        let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|");
        for c in &done {
            let (h, r) = (&c.high_fidelity, &c.reduced);
            let life = |d: Option<f64>| d.map_or("none".to_string(), |d| format!("{d:.3e}"));
            let range = |e: &Ensemble| {
                let [lo, hi] = e.max_contact_force_n_range;
                format!("{lo:.0}-{hi:.0}")
            };
            let _ = writeln!(
                t,
                "| {} | {} | {:.0} / {:.0} | {}; {} | {:+.1}% | {:.1} / {:.1} | {:+.1}% | {} / {} | {} / {} of {} | {} |",
                c.case.label,
                support_name(c.case.support),
                h.median.max_contact_force_n,
                r.median.max_contact_force_n,
                range(h),
                range(r),
                c.contact_force_error * 100.0,
                h.median.max_penetration_um,
                r.median.max_penetration_um,
                c.penetration_error * 100.0,
                life(h.median.drops_to_failure),
                life(r.median.drops_to_failure),
                h.backward_whirl_drops,
                r.backward_whirl_drops,
                c.drops.len(),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn drop_with(force_n: f64, whirl: bool, life: Option<f64>) -> Figures {
        Figures {
            max_contact_force_n: force_n,
            max_penetration_um: force_n / 200.0,
            backward_whirl: whirl,
            whirl_ratio: if whirl { -0.4 } else { 0.0 },
            first_contact_s: Some(7.8e-3),
            whirl_onset_s: whirl.then_some(0.05),
            drops_to_failure: life,
        }
    }

    #[test]
    fn phases_spread_evenly_over_a_turn() {
        assert_eq!(phases(1).ok(), Some(vec![0.0]));
        assert_eq!(phases(4).ok(), Some(vec![0.0, 90.0, 180.0, 270.0]));
        assert_eq!(phases(8).map(|p| p[7]).ok(), Some(315.0));
        for bad in [0, 361] {
            assert!(
                matches!(
                    phases(bad),
                    Err(CliError::Usage {
                        option: "--phases",
                        ..
                    })
                ),
                "{bad}"
            );
        }
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(vec![]), None);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }

    /// The medians, not one drop, carry the verdict; the verdict on whirl is the majority's and a
    /// tie is not a majority.
    #[test]
    fn ensemble_takes_medians_ranges_and_the_majority() {
        let drops = [
            drop_with(40e3, true, Some(10.0)),
            drop_with(30e3, true, Some(20.0)),
            drop_with(80e3, false, Some(2.0)),
            drop_with(35e3, true, None),
        ];
        let e = Ensemble::of(drops.iter());
        assert_eq!(e.median.max_contact_force_n, 37.5e3);
        assert_eq!(e.median.max_penetration_um, 187.5);
        assert_eq!(e.max_contact_force_n_range, [30e3, 80e3]);
        assert_eq!(e.backward_whirl_drops, 3);
        assert!(e.median.backward_whirl);
        assert_eq!(e.median.drops_to_failure, Some(10.0));
        let tie = Ensemble::of(drops[1..3].iter());
        assert!(!tie.median.backward_whirl);
        let undamaged = Ensemble::of(drops[3..].iter());
        assert_eq!(undamaged.median.drops_to_failure, None);
    }

    /// A case passes on its medians even when one drop's peak is far off, and fails when the
    /// medians are.
    #[test]
    fn comparison_judges_the_medians() {
        let case = Case {
            label: "sfd-test".into(),
            support: SupportKind::Sfd,
            sfd_clearance_mm: Some(0.2),
        };
        let drop = |phase_deg: f64, hf: f64, reduced: f64| PhasedDrop {
            phase_deg,
            high_fidelity: drop_with(hf, true, Some(100.0)),
            reduced: drop_with(reduced, true, Some(110.0)),
            reduced_steps: 10,
            reduced_substeps: 20,
            high_fidelity_wall_s: 1.0,
            reduced_wall_s: 0.1,
        };
        let c = compare(
            &case,
            vec![
                drop(0.0, 30e3, 60e3),
                drop(120.0, 32e3, 31e3),
                drop(240.0, 34e3, 33e3),
            ],
        );
        assert!((c.contact_force_error - (33e3 - 32e3) / 32e3).abs() < 1e-12);
        assert!(c.pass);
        assert_eq!(c.reduced_steps, 30);
        let c = compare(
            &case,
            vec![
                drop(0.0, 30e3, 60e3),
                drop(120.0, 32e3, 45e3),
                drop(240.0, 34e3, 33e3),
            ],
        );
        assert!((c.contact_force_error - (45e3 - 32e3) / 32e3).abs() < 1e-12);
        assert!(!c.pass);
    }
}
