//! What a broken or hostile peer sends: frames that are no valid protocol frame (unknown and
//! extended ids, wrong lengths, remote frames, CAN FD frames, enum signals past their value
//! tables), seeded,
//! counted by kind, so that a receiver's bad-frame counters can be checked exactly.

use serde::Serialize;

use super::Frame;
use super::codec::MAX_DATA_BYTES;
use super::wire::Wire;
use crate::rng::SplitMix64;

/// What `can-traffic` sent, by kind. None of it is a valid protocol frame, so it must change
/// nothing but the receivers' bad-frame counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TrafficCounts {
    /// Standard ids that are no protocol message.
    pub unknown_standard_id: u64,
    /// Extended (29-bit) ids.
    pub extended_id: u64,
    /// Protocol ids with a length that is not the DBC's.
    pub wrong_length: u64,
    /// Protocol ids as remote frames.
    pub remote: u64,
    /// Protocol frames with an enum signal outside its DBC range.
    pub out_of_range: u64,
    /// CAN FD frames on protocol ids, of every FD length.
    pub fd: u64,
    /// Frames that failed to send (not on the bus).
    pub send_errors: u64,
}

impl TrafficCounts {
    /// Frames sent, of every kind.
    pub fn sent(&self) -> u64 {
        self.unknown_standard_id
            + self.extended_id
            + self.wrong_length
            + self.remote
            + self.out_of_range
            + self.fd
    }
}

/// Uniform below `n`.
fn below(rng: &mut SplitMix64, n: u64) -> u64 {
    rng.next_u64() % n
}

/// One malformed frame, counted by its kind in `counts`: `ids` are the protocol's ids.
pub fn malformed(
    wire: &Wire,
    ids: &[u16],
    rng: &mut SplitMix64,
    counts: &mut TrafficCounts,
) -> Frame {
    let mut data = [0u8; MAX_DATA_BYTES];
    for chunk in data.chunks_exact_mut(8) {
        chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    let pick = ids[below(rng, ids.len() as u64) as usize];
    match below(rng, 6) {
        0 => loop {
            let id = below(rng, 0x800) as u16;
            if !ids.contains(&id) {
                counts.unknown_standard_id += 1;
                let len = below(rng, 9) as usize;
                break Frame::standard(id, &data[..len]);
            }
        },
        1 => {
            counts.extended_id += 1;
            Frame {
                id: (below(rng, 1 << 29)) as u32,
                extended: true,
                len: below(rng, 9) as u8,
                data,
                ..Frame::default()
            }
        }
        2 => {
            counts.wrong_length += 1;
            let dlc = wire
                .messages()
                .iter()
                .find(|m| m.layout.id == u32::from(pick) && !m.layout.extended)
                .map_or(8, |m| m.layout.len);
            let len = (dlc + 1 + below(rng, 8) as usize) % 9;
            Frame::standard(pick, &data[..len])
        }
        5 => {
            counts.fd += 1;
            // The lengths an FD frame can have (ISO 11898-1:2015 DLC 0 to 15).
            const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
            let len = FD_LENGTHS[below(rng, 16) as usize];
            Frame::fd(pick, &data[..len])
        }
        3 => {
            counts.remote += 1;
            Frame {
                id: u32::from(pick),
                remote: true,
                len: below(rng, 9) as u8,
                ..Frame::default()
            }
        }
        _ => {
            counts.out_of_range += 1;
            // Enum signals with raw values past their tables: CTRL_SHUTDOWN.Reason (bits 4-7,
            // 0..=3), CTRL_HEARTBEAT.State (bits 8-11, 0..=4), EMU_HEARTBEAT.State (bits 0-3,
            // 0..=5).
            let (id, byte, shift, min) = match below(rng, 3) {
                0 => (0x210u16, 0usize, 4u32, 4u64),
                1 => (0x2F0, 1, 0, 5),
                _ => (0x1F0, 0, 0, 6),
            };
            let raw = (min + below(rng, 16 - min)) as u8;
            data[byte] = (data[byte] & !(0xF << shift)) | (raw << shift);
            Frame::standard(id, &data)
        }
    }
}
