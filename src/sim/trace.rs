//! What a drop looks like, whichever model ran it (the high-fidelity [`crate::sim::drop`] or
//! the reduced [`crate::sim::reduced`]): the sample of an instant, the events, the energy
//! terms, the whirl tracker and the summary of the figures.

use serde::Serialize;

use crate::model::fatigue::{FatigueError, FatigueSummary, InnerRaceFatigue};
use crate::model::thermal::LUMPS;

/// Energy accumulators: friction, contact damping, drag, damper film, heat lost to ambient.
pub const ENERGY_TERMS: usize = 5;

/// Energy accumulators of one bearing: friction, contact damping, drag, damper film (as the
/// first four of [`ENERGY_TERMS`]) and the whirl's drive ([`BearingEnergy::whirl_drive_j`]).
pub const BEARING_ENERGY_TERMS: usize = 5;

/// Where a drop's energy went at one bearing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BearingEnergy {
    /// Sliding heat of the rotor–inner-race contact, ∫ F_t v_slip dt (eq. 40-41).
    pub friction_heat_j: f64,
    /// Heat of contact damping: the rotor contact, the balls' contacts, the housing stop.
    pub contact_damping_j: f64,
    /// Heat of the drag torques, ∫ −T_d ω_i dt (eq. 28-31).
    pub drag_heat_j: f64,
    /// Dissipated by the damper film.
    pub damper_j: f64,
    /// Work of the contact's friction on the journal's motion relative to the inner race,
    /// ∫ −F_t (t · v_rel) dt: what the friction, fed by the spin against the inner race's drag,
    /// puts into the orbit (positive where it drives a whirl). Part of the sliding balance
    /// F_t v_slip = F_t (Ω R_r − ω_i R_b) − whirl drive, not a heat of its own.
    pub whirl_drive_j: f64,
}

impl BearingEnergy {
    /// From the accumulators, in [`BEARING_ENERGY_TERMS`] order.
    pub fn from_terms(t: &[f64; BEARING_ENERGY_TERMS]) -> Self {
        Self {
            friction_heat_j: t[0],
            contact_damping_j: t[1],
            drag_heat_j: t[2],
            damper_j: t[3],
            whirl_drive_j: t[4],
        }
    }

    /// The heat of all four dissipations.
    pub fn dissipated_j(&self) -> f64 {
        self.friction_heat_j + self.contact_damping_j + self.drag_heat_j + self.damper_j
    }
}

/// A drop's energy balance: the mechanical energy lost (spins, lateral motion, strain and
/// gravity) against what the bearings dissipated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyBalance {
    /// Each bearing's share.
    pub bearings: Vec<BearingEnergy>,
    /// Mechanical energy at the start less at the end.
    pub mechanical_lost_j: f64,
    /// Dissipated over all bearings.
    pub dissipated_j: f64,
    /// (lost − dissipated) / lost: how well the balance closes (the contacts' potentials, a
    /// few joules, are left out of the mechanical energy).
    pub closure_error: f64,
}

impl EnergyBalance {
    /// The balance between the energies `start` and `end` with the bearings' shares.
    pub fn new(start: &EnergyTerms, end: &EnergyTerms, bearings: Vec<BearingEnergy>) -> Self {
        let total =
            |e: &EnergyTerms| e.rotor_spin_j + e.inner_spin_j + e.lateral_kinetic_j + e.potential_j;
        let mechanical_lost_j = total(start) - total(end);
        let dissipated_j = bearings.iter().map(BearingEnergy::dissipated_j).sum();
        Self {
            bearings,
            mechanical_lost_j,
            dissipated_j,
            closure_error: if mechanical_lost_j != 0.0 {
                (mechanical_lost_j - dissipated_j) / mechanical_lost_j
            } else {
                0.0
            },
        }
    }
}

/// Observables of one bearing at one instant.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct BearingSample {
    /// Journal centre in the housing frame.
    pub journal_xy_m: [f64; 2],
    /// Radial excursion beyond the unloaded clearance circle, |r| − c (the paper's penetration).
    pub penetration_m: f64,
    /// Normal force of the rotor–inner-race contact (eq. 36).
    pub contact_force_n: f64,
    /// Friction force at that contact (eq. 40), positive against the rotor's slip.
    pub friction_force_n: f64,
    /// Slip velocity of the rotor surface over the inner race (eq. 41).
    pub slip_m_s: f64,
    /// Inner-race centre.
    pub inner_xy_m: [f64; 2],
    /// Inner-race spin speed.
    pub inner_speed_rad_s: f64,
    /// Inner-race rotation angle.
    pub inner_angle_rad: f64,
    /// Outer-race centre.
    pub outer_xy_m: [f64; 2],
    /// Outer-race velocity.
    pub outer_v_m_s: [f64; 2],
    /// Damper film force on the outer race at zero acceleration, F_s − C v; the inertia part
    /// −M_a a acts through the added mass on the left of eq. 12.
    pub sfd_force_n: [f64; 2],
    /// Cage angle.
    pub cage_angle_rad: f64,
    /// Lump temperatures: inner race, balls, outer race, housing, shaft journal (eq. 48).
    pub temperatures_c: [f64; LUMPS],
    /// Ball temperature over ambient.
    pub ball_temperature_rise_c: f64,
    /// Radial thermal growths of inner race, outer race and balls (eq. 49-51).
    pub thermal_growth_m: [f64; 3],
    /// Inner-race load of every ball (eq. 23).
    pub ball_inner_loads_n: Vec<f64>,
    /// Inner contact angle of every ball (eq. 17).
    pub ball_inner_angles_rad: Vec<f64>,
}

/// Observables of the whole system at one instant.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DropSample {
    /// Time since power loss.
    pub time_s: f64,
    /// Rotor spin speed.
    pub spin_speed_rad_s: f64,
    /// Rotor spin angle.
    pub spin_angle_rad: f64,
    /// Each bearing.
    pub bearings: Vec<BearingSample>,
    /// Energy dissipated so far: friction, contact damping, drag torques, damper film; and the
    /// heat the thermal network has lost to ambient.
    pub dissipated_j: [f64; ENERGY_TERMS],
}

/// Energy of the drop system by kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EnergyTerms {
    /// Rotor spin ½ J Ω².
    pub rotor_spin_j: f64,
    /// Inner races' spin.
    pub inner_spin_j: f64,
    /// Lateral kinetic energy of rotor, races and balls.
    pub lateral_kinetic_j: f64,
    /// Rotor strain energy, gravity of rotor and races, squirrel-cage springs.
    pub potential_j: f64,
}

/// Something that happened during a drop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DropEvent {
    /// The journal first touched the inner race.
    FirstContact {
        /// Bearing index.
        bearing: usize,
        /// Time since power loss.
        time_s: f64,
    },
    /// The journal completed its first full backward turn around the clearance.
    WhirlOnset {
        /// Bearing index.
        bearing: usize,
        /// Time since power loss.
        time_s: f64,
    },
}

/// The figures of a drop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DropSummary {
    /// Largest radial excursion beyond the unloaded clearance circle, over both bearings.
    pub max_penetration_um: f64,
    /// Largest rotor–inner-race normal force.
    pub max_contact_force_n: f64,
    /// Largest ball temperature rise over ambient.
    pub max_ball_temp_rise_c: f64,
    /// Whether the rotor whirls backward at the end (see [`WhirlTracker`]).
    pub backward_whirl: bool,
    /// Whirl speed over spin speed in the judged window (negative: backward).
    pub whirl_ratio: f64,
    /// Fraction of the judged window the journal was in contact.
    pub contact_fraction: f64,
    /// Simulated time.
    pub sim_time_s: f64,
    /// Spin speed at the end.
    pub final_spin_speed_rpm: f64,
    /// First contact per bearing.
    pub first_contact_s: Vec<Option<f64>>,
    /// First full backward turn, if any.
    pub whirl_onset_s: Option<f64>,
    /// Energy dissipated: friction, contact damping, drag, damper film; and heat lost to ambient.
    pub dissipated_j: [f64; ENERGY_TERMS],
    /// RK4 steps taken.
    pub steps: u64,
    /// Largest mass added to an outer race to keep its film relaxation resolved (0 when none).
    pub outer_race_mass_scaling_kg: f64,
    /// Inner-race fatigue life in drops like this one: the weakest segment of either bearing
    /// (eq. 56-58); `None` (null) when no segment was loaded.
    pub drops_to_failure: Option<f64>,
    /// Each bearing's inner-race fatigue count.
    pub fatigue: Vec<FatigueSummary>,
    /// When the largest contact force occurred.
    pub max_contact_force_at_s: f64,
    /// The drop's phases, each bearing on its own clock: the largest contact force of each.
    pub windows: DropWindows,
    /// Per bearing, how long after its first contact the inner race reached
    /// [`SPUN_UP_FRACTION`] of the rotor's spin speed (none if it never did).
    pub inner_spin_up_s: Vec<Option<f64>>,
    /// The energy balance of an offline drop (none for the emulator's run).
    pub energy: Option<EnergyBalance>,
}

/// The first impact lasts this long from a bearing's first contact.
pub const IMPACT_WINDOW_S: f64 = 0.01;

/// The inner race counts as spun up at this fraction of the rotor's spin speed (rolling without
/// slip at the contact runs it at R_journal / R_bore of it, 1 − c/R_bore: 0.99 on the paper's
/// machine).
pub const SPUN_UP_FRACTION: f64 = 0.95;

/// The phase of a drop at one bearing, on its own clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropPhase {
    /// Until [`IMPACT_WINDOW_S`] after the bearing's first contact (before it, nothing loads
    /// the race but the preload, which cycles nothing).
    Impact = 0,
    /// From then until the inner race is spun up ([`SPUN_UP_FRACTION`]).
    SpinUp = 1,
    /// Once spun up.
    Sustained = 2,
}

/// The phases of a drop, each bearing on its own clock: the impact (the first
/// [`IMPACT_WINDOW_S`] after its first contact), the spin-up (from then until its inner race is
/// spun up) and the sustained phase after. The largest contact force of each, over both
/// bearings, and the inner-race fatigue done in each.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DropWindows {
    /// Largest force of the impact.
    pub impact_max_contact_force_n: f64,
    /// Largest force of the spin-up.
    pub spin_up_max_contact_force_n: f64,
    /// Largest force once spun up.
    pub sustained_max_contact_force_n: f64,
    /// Miner damage (eq. 57) that the cycles of each phase do to the segment that sets the
    /// drop's life (the weakest segment of the weaker race), each phase's history counted on
    /// its own: impact, spin-up, sustained. Their sum differs from the segment's whole
    /// damage (`damage_unsplit_per_drop`) by the cycles that span two phases.
    pub damage_per_drop: [f64; 3],
    /// That segment's damage per drop, its history counted whole (eq. 57).
    pub damage_unsplit_per_drop: f64,
}

/// The inner-race count of one bearing, whole and split by [`DropPhase`]: each phase's samples
/// also go to a history of their own, so that the damage of each phase can be told apart.
#[derive(Debug, Clone)]
pub struct PhasedFatigue {
    whole: InnerRaceFatigue,
    phases: [InnerRaceFatigue; 3],
}

impl PhasedFatigue {
    /// Copies of `counter`, empty: one whole, one per phase.
    pub fn new(counter: &InnerRaceFatigue) -> Self {
        Self {
            whole: counter.clone(),
            phases: std::array::from_fn(|_| counter.clone()),
        }
    }

    /// Records a sample ([`InnerRaceFatigue::record`]) of the bearing in `phase`.
    pub fn record(
        &mut self,
        phase: DropPhase,
        inner_race_angle_rad: f64,
        cage_angle_rad: f64,
        ball_inner_loads_n: &[f64],
    ) -> Result<(), FatigueError> {
        self.whole
            .record(inner_race_angle_rad, cage_angle_rad, ball_inner_loads_n)?;
        self.phases[phase as usize].record(inner_race_angle_rad, cage_angle_rad, ball_inner_loads_n)
    }

    /// The whole count ([`InnerRaceFatigue::finish`]) and each phase's damage of its weakest
    /// segment.
    pub fn finish(&self) -> (FatigueSummary, [f64; 3]) {
        let whole = self.whole.finish();
        let by_phase = phase_damage(&whole, &self.phases);
        (whole, by_phase)
    }
}

/// The damage that each phase's count `phases` did to the weakest segment of the `whole`
/// count (0 in each when nothing was damaged).
pub fn phase_damage(whole: &FatigueSummary, phases: &[InnerRaceFatigue; 3]) -> [f64; 3] {
    whole.weakest_segment.map_or([0.0; 3], |i| {
        std::array::from_fn(|p| phases[p].segment_damage(i))
    })
}

/// One bearing's orbit over the judged window.
#[derive(Debug, Clone, Copy, Default)]
struct WindowStats {
    /// (time, unwrapped orbit angle) of the first sample in the window.
    start: Option<(f64, f64)>,
    /// The same of the latest sample.
    end: (f64, f64),
    touching: usize,
    samples: usize,
}

/// Tracks maxima, events and the whirl verdict from the samples.
///
/// Whirl criterion: in the last `whirl_window_fraction` of the run, at either bearing, the
/// journal is in contact in at least half of the samples and its orbit angle turns at least
/// two full revolutions against the spin. The whirl ratio is that bearing's mean orbit angular
/// speed over the mean spin speed in the window.
#[derive(Debug, Clone)]
pub struct WhirlTracker {
    window_start_s: f64,
    unwrapped: Vec<f64>,
    last_raw: Vec<Option<f64>>,
    max_angle: Vec<f64>,
    window: Vec<WindowStats>,
    spin_sum: f64,
    spin_count: usize,
    max_penetration_m: f64,
    max_force_n: f64,
    max_ball_rise_c: f64,
    first_contact_s: Vec<Option<f64>>,
    whirl_onset_s: Option<f64>,
    max_force_at_s: f64,
    windows: DropWindows,
    spun_up_s: Vec<Option<f64>>,
    last_time_s: f64,
}

impl DropSummary {
    /// Each bearing's fatigue count with its damage by phase ([`PhasedFatigue::finish`]), and
    /// the drops to failure of the weakest (eq. 58), whose damage by phase the windows keep.
    pub fn set_fatigue(&mut self, fatigue: Vec<(FatigueSummary, [f64; 3])>) {
        let weakest = fatigue
            .iter()
            .filter(|(f, _)| f.drops_to_failure.is_finite())
            .min_by(|a, b| a.0.drops_to_failure.total_cmp(&b.0.drops_to_failure));
        self.drops_to_failure = weakest.map(|(f, _)| f.drops_to_failure);
        (
            self.windows.damage_per_drop,
            self.windows.damage_unsplit_per_drop,
        ) = weakest.map_or(([0.0; 3], 0.0), |(f, p)| (*p, f.damage_per_drop));
        self.fatigue = fatigue.into_iter().map(|(f, _)| f).collect();
    }
}

impl WhirlTracker {
    /// A tracker for `bearings` bearings judging the window from `window_start_s` on.
    pub fn new(bearings: usize, window_start_s: f64) -> Self {
        Self {
            window_start_s,
            unwrapped: vec![0.0; bearings],
            last_raw: vec![None; bearings],
            max_angle: vec![f64::NEG_INFINITY; bearings],
            window: vec![WindowStats::default(); bearings],
            spin_sum: 0.0,
            spin_count: 0,
            max_penetration_m: f64::NEG_INFINITY,
            max_force_n: 0.0,
            max_ball_rise_c: 0.0,
            first_contact_s: vec![None; bearings],
            whirl_onset_s: None,
            max_force_at_s: 0.0,
            windows: DropWindows::default(),
            spun_up_s: vec![None; bearings],
            last_time_s: 0.0,
        }
    }

    /// How far bearing `bearing`'s journal has gone round the housing's centre since the
    /// tracker started: its orbit angle unwrapped step by step (positive with the spin, so a
    /// falling value is backward whirl).
    pub fn orbit_angle_rad(&self, bearing: usize) -> f64 {
        self.unwrapped.get(bearing).copied().unwrap_or(0.0)
    }

    /// The phase of bearing `bearing` at the latest sample.
    pub fn phase(&self, bearing: usize) -> DropPhase {
        match self.first_contact_s.get(bearing).copied().flatten() {
            Some(first) if self.last_time_s >= first + IMPACT_WINDOW_S => {
                if self.spun_up_s[bearing].is_some() {
                    DropPhase::Sustained
                } else {
                    DropPhase::SpinUp
                }
            }
            _ => DropPhase::Impact,
        }
    }

    /// Takes one sample; returns the events it reveals.
    pub fn push(&mut self, s: &DropSample, events: &mut Vec<DropEvent>) {
        self.last_time_s = s.time_s;
        let in_window = s.time_s >= self.window_start_s;
        if in_window {
            self.spin_sum += s.spin_speed_rad_s;
            self.spin_count += 1;
        }
        for (b, o) in s.bearings.iter().enumerate() {
            self.max_penetration_m = self.max_penetration_m.max(o.penetration_m);
            if o.contact_force_n > self.max_force_n {
                self.max_force_n = o.contact_force_n;
                self.max_force_at_s = s.time_s;
            }
            self.max_ball_rise_c = self.max_ball_rise_c.max(o.ball_temperature_rise_c);
            let touching = o.contact_force_n > 0.0;
            if touching && self.first_contact_s[b].is_none() {
                self.first_contact_s[b] = Some(s.time_s);
                events.push(DropEvent::FirstContact {
                    bearing: b,
                    time_s: s.time_s,
                });
            }
            if let Some(first) = self.first_contact_s[b] {
                if self.spun_up_s[b].is_none()
                    && o.inner_speed_rad_s >= SPUN_UP_FRACTION * s.spin_speed_rad_s
                {
                    self.spun_up_s[b] = Some(s.time_s - first);
                }
                let phase = self.phase(b);
                let w = &mut self.windows;
                let peak = match phase {
                    DropPhase::Impact => &mut w.impact_max_contact_force_n,
                    DropPhase::SpinUp => &mut w.spin_up_max_contact_force_n,
                    DropPhase::Sustained => &mut w.sustained_max_contact_force_n,
                };
                *peak = peak.max(o.contact_force_n);
            }
            let raw = o.journal_xy_m[1].atan2(o.journal_xy_m[0]);
            if let Some(prev) = self.last_raw[b] {
                let mut d = raw - prev;
                d -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
                self.unwrapped[b] += d;
            }
            self.last_raw[b] = Some(raw);
            self.max_angle[b] = self.max_angle[b].max(self.unwrapped[b]);
            if touching
                && self.whirl_onset_s.is_none()
                && self.max_angle[b] - self.unwrapped[b] >= std::f64::consts::TAU
            {
                self.whirl_onset_s = Some(s.time_s);
                events.push(DropEvent::WhirlOnset {
                    bearing: b,
                    time_s: s.time_s,
                });
            }
            if in_window {
                let w = &mut self.window[b];
                if w.start.is_none() {
                    w.start = Some((s.time_s, self.unwrapped[b]));
                }
                w.end = (s.time_s, self.unwrapped[b]);
                w.touching += usize::from(touching);
                w.samples += 1;
            }
        }
    }

    /// The verdict and figures.
    pub fn finish(&self, last: &DropSample, steps: u64) -> DropSummary {
        let spin = if self.spin_count > 0 {
            self.spin_sum / self.spin_count as f64
        } else {
            last.spin_speed_rad_s
        };
        let mut best: (bool, f64, f64) = (false, 0.0, 0.0);
        for w in &self.window {
            let Some((t0, a0)) = w.start else { continue };
            let (t1, a1) = w.end;
            let fraction = if w.samples > 0 {
                w.touching as f64 / w.samples as f64
            } else {
                0.0
            };
            let ratio = if t1 > t0 && spin.abs() > 0.0 {
                (a1 - a0) / (t1 - t0) / spin
            } else {
                0.0
            };
            let backward = fraction >= 0.5 && a1 - a0 <= -2.0 * std::f64::consts::TAU;
            if (backward, ratio.abs()) > (best.0, f64::abs(best.1)) {
                best = (backward, ratio, fraction);
            }
        }
        DropSummary {
            max_penetration_um: self.max_penetration_m * 1e6,
            max_contact_force_n: self.max_force_n,
            max_ball_temp_rise_c: self.max_ball_rise_c,
            backward_whirl: best.0,
            whirl_ratio: best.1,
            contact_fraction: best.2,
            sim_time_s: last.time_s,
            final_spin_speed_rpm: crate::model::rad_s_to_rpm(last.spin_speed_rad_s),
            first_contact_s: self.first_contact_s.clone(),
            whirl_onset_s: self.whirl_onset_s,
            dissipated_j: last.dissipated_j,
            steps,
            outer_race_mass_scaling_kg: 0.0,
            drops_to_failure: None,
            fatigue: Vec::new(),
            max_contact_force_at_s: self.max_force_at_s,
            windows: self.windows,
            inner_spin_up_s: self.spun_up_s.clone(),
            energy: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bearing's drop on its own clock: the first [`IMPACT_WINDOW_S`] after its first contact
    /// is the impact, then the spin-up until its inner race reaches [`SPUN_UP_FRACTION`] of the
    /// rotor's speed, then the sustained phase; each window keeps its own peak and the
    /// summary says when the largest force came.
    #[test]
    fn windows_split_the_peaks_by_each_bearings_phase() {
        let mut tracker = WhirlTracker::new(2, 0.5);
        let mut events = Vec::new();
        // (time, force at bearing 0, its inner race's speed; bearing 1 touches 10 ms later)
        let samples = [
            (0.000, 0.0, 0.0),
            (0.008, 5_000.0, 10.0),
            (0.017, 7_000.0, 50.0),
            (0.019, 3_000.0, 60.0),
            (0.200, 40_000.0, 900.0),
            (0.250, 10_000.0, 960.0),
            (0.400, 20_000.0, 990.0),
        ];
        for &(t, force, inner) in &samples {
            let bearing = |force_n: f64, inner_speed_rad_s: f64| BearingSample {
                contact_force_n: force_n,
                inner_speed_rad_s,
                ..BearingSample::default()
            };
            let late = if t >= 0.018 { 1_000.0 } else { 0.0 };
            let s = DropSample {
                time_s: t,
                spin_speed_rad_s: 1_000.0,
                bearings: vec![bearing(force, inner), bearing(late, 0.0)],
                ..DropSample::default()
            };
            tracker.push(&s, &mut events);
        }
        let last = DropSample {
            time_s: 0.4,
            bearings: vec![BearingSample::default(); 2],
            ..DropSample::default()
        };
        let summary = tracker.finish(&last, 7);
        assert_eq!(summary.first_contact_s, vec![Some(0.008), Some(0.019)]);
        assert_eq!(
            summary.windows,
            DropWindows {
                impact_max_contact_force_n: 7_000.0,
                spin_up_max_contact_force_n: 40_000.0,
                sustained_max_contact_force_n: 20_000.0,
                ..DropWindows::default()
            }
        );
        assert_eq!(summary.max_contact_force_n, 40_000.0);
        assert_eq!(summary.max_contact_force_at_s, 0.2);
        // 960 rad/s of 1000 at 0.25 s, 0.242 s after the first contact; bearing 1 never.
        let spun = summary.inner_spin_up_s[0].unwrap();
        assert!((spun - 0.242).abs() < 1e-12, "{spun}");
        assert_eq!(summary.inner_spin_up_s[1], None);
        assert_eq!(summary.energy, None);
    }
}
