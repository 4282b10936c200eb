//! The reduced real-time model against the high-fidelity drop: the cases (the paper's supports
//! and damper clearances), each dropped at several rotor angles at power loss, the figures
//! compared, the ensembles' medians and spreads, and the tolerances they are held to.
//! `touchdown validate-reduced` runs it; `study` shares its clearances.

use std::time::Instant;

use serde::Serialize;

use crate::config::overrides::{Override, OverrideError};
use crate::config::{MachineConfig, SupportKind};
use crate::sim::ensemble::{Ensemble, Figures};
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

/// Why a validation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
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

/// One case: the configuration with these settings, the others as configured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Its name in tables and logs (`soft`, `sfd-0.127mm`, `random-3`).
    pub label: String,
    /// The outer race's support.
    pub support: SupportKind,
    /// The damper clearance, where the case sets one.
    pub sfd_clearance_mm: Option<f64>,
    /// The damper oil's viscosity, where the case sets one.
    pub sfd_viscosity_pa_s: Option<f64>,
    /// The bearing oil's kinematic viscosity (eq. 30), where the case sets one.
    pub lubricant_viscosity_cst: Option<f64>,
    /// The rotor's speed at power loss, where the case sets one.
    pub drop_speed_rpm: Option<f64>,
}

/// The ranges that [`random_cases`] draws from, over which the reduced model is held to the
/// high fidelity: damper clearance (uniform), damper viscosity and bearing oil (log-uniform:
/// each spans three and one decades), drop speed (uniform).
pub const RANDOM_CLEARANCE_MM: [f64; 2] = [0.1, 0.5];
/// Damper viscosity range, Pa·s: 3.1522 read as cP up to read as Pa·s.
pub const RANDOM_SFD_VISCOSITY_PA_S: [f64; 2] = [0.003, 3.15];
/// Bearing oil range, cSt.
pub const RANDOM_LUBRICANT_CST: [f64; 2] = [1.0, 20.0];
/// Drop speed range, rpm.
pub const RANDOM_DROP_SPEED_RPM: [f64; 2] = [10_000.0, 20_000.0];

/// `count` cases drawn with `seed`: a support uniformly of the three (fixed, soft, damper);
/// on the damper, a clearance and a viscosity; on every one, a bearing oil and a drop speed,
/// from the `RANDOM_*` ranges. The same seed draws the same cases on every machine.
pub fn random_cases(count: usize, seed: u64) -> Vec<Case> {
    let mut rng = crate::rng::SplitMix64::new(seed);
    let mut uniform = |[lo, hi]: [f64; 2]| lo + (hi - lo) * rng.next_unit();
    (0..count)
        .map(|k| {
            let support = match (3.0 * uniform([0.0, 1.0])) as usize {
                0 => SupportKind::Fixed,
                1 => SupportKind::Soft,
                _ => SupportKind::Sfd,
            };
            let log_uniform = |u: f64, [lo, hi]: [f64; 2]| lo * (hi / lo).powf(u);
            let (clearance, viscosity) = (
                uniform(RANDOM_CLEARANCE_MM),
                log_uniform(uniform([0.0, 1.0]), RANDOM_SFD_VISCOSITY_PA_S),
            );
            let damper = support == SupportKind::Sfd;
            Case {
                label: format!("random-{k}"),
                support,
                sfd_clearance_mm: damper.then_some(clearance),
                sfd_viscosity_pa_s: damper.then_some(viscosity),
                lubricant_viscosity_cst: Some(log_uniform(
                    uniform([0.0, 1.0]),
                    RANDOM_LUBRICANT_CST,
                )),
                drop_speed_rpm: Some(uniform(RANDOM_DROP_SPEED_RPM)),
            }
        })
        .collect()
}

impl Case {
    /// A case that sets the support alone.
    fn of_support(label: String, support: SupportKind) -> Self {
        Self {
            label,
            support,
            sfd_clearance_mm: None,
            sfd_viscosity_pa_s: None,
            lubricant_viscosity_cst: None,
            drop_speed_rpm: None,
        }
    }

    /// What the case sets beyond its support, as "clearance 0.254 mm, ...", or "".
    pub fn settings(&self) -> String {
        let mut parts = Vec::new();
        if let Some(c) = self.sfd_clearance_mm {
            parts.push(format!("clearance {c:.4} mm"));
        }
        if let Some(v) = self.sfd_viscosity_pa_s {
            parts.push(format!("damper oil {v:.4} Pa·s"));
        }
        if let Some(v) = self.lubricant_viscosity_cst {
            parts.push(format!("bearing oil {v:.2} cSt"));
        }
        if let Some(n) = self.drop_speed_rpm {
            parts.push(format!("{n:.0} rpm"));
        }
        parts.join(", ")
    }
}

/// One drop of a case, at one rotor angle at power loss, through both models.
#[derive(Debug, Clone, Serialize)]
pub struct PhasedDrop {
    /// The rotor's angle at power loss: every unbalance turned by this from the configuration.
    pub phase_deg: f64,
    /// The high-fidelity drop's figures.
    pub high_fidelity: Figures,
    /// The reduced drop's figures; none where it failed.
    pub reduced: Option<Figures>,
    /// Why the reduced drop failed (a runaway the step refused, with where and when): the case
    /// then disagrees, and the high-fidelity drop is kept.
    pub reduced_failure: Option<String>,
    /// The reduced drop's steps.
    pub reduced_steps: u64,
    /// Its contact substeps over all steps.
    pub reduced_substeps: u64,
    /// Wall time of the high-fidelity drop (of the reference's, when reused).
    pub high_fidelity_wall_s: f64,
    /// Wall time of the reduced drop.
    pub reduced_wall_s: f64,
    /// The high-fidelity figures came from a reference report, not from a drop of this run.
    pub high_fidelity_reused: bool,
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
    /// The reduced drops that failed (each drop's `reduced_failure` says why); the medians are
    /// of the others.
    pub reduced_failures: usize,
    /// Every reduced drop ran and every figure is within its tolerance.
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
    /// What the case's high-fidelity drops depend on, as the caller identifies it (empty when
    /// it does not): a later run may reuse them where it matches.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub high_fidelity_key: String,
}

/// The cases of `set` on `config` (the damper's at its configured clearance and at the paper's).
pub fn cases(set: CaseSet, config: &MachineConfig) -> Vec<Case> {
    let plain = |support: SupportKind| Case::of_support(support.name().into(), support);
    let soft = plain(SupportKind::Soft);
    let nominal = config.sfd.as_ref().map(|s| s.radial_clearance_m * 1e3);
    let sfd = |c: f64| Case {
        sfd_clearance_mm: Some(c),
        ..Case::of_support(format!("sfd-{c}mm"), SupportKind::Sfd)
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
    if config.sfd.is_some() {
        if let Some(c) = case.sfd_clearance_mm {
            overrides.push(Override::new(
                &origin,
                "sfd.radial_clearance_m",
                &(c * 1e-3),
            )?);
        }
        if let Some(v) = case.sfd_viscosity_pa_s {
            overrides.push(Override::new(&origin, "sfd.viscosity_pa_s", &v)?);
        }
    }
    if let Some(v) = case.lubricant_viscosity_cst {
        overrides.push(Override::new(
            &origin,
            "auxiliary_bearing.lubricant_viscosity_cst",
            &v,
        )?);
    }
    if let Some(n) = case.drop_speed_rpm {
        overrides.push(Override::new(&origin, "rotor.drop_speed_rpm", &n)?);
    }
    config.overridden(&overrides)
}

/// One drop of a case (`config` from [`case_config`]) in both models, at `phase_deg`; with
/// `reference` (a high-fidelity drop of the same case and angle, with its wall time), the
/// reduced model's alone, compared with it.
pub fn run_phased_drop(
    config: &MachineConfig,
    case: &Case,
    phase_deg: f64,
    reference: Option<(Figures, f64)>,
) -> Result<PhasedDrop, ValidationError> {
    let failed = |cause| ValidationError::Drop {
        case: case.label.clone(),
        phase_deg,
        cause: Box::new(cause),
    };
    let mut config = config.clone();
    let drop = config.drop.clone().ok_or(ValidationError::NoDrop)?;
    config.rotor.turn_unbalances(phase_deg);
    let (high_fidelity, high_fidelity_wall_s) = match reference {
        Some(given) => given,
        None => {
            let started = Instant::now();
            let hf =
                run_drop(&config, &drop, DropModel::HighFidelity, |_, _| true).map_err(failed)?;
            (Figures::from(&hf), started.elapsed().as_secs_f64())
        }
    };
    let started = Instant::now();
    let reduced: Result<(DropSummary, ReducedRun), OfflineDropError> = reduced_drop(&config, &drop);
    let (reduced_steps, reduced_substeps) = reduced
        .as_ref()
        .map_or((0, 0), |(_, run)| (run.steps, run.substeps));
    Ok(PhasedDrop {
        phase_deg,
        high_fidelity,
        reduced: reduced
            .as_ref()
            .ok()
            .map(|(summary, _)| Figures::from(summary)),
        reduced_failure: reduced.err().map(|e| e.to_string()),
        reduced_steps,
        reduced_substeps,
        high_fidelity_wall_s,
        reduced_wall_s: started.elapsed().as_secs_f64(),
        high_fidelity_reused: reference.is_some(),
    })
}

/// The agreement of a case's drops: the models' medians against the tolerances.
pub fn compare(case: &Case, drops: Vec<PhasedDrop>) -> Comparison {
    let high_fidelity = Ensemble::of(drops.iter().map(|d| &d.high_fidelity));
    let reduced = Ensemble::of(drops.iter().filter_map(|d| d.reduced.as_ref()));
    let reduced_failures = drops.iter().filter(|d| d.reduced.is_none()).count();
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
        reduced_failures,
        pass: reduced_failures == 0
            && contact_force_error.abs() <= FORCE_TOLERANCE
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
        high_fidelity_key: String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drop_with(force_n: f64, whirl: bool, life: Option<f64>) -> Figures {
        Figures {
            max_contact_force_n: force_n,
            max_penetration_um: force_n / 200.0,
            max_ball_temp_rise_c: 20.0,
            backward_whirl: whirl,
            whirl_ratio: if whirl { -0.4 } else { 0.0 },
            contact_fraction: 1.0,
            final_spin_speed_rpm: 19_000.0,
            max_contact_force_at_s: 0.02,
            window_max_contact_force_n: [force_n, 0.0, 0.0],
            window_damage_share: [0.0; 3],
            first_contact_s: Some(7.8e-3),
            whirl_onset_s: whirl.then_some(0.05),
            drops_to_failure: life,
        }
    }

    /// A case passes on its medians even when one drop's peak is far off, and fails when the
    /// medians are.
    #[test]
    fn comparison_judges_the_medians() {
        let case = Case {
            sfd_clearance_mm: Some(0.2),
            ..Case::of_support("sfd-test".into(), SupportKind::Sfd)
        };
        let drop = |phase_deg: f64, hf: f64, reduced: f64| PhasedDrop {
            phase_deg,
            high_fidelity: drop_with(hf, true, Some(100.0)),
            reduced: Some(drop_with(reduced, true, Some(110.0))),
            reduced_failure: None,
            reduced_steps: 10,
            reduced_substeps: 20,
            high_fidelity_wall_s: 1.0,
            reduced_wall_s: 0.1,
            high_fidelity_reused: false,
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
        // A reduced drop that failed fails the case, the medians of the others within tolerance.
        let failed = PhasedDrop {
            reduced: None,
            reduced_failure: Some("runaway".into()),
            ..drop(0.0, 30e3, 60e3)
        };
        let c = compare(
            &case,
            vec![failed, drop(120.0, 32e3, 32e3), drop(240.0, 34e3, 34e3)],
        );
        assert_eq!((c.reduced_failures, c.pass), (1, false));
        assert!((c.contact_force_error - (33e3 - 32e3) / 32e3).abs() < 1e-12);
    }

    /// A seeded draw is the same every time, stays in its ranges, reaches every support, sets
    /// the damper's figures on damper cases alone, and its settings reach the case's
    /// configuration.
    #[test]
    fn random_cases_are_seeded_in_range_and_configured() {
        let draw = random_cases(60, 7);
        assert_eq!(draw, random_cases(60, 7));
        assert_ne!(draw, random_cases(60, 8));
        let within = |v: Option<f64>, [lo, hi]: [f64; 2]| v.is_some_and(|v| (lo..=hi).contains(&v));
        for support in [SupportKind::Fixed, SupportKind::Soft, SupportKind::Sfd] {
            assert!(draw.iter().any(|c| c.support == support), "{support:?}");
        }
        for c in &draw {
            assert!(within(c.drop_speed_rpm, RANDOM_DROP_SPEED_RPM), "{c:?}");
            assert!(
                within(c.lubricant_viscosity_cst, RANDOM_LUBRICANT_CST),
                "{c:?}"
            );
            let damper = c.support == SupportKind::Sfd;
            assert_eq!(c.sfd_clearance_mm.is_some(), damper, "{c:?}");
            assert_eq!(c.sfd_viscosity_pa_s.is_some(), damper, "{c:?}");
            if damper {
                assert!(within(c.sfd_clearance_mm, RANDOM_CLEARANCE_MM), "{c:?}");
                assert!(
                    within(c.sfd_viscosity_pa_s, RANDOM_SFD_VISCOSITY_PA_S),
                    "{c:?}"
                );
            }
        }
        // Log-uniform: about half of the damper oils below the range's geometric middle.
        let oils: Vec<f64> = draw.iter().filter_map(|c| c.sfd_viscosity_pa_s).collect();
        let below = oils
            .iter()
            .filter(|&&v| v < (0.003f64 * 3.15).sqrt())
            .count();
        assert!(
            (0.25..0.75).contains(&(below as f64 / oils.len() as f64)),
            "{below} of {}",
            oils.len()
        );
        let paper = MachineConfig::paper().expect("paper machine");
        let case = draw
            .iter()
            .find(|c| c.support == SupportKind::Sfd)
            .expect("a damper");
        let config = case_config(&paper, case).expect("valid");
        let sfd = config.sfd.as_ref().expect("[sfd]");
        assert_eq!(
            Some(sfd.radial_clearance_m * 1e3),
            case.sfd_clearance_mm.map(|c| c * 1e-3 * 1e3)
        );
        assert_eq!(Some(sfd.viscosity_pa_s), case.sfd_viscosity_pa_s);
        assert_eq!(Some(config.rotor.drop_speed_rpm), case.drop_speed_rpm);
        let ab = config
            .auxiliary_bearing
            .as_ref()
            .expect("[auxiliary_bearing]");
        assert_eq!(
            Some(ab.lubricant_viscosity_cst),
            case.lubricant_viscosity_cst
        );
        assert_eq!(
            config.drop.as_ref().map(|d| d.support),
            Some(SupportKind::Sfd)
        );
    }
}
