//! `touchdown replay RUN.mcap --can IFACE`: the emulator's side of a logged run, sent again.
//!
//! The log's `/can/tx` frames (the feedback the emulator sent) go onto a bus in the order of
//! their wall times (a stable sort: equal times keep the logged order), each at its logged
//! offset from the first frame divided by the rate. Every deadline is absolute (start +
//! offset / rate), so a frame sent late delays none after it: the replay does not drift. With
//! [`Settings::repeat`], pass `k` starts at start + `k` × [`Schedule::period_ns`] / rate.
//!
//! The timer is tokio's, whose resolution is a millisecond: frames due within the same
//! millisecond go out together, and the lateness reported includes up to about 1 ms of it.

use std::io;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Serialize;
use tokio::time::Instant;

use crate::can::Frame;
use crate::can::record::{CanDirection, CanRecord};
use crate::can::transport::{Link, Transport};
use crate::log::LogError;
use crate::log::can_frames::read_can_records;

/// How often a wait checks for a stop request.
const STOP_POLL: Duration = Duration::from_millis(20);

/// The shortest loop period: a log whose frames all share one time repeats at most this often.
pub const MIN_PERIOD_NS: u64 = 1_000_000;

/// Why a replay cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The log has no frames the emulator sent.
    #[error("{path}: no /can/tx frames to replay")]
    NoFrames {
        /// The log.
        path: PathBuf,
    },
    /// The rate is not a positive number.
    #[error("--rate: {rate} is not a positive number")]
    Rate {
        /// The rate given.
        rate: f64,
    },
    /// The bus could not be opened.
    #[error("{bus}: {cause}")]
    Open {
        /// The bus.
        bus: String,
        /// What the OS said.
        cause: io::Error,
    },
}

impl SendError {
    /// Whether the error is in the input (the log's contents, the rate).
    pub fn is_bad_input(&self) -> bool {
        match self {
            SendError::NoFrames { .. } | SendError::Rate { .. } => true,
            SendError::Log(e) => e.is_bad_input(),
            SendError::Open { .. } => false,
        }
    }
}

/// The frames to send and when, relative to the first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schedule {
    frames: Vec<(u64, Frame)>,
    period_ns: u64,
}

impl Schedule {
    /// The `/can/tx` frames of `records` in wall-time order, with their offsets from the first.
    pub fn from_records(records: &[CanRecord]) -> Schedule {
        let mut tx: Vec<&CanRecord> = records
            .iter()
            .filter(|r| r.direction == CanDirection::Tx)
            .collect();
        tx.sort_by_key(|r| r.wall_time_ns);
        let first_ns = tx.first().map_or(0, |r| r.wall_time_ns);
        let frames: Vec<(u64, Frame)> = tx
            .iter()
            .map(|r| (r.wall_time_ns - first_ns, r.frame))
            .collect();
        let span_ns = frames.last().map_or(0, |f| f.0);
        // One pass after another with the mean spacing of the frames between them.
        let gap_ns = match frames.len() {
            0 | 1 => 0,
            n => span_ns / (n as u64 - 1),
        };
        Schedule {
            frames,
            period_ns: (span_ns + gap_ns).max(MIN_PERIOD_NS),
        }
    }

    /// The schedule of the `/can/tx` frames of the log at `path`.
    pub fn from_log(path: &Path) -> Result<Schedule, SendError> {
        let schedule = Schedule::from_records(&read_can_records(path)?);
        if schedule.is_empty() {
            return Err(SendError::NoFrames {
                path: path.to_path_buf(),
            });
        }
        Ok(schedule)
    }

    /// The frames with their offsets from the first, in nanoseconds.
    pub fn frames(&self) -> &[(u64, Frame)] {
        &self.frames
    }

    /// Frames per pass.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there is nothing to send.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Wall time from the first frame to the last, at rate 1.
    pub fn span_ns(&self) -> u64 {
        self.frames.last().map_or(0, |f| f.0)
    }

    /// Time from the start of one pass to the next with `repeat`, at rate 1: the span plus the
    /// mean interval between frames (at least [`MIN_PERIOD_NS`]).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

/// How to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Speed-up: the logged intervals are divided by it (2.0 replays twice as fast).
    pub rate: f64,
    /// Start over after the last frame, until stopped.
    pub repeat: bool,
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SendReport {
    /// The bus.
    pub bus: String,
    /// The speed-up.
    pub rate: f64,
    /// Frames in one pass.
    pub frames_per_pass: u64,
    /// Frames sent.
    pub frames_sent: u64,
    /// Passes completed.
    pub passes: u64,
    /// Sends that failed (the frame is not on the bus).
    pub send_errors: u64,
    /// The first send error, if any.
    pub first_send_error: Option<String>,
    /// The latest a frame was handed to the bus after its deadline.
    pub worst_lateness_ms: f64,
    /// The mean of the same over all frames.
    pub mean_lateness_ms: f64,
    /// Wall time of the replay.
    pub wall_time_s: f64,
    /// Whether a stop request ended it.
    pub stopped: bool,
}

/// `start` + `ns` / `rate`; `None` past what the clock holds.
fn deadline(start: Instant, ns: f64, rate: f64) -> Option<Instant> {
    Duration::try_from_secs_f64(ns / rate * 1e-9)
        .ok()
        .and_then(|d| start.checked_add(d))
}

/// Sends `schedule` onto a link of `transport` with `settings`, until its end (or forever with
/// `repeat`) or until `stop` returns true. Must be called inside a tokio runtime with its
/// timer enabled.
pub async fn send<T: Transport>(
    transport: &T,
    schedule: &Schedule,
    settings: &Settings,
    stop: impl Fn() -> bool,
) -> Result<SendReport, SendError> {
    if !(settings.rate.is_finite() && settings.rate > 0.0) {
        return Err(SendError::Rate {
            rate: settings.rate,
        });
    }
    let link = transport.open().map_err(|cause| SendError::Open {
        bus: transport.name().to_string(),
        cause,
    })?;
    let mut report = SendReport {
        bus: transport.name().to_string(),
        rate: settings.rate,
        frames_per_pass: schedule.len() as u64,
        frames_sent: 0,
        passes: 0,
        send_errors: 0,
        first_send_error: None,
        worst_lateness_ms: 0.0,
        mean_lateness_ms: 0.0,
        wall_time_s: 0.0,
        stopped: false,
    };
    let mut lateness_sum_s = 0.0;
    let mut handed = 0u64;
    let start = Instant::now();
    'passes: loop {
        let pass_ns = report.passes as f64 * schedule.period_ns() as f64;
        for (offset_ns, frame) in schedule.frames() {
            let Some(due) = deadline(start, pass_ns + *offset_ns as f64, settings.rate) else {
                break 'passes;
            };
            loop {
                if stop() {
                    report.stopped = true;
                    break 'passes;
                }
                let now = Instant::now();
                if now >= due {
                    break;
                }
                tokio::time::sleep_until(due.min(now + STOP_POLL)).await;
            }
            let late_s = Instant::now().saturating_duration_since(due).as_secs_f64();
            report.worst_lateness_ms = report.worst_lateness_ms.max(late_s * 1e3);
            lateness_sum_s += late_s;
            handed += 1;
            match link.send(frame).await {
                Ok(()) => report.frames_sent += 1,
                Err(e) => {
                    report.send_errors += 1;
                    report.first_send_error.get_or_insert_with(|| e.to_string());
                }
            }
        }
        report.passes += 1;
        if !settings.repeat {
            break;
        }
    }
    if handed > 0 {
        report.mean_lateness_ms = lateness_sum_s / handed as f64 * 1e3;
    }
    report.wall_time_s = start.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tx(wall_time_ns: u64, id: u16) -> CanRecord {
        CanRecord {
            direction: CanDirection::Tx,
            wall_time_ns,
            sim_time_s: 0.0,
            frame: Frame::standard(id, &[1, 2]),
        }
    }

    #[test]
    fn schedule_orders_tx_frames_by_wall_time() {
        let mut rx = tx(5, 0x200);
        rx.direction = CanDirection::Rx;
        let s = Schedule::from_records(&[
            tx(3_000_000, 0x101),
            rx,
            tx(1_000_000, 0x100),
            tx(3_000_000, 0x110),
            tx(9_000_000, 0x120),
        ]);
        let ids: Vec<(u64, u32)> = s.frames().iter().map(|(t, f)| (*t, f.id)).collect();
        assert_eq!(
            ids,
            [
                (0, 0x100),
                (2_000_000, 0x101),
                (2_000_000, 0x110),
                (8_000_000, 0x120)
            ]
        );
        assert_eq!(s.span_ns(), 8_000_000);
        // Span + mean interval (8 ms / 3).
        assert_eq!(s.period_ns(), 8_000_000 + 2_666_666);
        assert_eq!(
            Schedule::from_records(&[tx(7, 0x100)]).period_ns(),
            MIN_PERIOD_NS
        );
        assert!(Schedule::from_records(&[]).is_empty());
    }
}
