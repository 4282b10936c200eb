//! What a CAN endpoint counts (the emulator's bridge and the reference controller alike):
//! frames per message each way, bad frames by reason, rolling-counter jumps, and its link.

use std::collections::BTreeMap;

use serde::Serialize;

use super::Frame;
use super::map::Direction;
use super::wire::{Received, RxError, Sequence, Sequences, Values, Wire};

/// Frames an endpoint could not use, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BadFrames {
    /// Frames of the wrong format on a mapped id: CAN FD where the DBC says classic, or the
    /// other way round.
    pub fd: u64,
    /// No protocol message has the id (extended ids included).
    pub unknown_id: u64,
    /// The length is not the DBC's.
    pub wrong_length: u64,
    /// A signal's raw value is outside its DBC range.
    pub out_of_range: u64,
    /// A remote frame on a protocol id.
    pub remote: u64,
    /// A message this end sends (sent by someone else on the bus).
    pub wrong_direction: u64,
    /// The checksum does not hold.
    pub checksum: u64,
}

impl BadFrames {
    /// All bad frames.
    pub fn total(&self) -> u64 {
        self.fd
            + self.unknown_id
            + self.wrong_length
            + self.out_of_range
            + self.remote
            + self.wrong_direction
            + self.checksum
    }

    /// Counts one refused frame.
    pub fn count(&mut self, e: &RxError) {
        match e {
            RxError::WrongFormat { what, .. } if what.contains("remote") => self.remote += 1,
            RxError::WrongFormat { .. } => self.fd += 1,
            RxError::UnknownId { .. } => self.unknown_id += 1,
            RxError::WrongLength { .. } => self.wrong_length += 1,
            RxError::OutOfRange { .. } => self.out_of_range += 1,
            RxError::WrongDirection { .. } => self.wrong_direction += 1,
            RxError::Checksum { .. } => self.checksum += 1,
        }
    }
}

/// Counts of a CAN endpoint: frames per id each way, bad frames, rolling-counter jumps.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FrameCounters {
    /// Frames received.
    pub rx_frames: u64,
    /// Frames sent.
    pub tx_frames: u64,
    /// Frames received per protocol message (by DBC name); unknown ids are under `other`.
    pub rx_by_message: BTreeMap<String, u64>,
    /// Frames sent per protocol message.
    pub tx_by_message: BTreeMap<String, u64>,
    /// Bad frames received.
    pub bad: BadFrames,
    /// Rolling-counter gaps in received frames (frames missing before one).
    pub counter_jumps: u64,
    /// Frames missing by the rolling counters: each gap's frames, less those that arrived
    /// late (reordered).
    pub frames_lost_by_counters: u64,
    /// Frames that arrived after a later one of their id, filling a gap: reordered, not lost.
    pub counter_reordered: u64,
    /// Frames whose counter repeats one already seen: a stuck counter or a duplicated frame.
    pub counter_repeated: u64,
    /// Sends that failed (the frame is not on the bus).
    pub tx_errors: u64,
}

impl FrameCounters {
    /// Counts a frame received at the end that sends `own`'s messages, decodes it into
    /// `values` and classifies its rolling counter; the refusal (counted by kind) if it is bad.
    pub fn received(
        &mut self,
        wire: &Wire,
        own: Direction,
        frame: &Frame,
        values: &mut Values,
        sequences: &mut Sequences,
    ) -> Result<(Received, Sequence), RxError> {
        self.rx_frames += 1;
        let name = wire
            .message_of(frame)
            .map_or("other", |i| wire.messages()[i].layout.name.as_str());
        bump(&mut self.rx_by_message, name);
        let received = wire
            .decode(frame, own, values)
            .inspect_err(|e| self.bad.count(e))?;
        let sequence = sequences.observe(wire, &received);
        match sequence {
            Sequence::First | Sequence::InSequence => {}
            Sequence::Gap { missing } => {
                self.counter_jumps += 1;
                self.frames_lost_by_counters += missing;
            }
            Sequence::Reordered => {
                self.counter_reordered += 1;
                self.frames_lost_by_counters = self.frames_lost_by_counters.saturating_sub(1);
            }
            Sequence::Repeated => self.counter_repeated += 1,
        }
        Ok((received, sequence))
    }

    /// Counts a frame sent of message `name`.
    pub fn sent(&mut self, name: &str) {
        self.tx_frames += 1;
        bump(&mut self.tx_by_message, name);
    }
}

/// Counts one more of `name`, allocating its key only the first time.
fn bump(counts: &mut BTreeMap<String, u64>, name: &str) {
    match counts.get_mut(name) {
        Some(n) => *n += 1,
        None => {
            counts.insert(name.to_string(), 1);
        }
    }
}

/// The state of the link.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkFigures {
    /// Times the link was opened.
    pub opened: u64,
    /// Times it failed (open refused, or a send or receive error).
    pub failures: u64,
    /// The last failure.
    pub last_error: Option<String>,
    /// Whether it was up at the end.
    pub up_at_end: bool,
}
