//! A case dropped at several rotor angles at power loss, summarized: the figures' medians, their
//! spreads and the fraction of drops that end in a backward whirl. The whirl verdict of one
//! case is bistable (the same case whirls at some angles and not at others), so one drop
//! cannot show a case's whirl; `study`, `sweep` and `validate-reduced` summarize every case so.

use serde::{Deserialize, Serialize};

use crate::sim::trace::DropSummary;

/// Drops per case by default: angles 0°, 45°, ..., 315°.
pub const DEFAULT_ANGLES: usize = 8;

/// Why angles cannot be drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("must be 1 to 360, got {count}")]
pub struct AngleCountError {
    /// The count asked for.
    pub count: usize,
}

/// The rotor angles at power loss of `count` drops a case: 360° k / count for k < count.
pub fn angles_deg(count: usize) -> Result<Vec<f64>, AngleCountError> {
    if !(1..=360).contains(&count) {
        return Err(AngleCountError { count });
    }
    Ok((0..count)
        .map(|k| 360.0 * k as f64 / count as f64)
        .collect())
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

/// The scalar figures of one drop that cases are summarized and compared on (read back from a
/// report as `validate-reduced --reference` does).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// Peak rotor–inner-race contact force.
    pub max_contact_force_n: f64,
    /// Largest penetration of the journal past its clearance.
    pub max_penetration_um: f64,
    /// Largest ball temperature rise over ambient.
    pub max_ball_temp_rise_c: f64,
    /// The drop ends in backward whirl.
    pub backward_whirl: bool,
    /// The whirl's angular speed over the spin's, over the judged window.
    pub whirl_ratio: f64,
    /// Fraction of the judged window in contact.
    pub contact_fraction: f64,
    /// Rotor speed at the end.
    pub final_spin_speed_rpm: f64,
    /// The first contact at either bearing.
    pub first_contact_s: Option<f64>,
    /// The backward whirl's first full turn (none without one).
    pub whirl_onset_s: Option<f64>,
    /// Inner-race life in drops like this one (eq. 58), the weaker race's.
    pub drops_to_failure: Option<f64>,
    /// When the largest contact force occurred.
    pub max_contact_force_at_s: f64,
    /// The largest contact force of the impact, the spin-up and the sustained phase
    /// ([`crate::sim::trace::DropWindows`]).
    pub window_max_contact_force_n: [f64; 3],
    /// The share of the life-setting segment's damage done in each phase (impact, spin-up,
    /// sustained; [`crate::sim::trace::DropWindows::damage_per_drop`]); zeros when nothing was
    /// damaged.
    pub window_damage_share: [f64; 3],
}

impl From<&DropSummary> for Figures {
    fn from(s: &DropSummary) -> Self {
        Self {
            max_contact_force_n: s.max_contact_force_n,
            max_penetration_um: s.max_penetration_um,
            max_ball_temp_rise_c: s.max_ball_temp_rise_c,
            backward_whirl: s.backward_whirl,
            whirl_ratio: s.whirl_ratio,
            contact_fraction: s.contact_fraction,
            final_spin_speed_rpm: s.final_spin_speed_rpm,
            first_contact_s: s.first_contact_s.iter().flatten().copied().reduce(f64::min),
            whirl_onset_s: s.whirl_onset_s,
            drops_to_failure: s.drops_to_failure,
            max_contact_force_at_s: s.max_contact_force_at_s,
            window_max_contact_force_n: [
                s.windows.impact_max_contact_force_n,
                s.windows.spin_up_max_contact_force_n,
                s.windows.sustained_max_contact_force_n,
            ],
            window_damage_share: if s.windows.damage_unsplit_per_drop > 0.0 {
                s.windows
                    .damage_per_drop
                    .map(|d| d / s.windows.damage_unsplit_per_drop)
            } else {
                [0.0; 3]
            },
        }
    }
}

/// One model's drops of a case: the medians of the figures over the angles (a backward whirl
/// and a life where more than half of the drops have one), each figure's smallest and largest
/// value, and the whirl's fraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ensemble {
    /// The medians.
    #[serde(flatten)]
    pub median: Figures,
    /// Drops in the ensemble.
    pub drops: usize,
    /// Drops that end in a backward whirl.
    pub backward_whirl_drops: usize,
    /// Their fraction of the drops.
    pub backward_whirl_fraction: f64,
    /// Smallest and largest peak contact force over the drops.
    pub max_contact_force_n_range: [f64; 2],
    /// Smallest and largest penetration.
    pub max_penetration_um_range: [f64; 2],
    /// Smallest and largest ball temperature rise.
    pub max_ball_temp_rise_c_range: [f64; 2],
    /// Smallest and largest whirl ratio.
    pub whirl_ratio_range: [f64; 2],
    /// Smallest and largest life of the drops that damage the race (none when none does).
    pub drops_to_failure_range: Option<[f64; 2]>,
}

fn range(values: impl Iterator<Item = f64>) -> Option<[f64; 2]> {
    values.fold(None, |r, v| match r {
        None => Some([v, v]),
        Some([lo, hi]) => Some([lo.min(v), hi.max(v)]),
    })
}

impl Ensemble {
    /// The ensemble of one model's drops.
    pub fn of<'a>(drops: impl Iterator<Item = &'a Figures> + Clone) -> Self {
        let collect = |f: fn(&Figures) -> Option<f64>| drops.clone().filter_map(f).collect();
        let spread =
            |f: fn(&Figures) -> f64| range(drops.clone().map(f)).unwrap_or([f64::NAN, f64::NAN]);
        let count = drops.clone().count();
        let backward_whirl_drops = drops.clone().filter(|d| d.backward_whirl).count();
        let damaged = drops
            .clone()
            .filter(|d| d.drops_to_failure.is_some())
            .count();
        let med =
            |f: fn(&Figures) -> f64| median(drops.clone().map(f).collect()).unwrap_or(f64::NAN);
        Self {
            median: Figures {
                max_contact_force_n: med(|d| d.max_contact_force_n),
                max_penetration_um: med(|d| d.max_penetration_um),
                max_ball_temp_rise_c: med(|d| d.max_ball_temp_rise_c),
                backward_whirl: 2 * backward_whirl_drops > count,
                whirl_ratio: med(|d| d.whirl_ratio),
                contact_fraction: med(|d| d.contact_fraction),
                final_spin_speed_rpm: med(|d| d.final_spin_speed_rpm),
                first_contact_s: median(collect(|d| d.first_contact_s)),
                whirl_onset_s: median(collect(|d| d.whirl_onset_s)),
                drops_to_failure: if 2 * damaged > count {
                    median(collect(|d| d.drops_to_failure))
                } else {
                    None
                },
                max_contact_force_at_s: med(|d| d.max_contact_force_at_s),
                window_max_contact_force_n: [
                    med(|d| d.window_max_contact_force_n[0]),
                    med(|d| d.window_max_contact_force_n[1]),
                    med(|d| d.window_max_contact_force_n[2]),
                ],
                window_damage_share: [
                    med(|d| d.window_damage_share[0]),
                    med(|d| d.window_damage_share[1]),
                    med(|d| d.window_damage_share[2]),
                ],
            },
            drops: count,
            backward_whirl_drops,
            backward_whirl_fraction: if count > 0 {
                backward_whirl_drops as f64 / count as f64
            } else {
                f64::NAN
            },
            max_contact_force_n_range: spread(|d| d.max_contact_force_n),
            max_penetration_um_range: spread(|d| d.max_penetration_um),
            max_ball_temp_rise_c_range: spread(|d| d.max_ball_temp_rise_c),
            whirl_ratio_range: spread(|d| d.whirl_ratio),
            drops_to_failure_range: range(drops.clone().filter_map(|d| d.drops_to_failure)),
        }
    }

    /// "median [min–max]" of a figure with its range, to `decimals`.
    pub fn cell(median: f64, range: [f64; 2], decimals: usize) -> String {
        let [lo, hi] = range;
        format!("{median:.decimals$} [{lo:.decimals$}–{hi:.decimals$}]")
    }

    /// The whirl's count, "k/N".
    pub fn whirl_cell(&self) -> String {
        format!("{}/{}", self.backward_whirl_drops, self.drops)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drop_with(force_n: f64, whirl: bool, life: Option<f64>) -> Figures {
        Figures {
            max_contact_force_n: force_n,
            max_penetration_um: force_n / 100.0,
            max_ball_temp_rise_c: force_n / 1000.0,
            backward_whirl: whirl,
            whirl_ratio: if whirl { -0.4 } else { 0.0 },
            contact_fraction: 1.0,
            final_spin_speed_rpm: 19_000.0,
            first_contact_s: Some(0.01),
            whirl_onset_s: whirl.then_some(0.05),
            drops_to_failure: life,
            max_contact_force_at_s: 0.02,
            window_max_contact_force_n: [force_n, force_n / 2.0, force_n / 4.0],
            window_damage_share: [0.1, 0.9 - force_n / 1e6, force_n / 1e6],
        }
    }

    #[test]
    fn angles_spread_evenly_over_a_turn() {
        assert_eq!(angles_deg(1).unwrap(), vec![0.0]);
        assert_eq!(
            angles_deg(8).unwrap(),
            vec![0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
        );
        assert_eq!(angles_deg(0), Err(AngleCountError { count: 0 }));
        assert!(angles_deg(361).is_err());
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
    }

    /// The medians, not one drop, carry the figures; the whirl is the majority's with its
    /// fraction, and every figure has its range.
    #[test]
    fn ensemble_takes_medians_ranges_and_the_fraction() {
        let drops = [
            drop_with(30_000.0, true, Some(5.0)),
            drop_with(10_000.0, false, None),
            drop_with(50_000.0, true, Some(2.0)),
            drop_with(20_000.0, true, Some(8.0)),
        ];
        let e = Ensemble::of(drops.iter());
        assert_eq!(e.median.max_contact_force_n, 25_000.0);
        assert_eq!(e.median.max_ball_temp_rise_c, 25.0);
        assert_eq!(
            e.median.window_max_contact_force_n,
            [25_000.0, 12_500.0, 6_250.0]
        );
        assert_eq!(e.median.window_damage_share, [0.1, 0.875, 0.025]);
        assert_eq!(e.max_contact_force_n_range, [10_000.0, 50_000.0]);
        assert_eq!(e.max_penetration_um_range, [100.0, 500.0]);
        assert_eq!(e.max_ball_temp_rise_c_range, [10.0, 50.0]);
        assert_eq!(e.whirl_ratio_range, [-0.4, 0.0]);
        assert_eq!(e.drops_to_failure_range, Some([2.0, 8.0]));
        assert_eq!((e.drops, e.backward_whirl_drops), (4, 3));
        assert_eq!(e.backward_whirl_fraction, 0.75);
        assert_eq!(e.whirl_cell(), "3/4");
        assert!(e.median.backward_whirl);
        assert_eq!(e.median.drops_to_failure, Some(5.0));
        let tie = Ensemble::of(drops[..2].iter());
        assert!(!tie.median.backward_whirl, "a tie is no majority");
        assert_eq!(tie.median.drops_to_failure, None);
        assert_eq!(Ensemble::cell(25.0, [10.0, 50.0], 1), "25.0 [10.0–50.0]");
    }
}
