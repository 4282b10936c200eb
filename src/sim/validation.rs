//! The reduced real-time model against the high-fidelity drop: the cases (the paper's supports
//! and damper clearances), each dropped at several rotor angles at power loss, the figures
//! compared, the ensembles' medians and spreads, and the tolerances they are held to.
//! `touchdown validate-reduced` runs it; `study` shares its clearances.

use std::time::Instant;

use serde::Serialize;

use crate::config::overrides::{Override, OverrideError};
use crate::config::{MachineConfig, SupportKind};
use crate::sim::offline::{DropModel, OfflineDropError, ReducedRun, reduced_drop, run_drop};
use crate::sim::trace::DropSummary;

/// Peak contact force: reduced within this fraction of the high-fidelity value.
pub const FORCE_TOLERANCE: f64 = 0.15;
/// Largest penetration: reduced within this fraction.
pub const PENETRATION_TOLERANCE: f64 = 0.10;
/// Inner-race life in drops (eq. 58): reduced within this factor either way. Life goes as
/// Δτ^-m with Δτ ∝ Q^(1/3) (eq. 52-55; m = 10 for [`crate::model::fatigue::SnCurve::AISI_52100_SHEAR`]),
/// so the force tolerance allows 1.15^(10/3) = 1.59.
pub const LIFE_FACTOR: f64 = 1.6;

/// The damper clearances of the paper's sections 9-10, in mm.
pub const PAPER_CLEARANCES_MM: [f64; 4] = [0.127, 0.1905, 0.254, 0.381];

/// Drops per case by default.
pub const DEFAULT_PHASES: usize = 8;

/// Why a validation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
    /// A phase count out of range.
    #[error("must be 1 to 360, got {count}")]
    Phases {
        /// The count asked for.
        count: usize,
    },
    /// The configuration has no `[drop]` section.
    #[error("the configuration has no [drop] section")]
    NoDrop,
    /// A case's configuration is invalid.
    #[error(transparent)]
    Override(#[from] OverrideError),
    /// A drop of a case failed.
    #[error("case {case} at phase {phase_deg} deg: {cause}")]
    Drop {
        /// The case.
        case: String,
        /// The drop's phase.
        phase_deg: f64,
        /// What failed.
        cause: Box<OfflineDropError>,
    },
}

/// Which cases to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

/// The drop phases of `count` drops a case: 360° k / count for k < count.
pub fn phases(count: usize) -> Result<Vec<f64>, ValidationError> {
    if !(1..=360).contains(&count) {
        return Err(ValidationError::Phases { count });
    }
    Ok((0..count)
        .map(|k| 360.0 * k as f64 / count as f64)
        .collect())
}

/// One case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Its name in tables and logs (`soft`, `sfd-0.127mm`).
    pub label: String,
    /// The outer race's support.
    pub support: SupportKind,
    /// The damper clearance, where the case sets one.
    pub sfd_clearance_mm: Option<f64>,
}

/// One drop of a case, at one rotor angle at power loss, through both models.
#[derive(Debug, Clone, Serialize)]
pub struct PhasedDrop {
    /// The rotor's angle at power loss: every unbalance turned by this from the configuration.
    pub phase_deg: f64,
    /// The high-fidelity drop's figures.
    pub high_fidelity: Figures,
    /// The reduced drop's figures.
    pub reduced: Figures,
    /// The reduced drop's steps.
    pub reduced_steps: u64,
    /// Its contact substeps over all steps.
    pub reduced_substeps: u64,
    /// Wall time of the high-fidelity drop.
    pub high_fidelity_wall_s: f64,
    /// Wall time of the reduced drop.
    pub reduced_wall_s: f64,
}

/// A case's drops in both models and the agreement of their medians.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The case.
    #[serde(flatten)]
    pub case: Case,
    /// The high-fidelity drops' ensemble.
    pub high_fidelity: Ensemble,
    /// The reduced drops' ensemble.
    pub reduced: Ensemble,
    /// (reduced − high fidelity) / high fidelity, of the medians.
    pub contact_force_error: f64,
    /// The same of the largest penetration.
    pub penetration_error: f64,
    /// Reduced over high-fidelity median drops to failure (1 when neither is damaged, null when
    /// only one is).
    pub life_ratio: Option<f64>,
    /// Both models' majorities agree on backward whirl.
    pub same_whirl_verdict: bool,
    /// Every figure within its tolerance.
    pub pass: bool,
    /// The reduced drops' steps, over all drops.
    pub reduced_steps: u64,
    /// Their contact substeps.
    pub reduced_substeps: u64,
    /// Wall time of the high-fidelity drops.
    pub high_fidelity_wall_s: f64,
    /// Wall time of the reduced drops.
    pub reduced_wall_s: f64,
    /// Each drop.
    pub drops: Vec<PhasedDrop>,
}

/// The figures of one drop that the models are compared on.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Figures {
    /// Peak rotor–inner-race contact force.
    pub max_contact_force_n: f64,
    /// Largest penetration of the journal past its clearance.
    pub max_penetration_um: f64,
    /// The drop ends in backward whirl.
    pub backward_whirl: bool,
    /// The whirl's angular speed over the spin's, over the judged window.
    pub whirl_ratio: f64,
    /// The first contact at either bearing.
    pub first_contact_s: Option<f64>,
    /// The backward whirl's first full turn (none without one).
    pub whirl_onset_s: Option<f64>,
    /// Inner-race life in drops like this one (eq. 58), the weaker race's.
    pub drops_to_failure: Option<f64>,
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
pub struct Ensemble {
    /// The medians (a backward whirl and a life where more than half of the drops have one).
    #[serde(flatten)]
    pub median: Figures,
    /// Smallest and largest peak contact force over the drops.
    pub max_contact_force_n_range: [f64; 2],
    /// Smallest and largest penetration over the drops.
    pub max_penetration_um_range: [f64; 2],
    /// Drops that end in a backward whirl.
    pub backward_whirl_drops: usize,
}

/// Median of the values (the mean of the middle two for an even count); `None` when empty.
pub fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

impl Ensemble {
    /// The ensemble of one model's drops.
    pub fn of<'a>(drops: impl Iterator<Item = &'a Figures> + Clone) -> Self {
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

/// The cases of `set` on `config` (the damper's at its configured clearance and at the paper's).
pub fn cases(set: CaseSet, config: &MachineConfig) -> Vec<Case> {
    let plain = |support: SupportKind| Case {
        label: support.name().into(),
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
        CaseSet::Clearance => PAPER_CLEARANCES_MM.iter().map(|&c| sfd(c)).collect(),
        CaseSet::All => {
            let mut all = vec![plain(SupportKind::Fixed), soft];
            all.extend(nominal.map(sfd));
            all.extend(
                PAPER_CLEARANCES_MM
                    .iter()
                    .filter(|&&c| nominal.is_none_or(|n| (n - c).abs() > 1e-9))
                    .map(|&c| sfd(c)),
            );
            all
        }
    }
}

/// The case's configuration: `config` with the case's support and clearance, validated.
pub fn case_config(config: &MachineConfig, case: &Case) -> Result<MachineConfig, OverrideError> {
    let origin = format!("case {}", case.label);
    let mut overrides = vec![Override::new(&origin, "drop.support", &case.support)?];
    if let Some(c) = case.sfd_clearance_mm.filter(|_| config.sfd.is_some()) {
        overrides.push(Override::new(
            &origin,
            "sfd.radial_clearance_m",
            &(c * 1e-3),
        )?);
    }
    config.overridden(&overrides)
}

/// One drop of a case (`config` from [`case_config`]) in both models, at `phase_deg`.
pub fn run_phased_drop(
    config: &MachineConfig,
    case: &Case,
    phase_deg: f64,
) -> Result<PhasedDrop, ValidationError> {
    let failed = |cause| ValidationError::Drop {
        case: case.label.clone(),
        phase_deg,
        cause: Box::new(cause),
    };
    let mut config = config.clone();
    let drop = config.drop.clone().ok_or(ValidationError::NoDrop)?;
    config.rotor.turn_unbalances(phase_deg);
    let started = Instant::now();
    let hf = run_drop(&config, &drop, DropModel::HighFidelity, |_, _| true).map_err(failed)?;
    let high_fidelity_wall_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let (reduced, run): (DropSummary, ReducedRun) = reduced_drop(&config, &drop).map_err(failed)?;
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
pub fn compare(case: &Case, drops: Vec<PhasedDrop>) -> Comparison {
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
                matches!(phases(bad), Err(ValidationError::Phases { count }) if count == bad),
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
