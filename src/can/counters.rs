//! What a CAN endpoint counts (the emulator's bridge and the reference controller alike):
//! frames per message each way, bad frames by reason, rolling-counter jumps, and its link.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{CounterCheck, CounterTracker, DecodeError, Decoded, Frame, MessageKind, Protocol};

/// Frames an endpoint could not use, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BadFrames {
    /// CAN FD frames (the protocol is classic CAN), on any id.
    pub fd: u64,
    /// No protocol message has the id (extended ids included).
    pub unknown_id: u64,
    /// The length is not the DBC's.
    pub wrong_length: u64,
    /// A signal's raw value is outside its DBC range.
    pub out_of_range: u64,
    /// A remote frame on a protocol id.
    pub remote: u64,
    /// An emulator message (sent by someone else on the bus).
    pub wrong_direction: u64,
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
    }

    /// Counts one decode error.
    pub fn count(&mut self, e: &DecodeError) {
        match e {
            DecodeError::Fd { .. } => self.fd += 1,
            DecodeError::UnknownId { .. } => self.unknown_id += 1,
            DecodeError::WrongLength { .. } => self.wrong_length += 1,
            DecodeError::OutOfRange { .. } => self.out_of_range += 1,
            DecodeError::Remote { .. } => self.remote += 1,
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
    pub rx_by_message: BTreeMap<&'static str, u64>,
    /// Frames sent per protocol message.
    pub tx_by_message: BTreeMap<&'static str, u64>,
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
    /// Counts a frame received and classifies its rolling counter; the decode error (counted
    /// by kind) if it is bad.
    pub fn received(
        &mut self,
        protocol: &Protocol,
        frame: &Frame,
        tracker: &mut CounterTracker,
    ) -> Result<(Decoded, CounterCheck), DecodeError> {
        self.rx_frames += 1;
        let name = protocol
            .kind_of(frame.id)
            .filter(|_| !frame.extended && !frame.fd)
            .map_or("other", MessageKind::name);
        *self.rx_by_message.entry(name).or_default() += 1;
        let decoded = protocol.decode(frame).inspect_err(|e| self.bad.count(e))?;
        let check = tracker.observe(&decoded);
        match check {
            CounterCheck::First | CounterCheck::InSequence => {}
            CounterCheck::Gap { missing, .. } => {
                self.counter_jumps += 1;
                self.frames_lost_by_counters += u64::from(missing);
            }
            CounterCheck::Reordered { .. } => {
                self.counter_reordered += 1;
                self.frames_lost_by_counters = self.frames_lost_by_counters.saturating_sub(1);
            }
            CounterCheck::Repeated { .. } => self.counter_repeated += 1,
        }
        Ok((decoded, check))
    }

    /// Counts a frame sent.
    pub fn sent(&mut self, kind: MessageKind) {
        self.tx_frames += 1;
        *self.tx_by_message.entry(kind.name()).or_default() += 1;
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
