//! Run logs: MCAP files that Foxglove and the Python `mcap` package open.
//!
//! Messages are JSON with a JSON Schema per channel (`jsonschema` schema encoding, `json`
//! message encoding), log time = simulated time in nanoseconds (since power loss for a drop,
//! since the start for a real-time run; its `/rt/timing` uses the step deadlines instead).
//! Chunks are zstd-compressed and bounded, so a killed run loses at most its last chunk.

pub mod can_frames;
pub mod candump;
pub mod drop_log;
pub mod read;
pub mod recover;
pub mod run_log;

use std::path::PathBuf;

/// Errors of writing or reading a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created, written or read.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The MCAP layer failed (bad file, bad record).
    #[error("{path}: MCAP: {cause}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What the mcap crate said.
        cause: mcap::McapError,
    },
    /// A record's contents do not fit in it (a damaged length inside an intact record).
    #[error("{path}: record with opcode {opcode:#04x}: {reason}")]
    BadRecord {
        /// The file.
        path: PathBuf,
        /// Its opcode.
        opcode: u8,
        /// What does not fit.
        reason: String,
    },
    /// A message is not the JSON its channel promises.
    #[error("{path}: message {sequence} on {topic} at log time {log_time_ns} ns: {reason}")]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// Channel topic.
        topic: String,
        /// Message sequence number.
        sequence: u32,
        /// Its log time.
        log_time_ns: u64,
        /// Why it is rejected.
        reason: String,
    },
    /// A chunk declares more uncompressed bytes than a run log's chunk can hold (a corrupt
    /// file: the mcap crate would allocate the declared size before reading).
    #[error(
        "{path}: chunk {chunk} (messages from log time {start_ns} ns) declares {declared_bytes} \
         uncompressed bytes, more than the {limit_bytes} a run log's chunk can hold"
    )]
    OversizedChunk {
        /// The file.
        path: PathBuf,
        /// Index of the chunk in the file (0 for the first).
        chunk: usize,
        /// Its first message's log time.
        start_ns: u64,
        /// Its declared uncompressed size.
        declared_bytes: u64,
        /// The limit, [`read::MAX_CHUNK_BYTES`].
        limit_bytes: u64,
    },
    /// The logger thread could not be started.
    #[error("cannot start the logger thread: {cause}")]
    Thread {
        /// What the OS said.
        cause: std::io::Error,
    },
}

impl LogError {
    /// Whether the error is the input's fault: a file that is missing, a folder, not MCAP or
    /// damaged, or a path that cannot be created (exit 2); a write that fails on a full disk
    /// or a thread that cannot start is not.
    pub fn is_bad_input(&self) -> bool {
        use std::io::ErrorKind;
        match self {
            LogError::Io { cause, .. } => matches!(
                cause.kind(),
                ErrorKind::NotFound
                    | ErrorKind::IsADirectory
                    | ErrorKind::NotADirectory
                    | ErrorKind::PermissionDenied
                    | ErrorKind::InvalidData
                    | ErrorKind::UnexpectedEof
            ),
            LogError::Mcap { cause, .. } => !matches!(cause, mcap::McapError::Io(_)),
            LogError::BadMessage { .. }
            | LogError::BadRecord { .. }
            | LogError::OversizedChunk { .. } => true,
            LogError::Thread { .. } => false,
        }
    }
}

/// Bounded chunk size: a killed run loses at most this much of its end.
pub const CHUNK_SIZE_BYTES: u64 = 1 << 20;
