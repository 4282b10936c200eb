//! Reading touchdown's MCAP logs back: every message of a topic, parsed.

use std::path::Path;

use super::{CHUNK_SIZE_BYTES, LogError};

/// Largest uncompressed chunk the readers take: four times the chunks touchdown writes (a
/// chunk closes past [`CHUNK_SIZE_BYTES`], so it holds that and one message more).
pub const MAX_CHUNK_BYTES: u64 = 4 * CHUNK_SIZE_BYTES;

/// One message of a file, borrowed from the reader.
pub(crate) struct FileMessage<'a> {
    /// Its channel's topic.
    pub topic: &'a str,
    /// Log time.
    pub log_time_ns: u64,
    /// Sequence number on its channel.
    pub sequence: u32,
    /// The message bytes.
    pub data: &'a [u8],
}

/// Calls `on_message` with every message of the MCAP file `bytes` (read from `path`), in file
/// order. The mcap crate's message stream allocates whatever size a record or a chunk declares
/// before it reads it, so a corrupt size would abort the process: this reader refuses a chunk
/// that declares more than [`MAX_CHUNK_BYTES`], and has the crate's sans-IO reader refuse any
/// record, compressed or decompressed chunk longer than that.
pub(crate) fn for_each_message(
    path: &Path,
    bytes: &[u8],
    mut on_message: impl FnMut(FileMessage<'_>) -> Result<(), LogError>,
) -> Result<(), LogError> {
    let mcap = |cause| LogError::Mcap {
        path: path.to_path_buf(),
        cause,
    };
    let mut chunk = 0;
    for record in mcap::read::LinearReader::new(bytes).map_err(mcap)? {
        if let mcap::records::Record::Chunk { header, .. } = record.map_err(mcap)? {
            if header.uncompressed_size > MAX_CHUNK_BYTES {
                return Err(LogError::OversizedChunk {
                    path: path.to_path_buf(),
                    chunk,
                    start_ns: header.message_start_time,
                    declared_bytes: header.uncompressed_size,
                    limit_bytes: MAX_CHUNK_BYTES,
                });
            }
            chunk += 1;
        }
    }
    let limit = usize::try_from(MAX_CHUNK_BYTES).unwrap_or(usize::MAX);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut topics: std::collections::BTreeMap<u16, String> = std::collections::BTreeMap::new();
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap)? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(mcap)? {
                    mcap::records::Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    mcap::records::Record::Message { header, data } => {
                        let topic = topics.get(&header.channel_id).ok_or_else(|| {
                            mcap(mcap::McapError::UnknownChannel(
                                header.sequence,
                                header.channel_id,
                            ))
                        })?;
                        on_message(FileMessage {
                            topic,
                            log_time_ns: header.log_time,
                            sequence: header.sequence,
                            data: &data,
                        })?;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

/// One message: log time and parsed JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    /// Log time in nanoseconds.
    pub log_time_ns: u64,
    /// The message.
    pub value: serde_json::Value,
}

/// One message as stored: log time, sequence number and the encoded bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Log time in nanoseconds.
    pub log_time_ns: u64,
    /// Sequence number on its channel.
    pub sequence: u32,
    /// The message bytes.
    pub data: Vec<u8>,
}

/// All messages of the given topics as stored, in file order, keyed by topic.
pub fn read_raw_topics(
    path: &Path,
    topics: &[&str],
) -> Result<std::collections::BTreeMap<String, Vec<RawMessage>>, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let mut out: std::collections::BTreeMap<String, Vec<RawMessage>> =
        topics.iter().map(|t| (t.to_string(), Vec::new())).collect();
    for_each_message(path, &bytes, |m| {
        if let Some(list) = out.get_mut(m.topic) {
            list.push(RawMessage {
                log_time_ns: m.log_time_ns,
                sequence: m.sequence,
                data: m.data.to_vec(),
            });
        }
        Ok(())
    })?;
    Ok(out)
}

/// All messages of the given topics, in file order, keyed by topic.
pub fn read_topics(
    path: &Path,
    topics: &[&str],
) -> Result<std::collections::BTreeMap<String, Vec<LoggedMessage>>, LogError> {
    read_raw_topics(path, topics)?
        .into_iter()
        .map(|(topic, raw)| {
            let parsed = raw
                .into_iter()
                .map(|m| {
                    let value =
                        serde_json::from_slice(&m.data).map_err(|e| LogError::BadMessage {
                            path: path.to_path_buf(),
                            topic: topic.clone(),
                            sequence: m.sequence,
                            log_time_ns: m.log_time_ns,
                            reason: e.to_string(),
                        })?;
                    Ok(LoggedMessage {
                        log_time_ns: m.log_time_ns,
                        value,
                    })
                })
                .collect::<Result<Vec<_>, LogError>>()?;
            Ok((topic, parsed))
        })
        .collect()
}

/// A metadata record's map, by record name (the first with that name).
pub fn metadata(
    path: &Path,
    name: &str,
) -> Result<Option<std::collections::BTreeMap<String, String>>, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let reader = mcap::read::LinearReader::new(&bytes).map_err(|cause| LogError::Mcap {
        path: path.to_path_buf(),
        cause,
    })?;
    for record in reader {
        if let mcap::records::Record::Metadata(m) = record.map_err(|cause| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        })? && m.name == name
        {
            return Ok(Some(m.metadata));
        }
    }
    Ok(None)
}

/// The resolved machine configuration a run was made with (its `touchdown.run` metadata).
pub fn run_config(path: &Path) -> Result<crate::config::MachineConfig, LogError> {
    let bad = |reason: String| LogError::BadMessage {
        path: path.to_path_buf(),
        topic: "metadata touchdown.run".into(),
        sequence: 0,
        log_time_ns: 0,
        reason,
    };
    let meta = metadata(path, "touchdown.run")?
        .ok_or_else(|| bad("missing: not a touchdown log".into()))?;
    let text = meta
        .get("config_toml")
        .ok_or_else(|| bad("has no config_toml".into()))?;
    crate::config::MachineConfig::from_toml_str(
        text,
        crate::config::Source::File(path.to_path_buf()),
    )
    .map_err(|e| bad(e.to_string()))
}
