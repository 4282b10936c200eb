//! The raw CAN frames of a run log (`/can/rx` and `/can/tx`), read back as [`CanRecord`]s:
//! what export to candump and replay onto a bus start from.

use std::path::Path;

use serde::Deserialize;

use super::LogError;
use super::run_log::{TOPIC_CAN_RX, TOPIC_CAN_TX};
use crate::can::Frame;
use crate::can::codec::MAX_DATA_BYTES;
use crate::can::record::{CanDirection, CanRecord};

/// A `touchdown.CanFrame` message as the log stores it.
#[derive(Deserialize)]
struct CanMsg {
    time_s: f64,
    wall_time_ns: u64,
    id: u32,
    extended: bool,
    remote: bool,
    /// A CAN FD frame (absent in logs from before FD frames were logged).
    #[serde(default)]
    fd: bool,
    len: u8,
    data: String,
}

/// The data bytes of a message: `len` bytes (at most 8, 64 in an FD frame) as hex, none for a
/// remote frame.
fn data_bytes(m: &CanMsg) -> Result<[u8; MAX_DATA_BYTES], String> {
    let max = if m.fd { MAX_DATA_BYTES } else { 8 };
    let expected = if m.remote {
        0
    } else {
        usize::from(m.len).min(max)
    };
    let text = m.data.as_bytes();
    if text.len() != 2 * expected {
        return Err(format!(
            "data {:?} is not {expected} byte(s) of hex for len {}{}",
            m.data,
            m.len,
            if m.remote { " (remote)" } else { "" }
        ));
    }
    let mut data = [0u8; MAX_DATA_BYTES];
    for (byte, pair) in data.iter_mut().zip(text.chunks_exact(2)) {
        let pair = std::str::from_utf8(pair).map_err(|e| e.to_string())?;
        *byte = u8::from_str_radix(pair, 16)
            .map_err(|_| format!("data {:?}: {pair:?} is not a hex byte", m.data))?;
    }
    Ok(data)
}

/// Every frame on `/can/rx` and `/can/tx` of the log at `path`, in file order (the order the
/// bridge logged them), with its direction.
pub fn read_can_records(path: &Path) -> Result<Vec<CanRecord>, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let mut out = Vec::new();
    super::read::for_each_message(path, &bytes, |message| {
        let topic = message.topic;
        let direction = match topic {
            TOPIC_CAN_RX => CanDirection::Rx,
            TOPIC_CAN_TX => CanDirection::Tx,
            _ => return Ok(()),
        };
        let bad = |reason: String| LogError::BadMessage {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            sequence: message.sequence,
            log_time_ns: message.log_time_ns,
            reason,
        };
        let m: CanMsg = serde_json::from_slice(message.data).map_err(|e| bad(e.to_string()))?;
        let data = data_bytes(&m).map_err(bad)?;
        out.push(CanRecord {
            direction,
            wall_time_ns: m.wall_time_ns,
            sim_time_s: m.time_s,
            frame: Frame {
                id: m.id,
                extended: m.extended,
                remote: m.remote,
                fd: m.fd,
                len: m.len,
                data,
            },
        });
        Ok(())
    })?;
    Ok(out)
}

/// The `can_bus` of the log's `touchdown.run` metadata (`None` when empty or absent).
pub fn can_bus(path: &Path) -> Result<Option<String>, LogError> {
    Ok(super::read::metadata(path, "touchdown.run")?
        .and_then(|m| m.get("can_bus").cloned())
        .filter(|b| !b.is_empty()))
}
