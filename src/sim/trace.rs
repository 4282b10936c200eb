//! What a drop looks like, whichever model ran it (the high-fidelity [`crate::sim::drop`] or
//! the reduced [`crate::sim::reduced`]): the sample of an instant, the events, the energy
//! terms, the whirl tracker and the summary of the figures.

use serde::Serialize;

use crate::model::fatigue::FatigueSummary;
use crate::model::thermal::LUMPS;

/// Energy accumulators: friction, contact damping, drag, damper film, heat lost to ambient.
pub const ENERGY_TERMS: usize = 5;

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
}

impl DropSummary {
    /// Each bearing's fatigue count, and the drops to failure of the weakest (eq. 58).
    pub fn set_fatigue(&mut self, fatigue: Vec<FatigueSummary>) {
        self.drops_to_failure = fatigue
            .iter()
            .map(|f| f.drops_to_failure)
            .filter(|d| d.is_finite())
            .min_by(f64::total_cmp);
        self.fatigue = fatigue;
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
        }
    }

    /// Takes one sample; returns the events it reveals.
    pub fn push(&mut self, s: &DropSample, events: &mut Vec<DropEvent>) {
        let in_window = s.time_s >= self.window_start_s;
        if in_window {
            self.spin_sum += s.spin_speed_rad_s;
            self.spin_count += 1;
        }
        for (b, o) in s.bearings.iter().enumerate() {
            self.max_penetration_m = self.max_penetration_m.max(o.penetration_m);
            self.max_force_n = self.max_force_n.max(o.contact_force_n);
            self.max_ball_rise_c = self.max_ball_rise_c.max(o.ball_temperature_rise_c);
            let touching = o.contact_force_n > 0.0;
            if touching && self.first_contact_s[b].is_none() {
                self.first_contact_s[b] = Some(s.time_s);
                events.push(DropEvent::FirstContact {
                    bearing: b,
                    time_s: s.time_s,
                });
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
        }
    }
}
