//! The inner-race fatigue count of a run, off the solver thread: the solver hands every step's
//! [`FatigueStep`] over a bounded queue; this loop counts each touchdown with
//! [`ReducedFatigue`] (eq. 52-58), tells the CAN bridge the damage as it grows and when the
//! touchdown closes, logs each closed touchdown's damage as an event, and reports them all.

use crossbeam_channel::{Receiver, Sender};
use serde::Serialize;

use crate::emulator::FatigueStep;
use crate::emulator::record::{Event, EventKind, LogRecord};
use crate::model::fatigue::FatigueSummary;
use crate::sim::reduced_fatigue::ReducedFatigue;

/// Simulated time between two damage updates to the bridge while a touchdown is open (the
/// cycle time of `EMU_AB_DAMAGE` in the DBC).
pub const UPDATE_INTERVAL_S: f64 = 0.1;

/// The damage the bridge puts on CAN (`EMU_AB_DAMAGE`, `EMU_AB_HEALTH.DropsToFailure`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FatigueUpdate {
    /// The touchdown (numbered from 0).
    pub touchdown: u32,
    /// Its Miner damage so far, the weaker race's (eq. 57).
    pub damage: f64,
    /// Drops like this one the bearing has left: (1 − run's damage) / this one's (eq. 58 on
    /// what is left of the race); `None` while it has done no damage.
    pub drops_left: Option<f64>,
    /// The touchdown has closed (re-levitated, or the run ended): this is its final damage.
    pub closed: bool,
}

/// One touchdown's count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TouchdownFatigue {
    /// The touchdown (numbered from 0).
    pub touchdown: u32,
    /// Its first step, simulated time.
    pub start_s: f64,
    /// Its last counted step.
    pub end_s: f64,
    /// Closed by re-levitation (false: the run ended first).
    pub relevitated: bool,
    /// Miner damage of the weaker race (eq. 57).
    pub damage: f64,
    /// Life in drops like this one, 1/D (eq. 58); `None` (null) if it did no damage.
    pub drops_to_failure: Option<f64>,
    /// The weaker race's bearing (0 = A), if damaged.
    pub weakest_bearing: Option<usize>,
    /// Its weakest segment.
    pub weakest_segment: Option<usize>,
    /// Instants the count recorded (both bearings).
    pub instants: u64,
}

/// The run's fatigue figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FatigueReport {
    /// Each touchdown, in order.
    pub touchdowns: Vec<TouchdownFatigue>,
    /// Miner damage of the run, the sum over touchdowns.
    pub total_damage: f64,
    /// Steps the solver could not hand over (queue full): the counts of those touchdowns are
    /// low. 0 in a healthy run.
    pub steps_lost: u64,
    /// Why the count stopped, if it failed.
    pub error: Option<String>,
}

/// Where the loop's results go.
pub struct FatigueOutputs {
    /// Damage updates to the CAN bridge, if there is one (never waited on).
    pub updates: Option<Sender<FatigueUpdate>>,
    /// The run's log queue (never waited on).
    pub log: Sender<LogRecord>,
}

/// The open touchdown.
struct Open {
    touchdown: u32,
    start_s: f64,
    end_s: f64,
    next_update_s: f64,
}

/// Counts every step the queue brings until the solver drops its end, then closes the open
/// touchdown. `steps_lost` is the solver's count of steps it could not send.
pub fn count_fatigue(
    mut counter: ReducedFatigue,
    steps: &Receiver<FatigueStep>,
    outputs: &FatigueOutputs,
) -> FatigueReport {
    let mut report = FatigueReport::default();
    let mut open: Option<Open> = None;
    for step in steps.iter() {
        if report.error.is_some() {
            continue;
        }
        let t = step.sample.time_s;
        if let Some(o) = open.take_if(|o| step.touchdown != Some(o.touchdown)) {
            close(&mut counter, o, true, &mut report, outputs);
        }
        let Some(touchdown) = step.touchdown else {
            continue;
        };
        let o = open.get_or_insert(Open {
            touchdown,
            start_s: t,
            end_s: t,
            next_update_s: t + UPDATE_INTERVAL_S,
        });
        o.end_s = t;
        if let Err(e) = counter.push(&step.sample) {
            report.error = Some(format!("touchdown {touchdown} at t = {t:.6} s: {e}"));
            continue;
        }
        if t >= o.next_update_s {
            o.next_update_s += UPDATE_INTERVAL_S;
            // Bounded memory over a touchdown of any length (the count stays exact).
            counter.compact();
            let (damage, _) = weakest(&counter.summaries());
            send(
                outputs,
                FatigueUpdate {
                    touchdown,
                    damage,
                    drops_left: drops_left(report.total_damage + damage, damage),
                    closed: false,
                },
            );
        }
    }
    if let Some(o) = open.take()
        && report.error.is_none()
    {
        close(&mut counter, o, false, &mut report, outputs);
    }
    report
}

/// Closes a touchdown: its final count into the report, the bridge and the log; a fresh count.
fn close(
    counter: &mut ReducedFatigue,
    o: Open,
    relevitated: bool,
    report: &mut FatigueReport,
    outputs: &FatigueOutputs,
) {
    let summaries = counter.summaries();
    let (damage, bearing) = weakest(&summaries);
    report.total_damage += damage;
    let segment = bearing.and_then(|b| summaries[b].weakest_segment);
    report.touchdowns.push(TouchdownFatigue {
        touchdown: o.touchdown,
        start_s: o.start_s,
        end_s: o.end_s,
        relevitated,
        damage,
        drops_to_failure: (damage > 0.0).then(|| 1.0 / damage),
        weakest_bearing: bearing,
        weakest_segment: segment,
        instants: counter.recorded(),
    });
    send(
        outputs,
        FatigueUpdate {
            touchdown: o.touchdown,
            damage,
            drops_left: drops_left(report.total_damage, damage),
            closed: true,
        },
    );
    // A full log queue loses the event; the solver's own records count such losses.
    let _ = outputs.log.try_send(LogRecord::Event(Event {
        sim_time_s: o.end_s,
        kind: EventKind::TouchdownDamage,
        bearing: bearing.and_then(|b| u8::try_from(b).ok()),
        value: Some(damage),
    }));
    counter.reset();
}

/// The larger damage of the races and its bearing (`None` if neither is damaged).
fn weakest(summaries: &[FatigueSummary]) -> (f64, Option<usize>) {
    summaries
        .iter()
        .enumerate()
        .filter(|(_, s)| s.damage_per_drop > 0.0)
        .max_by(|a, b| a.1.damage_per_drop.total_cmp(&b.1.damage_per_drop))
        .map_or((0.0, None), |(b, s)| (s.damage_per_drop, Some(b)))
}

/// Drops like one of damage `damage` left to a race at `total_damage`: none once it is spent.
fn drops_left(total_damage: f64, damage: f64) -> Option<f64> {
    (damage > 0.0).then(|| (1.0 - total_damage).max(0.0) / damage)
}

fn send(outputs: &FatigueOutputs, update: FatigueUpdate) {
    if let Some(tx) = &outputs.updates {
        // The bridge reads every millisecond: a full queue means it is stalled or gone, and
        // the next update carries the damage again.
        let _ = tx.try_send(update);
    }
}
