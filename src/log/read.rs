//! Reading touchdown's MCAP logs back: every message of a topic, parsed.

use std::path::Path;

use super::{CHUNK_SIZE_BYTES, LogError};

/// Largest uncompressed chunk the readers take: four times the chunks touchdown writes (a
/// chunk closes past [`CHUNK_SIZE_BYTES`], so it holds that and one message more).
pub const MAX_CHUNK_BYTES: u64 = 4 * CHUNK_SIZE_BYTES;

/// A field of an MCAP record, as far as its length goes (<https://mcap.dev/spec>, "Records").
#[derive(Clone, Copy)]
enum Field {
    /// Fixed-size integers, this many bytes.
    Fixed(usize),
    /// A string: u32 length, bytes.
    Str,
    /// A map of strings to strings: u32 length in bytes, then key and value strings.
    StrMap,
    /// A u32 length in bytes, then fixed-size entries (a map of integers, an array of them, or
    /// bytes).
    Len32,
    /// A u64 length in bytes, then the bytes.
    Len64,
    /// The rest of the record.
    Rest,
}

/// The fields of a record of `opcode`, in order; an unknown record is its rest.
fn layout(opcode: u8) -> &'static [Field] {
    use Field::{Fixed, Len32, Len64, Rest, Str, StrMap};
    use mcap::records::op;
    match opcode {
        op::HEADER => &[Str, Str],
        op::FOOTER => &[Fixed(20)],
        op::SCHEMA => &[Fixed(2), Str, Str, Len32],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::MESSAGE => &[Fixed(22), Rest],
        op::CHUNK => &[Fixed(28), Str, Len64],
        op::MESSAGE_INDEX => &[Fixed(2), Len32],
        op::CHUNK_INDEX => &[Fixed(32), Len32, Fixed(8), Str, Fixed(16)],
        op::ATTACHMENT => &[Fixed(16), Str, Str, Len64, Fixed(4)],
        op::ATTACHMENT_INDEX => &[Fixed(40), Str, Str],
        op::STATISTICS => &[Fixed(42), Len32],
        op::METADATA => &[Str, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Str],
        op::SUMMARY_OFFSET => &[Fixed(17)],
        op::DATA_END => &[Fixed(4)],
        _ => &[Rest],
    }
}

/// Reads a little-endian length of `N` bytes at `at` in `data`; where it ends.
fn length<const N: usize>(data: &[u8], at: usize) -> Result<(u64, usize), String> {
    let end = at + N;
    let bytes = data
        .get(at..end)
        .ok_or_else(|| format!("a length field at byte {at} runs past the record's end"))?;
    let mut le = [0u8; 8];
    le[..N].copy_from_slice(bytes);
    Ok((u64::from_le_bytes(le), end))
}

/// Skips a length-prefixed field of `N` length bytes at `at`; where it ends. The length must fit
/// in what is left of `data`.
fn skip<const N: usize>(data: &[u8], at: usize) -> Result<usize, String> {
    let (len, start) = length::<N>(data, at)?;
    let left = data.len() - start;
    usize::try_from(len)
        .ok()
        .filter(|&n| n <= left)
        .map(|n| start + n)
        .ok_or_else(|| {
            format!("a field at byte {at} declares {len} bytes, with {left} left in the record")
        })
}

/// Checks that every length inside the body `data` of a record of `opcode` fits in it.
fn check_lengths(opcode: u8, data: &[u8]) -> Result<(), String> {
    let mut at = 0;
    for field in layout(opcode) {
        at = match *field {
            Field::Fixed(n) if at + n <= data.len() => at + n,
            Field::Fixed(n) => {
                return Err(format!(
                    "{n} bytes of fixed fields at byte {at} run past the record's end"
                ));
            }
            Field::Str | Field::Len32 => skip::<4>(data, at)?,
            Field::StrMap => {
                let end = skip::<4>(data, at)?;
                let map = &data[..end];
                let mut entry = at + 4;
                while entry < end {
                    entry = skip::<4>(map, skip::<4>(map, entry)?)?;
                }
                end
            }
            Field::Len64 => skip::<8>(data, at)?,
            Field::Rest => data.len(),
        };
    }
    Ok(())
}

/// [`mcap::parse_record`] once every length inside the record is known to fit in it: the
/// crate allocates what a length field says before it reads, so a damaged string length in an
/// intact record would otherwise allocate gigabytes.
pub(crate) fn parse_record(opcode: u8, data: &[u8]) -> Result<mcap::records::Record<'_>, String> {
    check_lengths(opcode, data)?;
    mcap::parse_record(opcode, data).map_err(|e| e.to_string())
}

/// Runs the mcap crate's sans-I/O reader over the whole file `bytes` (from `path`), every record
/// length bounded by `limit_bytes`, and hands `on_record` each record, parsed by
/// [`parse_record`]: with `emit_chunks` the chunk records as they are, otherwise the records in
/// them (every chunk's CRC checked before its records).
fn for_each_record(
    path: &Path,
    bytes: &[u8],
    emit_chunks: bool,
    mut on_record: impl FnMut(mcap::records::Record<'_>) -> Result<(), LogError>,
) -> Result<(), LogError> {
    let limit = usize::try_from(MAX_CHUNK_BYTES).unwrap_or(usize::MAX);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_emit_chunks(emit_chunks)
            .with_record_length_limit(limit)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event.map_err(|cause| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        })? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            mcap::sans_io::LinearReadEvent::Record { data, opcode } => {
                let record = parse_record(opcode, data).map_err(|reason| LogError::BadRecord {
                    path: path.to_path_buf(),
                    opcode,
                    reason,
                })?;
                on_record(record)?;
            }
        }
    }
    Ok(())
}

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
/// order. Nothing is allocated on a length read from the file before it is bounded: a chunk
/// that declares more than [`MAX_CHUNK_BYTES`] uncompressed is refused by its index, every
/// record, compressed or decompressed chunk is limited to that, and every length inside a
/// record to the record ([`parse_record`]).
pub(crate) fn for_each_message(
    path: &Path,
    bytes: &[u8],
    mut on_message: impl FnMut(FileMessage<'_>) -> Result<(), LogError>,
) -> Result<(), LogError> {
    let mut chunk = 0;
    for_each_record(path, bytes, true, |record| {
        if let mcap::records::Record::Chunk { header, .. } = record {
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
        Ok(())
    })?;
    let mut topics: std::collections::BTreeMap<u16, String> = std::collections::BTreeMap::new();
    for_each_record(path, bytes, false, |record| match record {
        mcap::records::Record::Channel(c) => {
            topics.insert(c.id, c.topic);
            Ok(())
        }
        mcap::records::Record::Message { header, data } => {
            let topic = topics
                .get(&header.channel_id)
                .ok_or_else(|| LogError::Mcap {
                    path: path.to_path_buf(),
                    cause: mcap::McapError::UnknownChannel(header.sequence, header.channel_id),
                })?;
            on_message(FileMessage {
                topic,
                log_time_ns: header.log_time,
                sequence: header.sequence,
                data: &data,
            })
        }
        _ => Ok(()),
    })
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
    let mut found = None;
    for_each_record(path, &bytes, true, |record| {
        if let mcap::records::Record::Metadata(m) = record
            && found.is_none()
            && m.name == name
        {
            found = Some(m.metadata);
        }
        Ok(())
    })?;
    Ok(found)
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

/// A channel of a log file with its schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileChannel {
    /// Topic.
    pub topic: String,
    /// Message encoding (`json` in touchdown's logs).
    pub message_encoding: String,
    /// Schema name, encoding and bytes (empty for a channel without a schema).
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Schema.
    pub schema: Vec<u8>,
}

/// A message of a log file: the index of its channel in [`LogContents::channels`], its log
/// time and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelMessage {
    /// Index into [`LogContents::channels`].
    pub channel: usize,
    /// Log time.
    pub log_time_ns: u64,
    /// The message bytes.
    pub data: Vec<u8>,
}

/// Every channel of a log file and every message, in file order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogContents {
    /// The channels, in the order the file declares them.
    pub channels: Vec<FileChannel>,
    /// The messages.
    pub messages: Vec<ChannelMessage>,
}

/// Reads every channel, schema and message of the MCAP file at `path`.
pub fn read_contents(path: &Path) -> Result<LogContents, LogError> {
    let bytes = std::fs::read(path).map_err(|cause| LogError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let mut schemas: std::collections::BTreeMap<u16, (String, String, Vec<u8>)> =
        std::collections::BTreeMap::new();
    let mut out = LogContents::default();
    for_each_record(path, &bytes, false, |record| {
        match record {
            mcap::records::Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            mcap::records::Record::Channel(c)
                if !out.channels.iter().any(|k| k.topic == c.topic) =>
            {
                let (schema_name, schema_encoding, schema) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                out.channels.push(FileChannel {
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    schema_name,
                    schema_encoding,
                    schema,
                });
            }
            _ => {}
        }
        Ok(())
    })?;
    for_each_message(path, &bytes, |m| {
        if let Some(channel) = out.channels.iter().position(|c| c.topic == m.topic) {
            out.messages.push(ChannelMessage {
                channel,
                log_time_ns: m.log_time_ns,
                data: m.data.to_vec(),
            });
        }
        Ok(())
    })?;
    Ok(out)
}
