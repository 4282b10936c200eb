//! Checking and recovering run logs: what an MCAP file holds, whether it is complete, and a
//! complete copy of a truncated one (an emulator killed with SIGKILL, a disk that filled up).
//!
//! Both read the file once, front to back, with the mcap crate's sans-I/O
//! [`mcap::sans_io::LinearReader`] yielding whole chunk records. A chunk counts only when all
//! of it is in the file and every record in it parses with its CRC matching, so a file cut
//! anywhere reads up to its last whole chunk. The mcap writer streams an open chunk to the file
//! behind a placeholder header whose record length is `u64::MAX` and patches it when the chunk
//! closes (mcap 0.26 `write.rs`, `ChunkWriter::write_placeholder_header`): the chunk a killed
//! writer left open is recognized by that length. MCAP layout: <https://mcap.dev/spec>.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{self, BufWriter, Read, Seek, SeekFrom};
use std::os::unix::fs::{FileExt, MetadataExt};
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;

use super::CHUNK_SIZE_BYTES;
use super::read::{MAX_CHUNK_BYTES, parse_record};

/// Bytes of a record's opcode and length prefix.
const RECORD_PREFIX_BYTES: u64 = 9;
/// Bytes of the MCAP magic at each end of a file.
const MAGIC_BYTES: u64 = 8;

/// Errors of checking or recovering a log, and the incomplete log `touchdown log check` reports.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The file could not be opened, read, created or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        cause: io::Error,
    },
    /// Reading the file failed at an offset.
    #[error("{path}: reading at offset {offset_bytes}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Where the read started.
        offset_bytes: u64,
        /// The I/O error.
        cause: io::Error,
    },
    /// The file does not start like an MCAP file.
    #[error("{path}: not an MCAP file: {reason}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What is wrong with its start.
        reason: String,
    },
    /// The file is an MCAP file that is cut short or damaged.
    #[error("{path}: incomplete MCAP file: damaged from offset {offset_bytes}: {reason}")]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// Where the damage starts.
        offset_bytes: u64,
        /// What is there.
        reason: String,
    },
    /// Not even the header record can be read, so there is nothing to rewrite.
    #[error("{path}: nothing to recover: damaged from offset {offset_bytes}: {reason}")]
    NothingReadable {
        /// The file.
        path: PathBuf,
        /// Where the damage starts.
        offset_bytes: u64,
        /// What is there.
        reason: String,
    },
    /// The output is the input.
    #[error("{path}: refusing to overwrite the log being recovered: choose another --out")]
    SameFile {
        /// The file.
        path: PathBuf,
    },
    /// The mcap writer refused a record of the recovered log.
    #[error("{path}: writing the recovered log: {cause}")]
    Write {
        /// The output file.
        path: PathBuf,
        /// What the mcap crate said.
        cause: mcap::McapError,
    },
}

impl RecoverError {
    fn io(path: &Path) -> impl FnOnce(io::Error) -> Self + '_ {
        move |cause| RecoverError::Io {
            path: path.to_path_buf(),
            cause,
        }
    }
}

/// Where a file stops being readable, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Damage {
    /// Offset of the first byte that is not part of a whole, valid record.
    pub offset_bytes: u64,
    /// Bytes from there to the end of the file.
    pub lost_bytes: u64,
    /// What is there.
    pub reason: String,
}

/// What an MCAP file holds, as far as it can be read.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LogCheck {
    /// The file.
    pub path: String,
    /// Its size.
    pub file_bytes: u64,
    /// Header, data end, footer and end magic present, every record readable.
    pub complete: bool,
    /// The header record was read.
    pub header: bool,
    /// The data end record was read.
    pub data_end: bool,
    /// A summary section was read (records between data end and footer).
    pub summary: bool,
    /// The footer record was read.
    pub footer: bool,
    /// The file ends with the MCAP magic right after its footer.
    pub end_magic: bool,
    /// Whole, valid chunks.
    pub chunks: u64,
    /// Messages in them (and outside chunks).
    pub messages: u64,
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// Earliest message log time.
    pub start_time_ns: Option<u64>,
    /// Latest message log time.
    pub end_time_ns: Option<u64>,
    /// Schemas defined.
    pub schemas: u64,
    /// Channels defined.
    pub channels: u64,
    /// Metadata record names, in file order.
    pub metadata: Vec<String>,
    /// Attachment names, in file order.
    pub attachments: Vec<String>,
    /// The message count of the summary's statistics record, when there is one.
    pub statistics_message_count: Option<u64>,
    /// Bytes from the start of the file to the end of the last whole record read.
    pub readable_bytes: u64,
    /// Damaged stretches that reading skipped to go on with the next chunk: a chunk whose
    /// framing is intact but whose contents fail (CRC, decompression, a record length), or a
    /// stretch of broken framing up to the next chunk the summary's chunk index names.
    pub skipped: Vec<Damage>,
    /// Where and why reading stopped early, if it did (a file cut at a record boundary has
    /// damage at its end, with 0 bytes lost, when it lacks its summary and footer).
    pub damage: Option<Damage>,
}

impl LogCheck {
    /// The check as an error when the file is incomplete: the first damage in the file.
    pub fn incomplete_error(&self) -> Option<RecoverError> {
        let d = self.skipped.first().or(self.damage.as_ref())?;
        let skipped = match self.skipped.len() {
            0 => String::new(),
            n => format!(" ({n} damaged stretch(es) skipped, the rest read)"),
        };
        Some(RecoverError::Incomplete {
            path: PathBuf::from(&self.path),
            offset_bytes: d.offset_bytes,
            reason: format!("{}{skipped}", d.reason),
        })
    }

    /// Input bytes that could not be read: the skipped stretches and the damaged end.
    pub fn lost_bytes(&self) -> u64 {
        self.skipped.iter().map(|d| d.lost_bytes).sum::<u64>()
            + self.damage.as_ref().map_or(0, |d| d.lost_bytes)
    }
}

/// What [`recover`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recovery {
    /// The input as read.
    pub input: LogCheck,
    /// The recovered file.
    pub out: String,
    /// Its size.
    pub out_bytes: u64,
    /// Messages written to it.
    pub messages: u64,
    /// Input bytes not recovered (the skipped stretches and the damaged end).
    pub lost_bytes: u64,
}

/// Human name of a record opcode.
fn record_name(opcode: u8) -> String {
    match opcode {
        op::HEADER => "header".into(),
        op::FOOTER => "footer".into(),
        op::SCHEMA => "schema".into(),
        op::CHANNEL => "channel".into(),
        op::MESSAGE => "message".into(),
        op::CHUNK => "chunk".into(),
        op::MESSAGE_INDEX => "message index".into(),
        op::CHUNK_INDEX => "chunk index".into(),
        op::ATTACHMENT => "attachment".into(),
        op::ATTACHMENT_INDEX => "attachment index".into(),
        op::STATISTICS => "statistics".into(),
        op::METADATA => "metadata".into(),
        op::METADATA_INDEX => "metadata index".into(),
        op::SUMMARY_OFFSET => "summary offset".into(),
        op::DATA_END => "data end".into(),
        other => format!("opcode {other:#04x}"),
    }
}

/// Why the record at `offset_bytes` cannot be read: its prefix, read again from the file, says
/// whether the file ends inside it.
fn describe_damage(file: &File, file_bytes: u64, offset_bytes: u64, error: &str) -> String {
    let present = file_bytes.saturating_sub(offset_bytes);
    let mut prefix = [0u8; RECORD_PREFIX_BYTES as usize];
    if file.read_exact_at(&mut prefix, offset_bytes).is_err() {
        return format!(
            "the file ends inside a record's opcode and length ({present} of {RECORD_PREFIX_BYTES} bytes)"
        );
    }
    let opcode = prefix[0];
    let mut len = [0u8; 8];
    len.copy_from_slice(&prefix[1..]);
    let len = u64::from_le_bytes(len);
    let name = record_name(opcode);
    if opcode == op::CHUNK && len == u64::MAX {
        format!(
            "an unfinished chunk ({present} bytes), its header still the writer's placeholder: the writer stopped before closing it"
        )
    } else if len.saturating_add(RECORD_PREFIX_BYTES) > present {
        format!(
            "the file ends inside a {name} record: {present} of its {} bytes present",
            len.saturating_add(RECORD_PREFIX_BYTES)
        )
    } else {
        format!("{name} record: {error}")
    }
}

/// Reads into `buf` until it is full or the file ends; the bytes read.
fn read_fully(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match file.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// The scan's knowledge of the file so far.
struct Scan {
    check: LogCheck,
    channel_topics: BTreeMap<u16, String>,
    schema_ids: BTreeSet<u16>,
    in_summary: bool,
    summary: SummaryIndex,
    /// Largest record, compressed or decompressed chunk the readers take.
    limit_bytes: usize,
}

/// What an intact summary section says: every schema and channel (the mcap writer repeats
/// them there), so that messages whose channel was defined in a damaged chunk still read, and
/// where each chunk and the data end record start, so that reading can go on past broken
/// framing.
#[derive(Default)]
struct SummaryIndex {
    schemas: BTreeMap<u16, (mcap::records::SchemaHeader, Vec<u8>)>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    resume_offsets: Vec<u64>,
}

/// Hands `each` every record in `pieces` (whole records without magic, read as one stream)
/// through the mcap crate's sans-I/O reader with every length bounded by `limit_bytes` before
/// anything is allocated: chunks are opened, each inner record read as it decompresses, and
/// the chunk's CRC checked at its end.
fn read_records(
    pieces: &[&[u8]],
    limit_bytes: usize,
    mut each: impl FnMut(Record<'_>),
) -> Result<(), String> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(limit_bytes),
    );
    let mut rest = pieces.iter().copied();
    let mut current: &[u8] = &[];
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(need) => {
                while current.is_empty() {
                    match rest.next() {
                        Some(p) => current = p,
                        None => break,
                    }
                }
                let n = need.min(current.len());
                reader.insert(n).copy_from_slice(&current[..n]);
                reader.notify_read(n);
                current = &current[n..];
            }
            LinearReadEvent::Record { opcode, data } => {
                each(parse_record(opcode, data)?);
            }
        }
    }
    Ok(())
}

/// Reads the summary section of a file whose footer and end magic are intact; an empty index
/// otherwise (a cut file has no summary), or as far as the section reads.
fn read_summary(file: &File, file_bytes: u64, limit_bytes: usize) -> SummaryIndex {
    const FOOTER_BODY_BYTES: u64 = 20;
    const TAIL_BYTES: u64 = RECORD_PREFIX_BYTES + FOOTER_BODY_BYTES + MAGIC_BYTES;
    let mut index = SummaryIndex::default();
    let Some(footer_at) = file_bytes.checked_sub(TAIL_BYTES) else {
        return index;
    };
    let mut tail = [0u8; TAIL_BYTES as usize];
    if file.read_exact_at(&mut tail, footer_at).is_err()
        || tail[0] != op::FOOTER
        || tail[1..9] != FOOTER_BODY_BYTES.to_le_bytes()
        || tail[29..] != mcap::MAGIC[..]
    {
        return index;
    }
    let mut start = [0u8; 8];
    start.copy_from_slice(&tail[9..17]);
    let summary_at = u64::from_le_bytes(start);
    let Some(len) = footer_at
        .checked_sub(summary_at)
        .filter(|&n| summary_at >= MAGIC_BYTES && n > 0)
        .and_then(|n| usize::try_from(n).ok())
        .filter(|&n| n <= limit_bytes)
    else {
        return index;
    };
    let mut bytes = vec![0u8; len];
    if file.read_exact_at(&mut bytes, summary_at).is_err() {
        return index;
    }
    // A damaged summary gives what it holds up to the damage.
    let _ = read_records(&[&bytes], limit_bytes, |r| match r {
        Record::Schema { header, data } => {
            index.schemas.insert(header.id, (header, data.into_owned()));
        }
        Record::Channel(c) => {
            index.channels.insert(c.id, c);
        }
        Record::ChunkIndex(c) => index.resume_offsets.push(c.chunk_start_offset),
        _ => {}
    });
    // The data end record (opcode, length, a u32 CRC) sits just before the summary.
    let data_end_at = summary_at.saturating_sub(RECORD_PREFIX_BYTES + 4);
    let mut opcode = [0u8; 1];
    if file.read_exact_at(&mut opcode, data_end_at).is_ok() && opcode[0] == op::DATA_END {
        index.resume_offsets.push(data_end_at);
    }
    index.resume_offsets.sort_unstable();
    index
}

/// A record the caller gets, in file order: the header, schemas, channels, messages,
/// metadata and attachments of the data section, each once; messages only of whole chunks.
type Visit<'v> = dyn FnMut(&Record<'_>) -> Result<(), RecoverError> + 'v;

impl Scan {
    /// Takes one chunk record, `body` as in the file. Its records count only when all of them
    /// read, the chunk's CRC matches and every message's channel is defined (before, in the
    /// chunk, or in the summary); `Err(reason)` otherwise.
    fn chunk(
        &mut self,
        body: &[u8],
        visit: &mut Visit<'_>,
    ) -> Result<Result<(), String>, RecoverError> {
        if !self.check.header {
            return Ok(Err(
                "the first record is a chunk record, not the header".into()
            ));
        }
        let mut prefix = [0u8; RECORD_PREFIX_BYTES as usize];
        prefix[0] = op::CHUNK;
        prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
        let mut inner = Vec::new();
        if let Err(e) = read_records(&[&prefix, body], self.limit_bytes, |r| {
            inner.push(r.into_owned());
        }) {
            return Ok(Err(format!("chunk: {e}")));
        }
        let mut known: BTreeSet<u16> = self.channel_topics.keys().copied().collect();
        let mut from_summary = Vec::new();
        for r in &inner {
            match r {
                Record::Channel(c) => {
                    known.insert(c.id);
                }
                Record::Message { header, .. } if !known.contains(&header.channel_id) => {
                    if !self.summary.channels.contains_key(&header.channel_id) {
                        return Ok(Err(format!(
                            "chunk: message {} on channel {}, which no channel record defines",
                            header.sequence, header.channel_id
                        )));
                    }
                    known.insert(header.channel_id);
                    from_summary.push(header.channel_id);
                }
                _ => {}
            }
        }
        for id in from_summary {
            if let Some(c) = self.summary.channels.get(&id).cloned() {
                if let Some((header, data)) = self.summary.schemas.get(&c.schema_id).cloned()
                    && let Err(reason) = self.data_record(
                        Record::Schema {
                            header,
                            data: std::borrow::Cow::Owned(data),
                        },
                        visit,
                    )?
                {
                    return Ok(Err(format!("summary: {reason}")));
                }
                if let Err(reason) = self.data_record(Record::Channel(c), visit)? {
                    return Ok(Err(format!("summary: {reason}")));
                }
            }
        }
        for r in inner {
            if let Err(reason) = self.data_record(r, visit)? {
                return Ok(Err(format!("chunk: {reason}")));
            }
        }
        self.check.chunks += 1;
        Ok(Ok(()))
    }

    /// Takes one record of the data section (not a chunk); `Err(reason)` if it is damaged.
    fn data_record(
        &mut self,
        record: Record<'_>,
        visit: &mut Visit<'_>,
    ) -> Result<Result<(), String>, RecoverError> {
        match record {
            Record::Header(_) => {
                if self.check.header {
                    return Ok(Err("a second header record".into()));
                }
                self.check.header = true;
                visit(&record).map(Ok)
            }
            _ if !self.check.header => Ok(Err(format!(
                "the first record is a {} record, not the header",
                record_name(record.opcode())
            ))),
            Record::Schema { ref header, .. } => {
                if self.schema_ids.insert(header.id) {
                    self.check.schemas += 1;
                    visit(&record)?;
                }
                Ok(Ok(()))
            }
            Record::Channel(ref c) => {
                if c.schema_id != 0 && !self.schema_ids.contains(&c.schema_id) {
                    return Ok(Err(format!(
                        "channel {} ({}) on schema {}, which no schema record defines",
                        c.id, c.topic, c.schema_id
                    )));
                }
                if let std::collections::btree_map::Entry::Vacant(e) =
                    self.channel_topics.entry(c.id)
                {
                    e.insert(c.topic.clone());
                    self.check.channels += 1;
                    visit(&record)?;
                }
                Ok(Ok(()))
            }
            Record::Message { ref header, .. } => {
                let Some(topic) = self.channel_topics.get(&header.channel_id) else {
                    return Ok(Err(format!(
                        "message {} on channel {}, which no channel record defines",
                        header.sequence, header.channel_id
                    )));
                };
                *self.check.topics.entry(topic.clone()).or_default() += 1;
                self.check.messages += 1;
                let t = header.log_time;
                self.check.start_time_ns = Some(self.check.start_time_ns.map_or(t, |s| s.min(t)));
                self.check.end_time_ns = Some(self.check.end_time_ns.map_or(t, |e| e.max(t)));
                visit(&record).map(Ok)
            }
            Record::Metadata(ref m) => {
                self.check.metadata.push(m.name.clone());
                visit(&record).map(Ok)
            }
            Record::Attachment { ref header, .. } => {
                self.check.attachments.push(header.name.clone());
                visit(&record).map(Ok)
            }
            Record::DataEnd(_) => {
                self.check.data_end = true;
                self.in_summary = true;
                Ok(Ok(()))
            }
            Record::Footer(_) => Ok(Err("a footer without a data end record".into())),
            // Indexes are rebuilt by a writer; unknown records are skipped (MCAP spec).
            _ => Ok(Ok(())),
        }
    }

    /// Takes one record of the summary section.
    fn summary_record(&mut self, record: &Record<'_>) {
        match record {
            Record::Footer(_) => self.check.footer = true,
            Record::Statistics(s) => {
                self.check.summary = true;
                self.check.statistics_message_count = Some(s.message_count);
            }
            _ => self.check.summary = true,
        }
    }
}

/// Reads `path` front to back, handing `visit` its data records (see [`Visit`]).
fn scan(path: &Path, visit: &mut Visit<'_>) -> Result<LogCheck, RecoverError> {
    let mut file = File::open(path).map_err(RecoverError::io(path))?;
    let file_bytes = file.metadata().map_err(RecoverError::io(path))?.len();
    let mut scan = Scan {
        check: LogCheck {
            path: path.display().to_string(),
            file_bytes,
            ..LogCheck::default()
        },
        channel_topics: BTreeMap::new(),
        schema_ids: BTreeSet::new(),
        in_summary: false,
        summary: SummaryIndex::default(),
        limit_bytes: usize::try_from(file_bytes.max(MAX_CHUNK_BYTES)).unwrap_or(usize::MAX),
    };
    scan.summary = read_summary(&file, file_bytes, scan.limit_bytes);
    let mut magic = [0u8; MAGIC_BYTES as usize];
    let n = read_fully(&mut file, &mut magic).map_err(|cause| RecoverError::Read {
        path: path.to_path_buf(),
        offset_bytes: 0,
        cause,
    })?;
    if magic[..n] != mcap::MAGIC[..n] {
        return Err(RecoverError::NotMcap {
            path: path.to_path_buf(),
            reason: "it does not start with the MCAP magic bytes".into(),
        });
    }
    let damage = |offset_bytes: u64, reason: String| Damage {
        offset_bytes,
        lost_bytes: file_bytes - offset_bytes.min(file_bytes),
        reason,
    };
    if n < magic.len() {
        scan.check.damage = Some(damage(
            0,
            format!("the file ends inside the MCAP magic ({n} of {MAGIC_BYTES} bytes)"),
        ));
        return Ok(scan.check);
    }
    let mut offset_bytes = MAGIC_BYTES;
    // One pass per stretch of intact framing: broken framing ends a pass, and the next starts
    // at the next chunk (or the data end) the summary names, if there is one.
    'stretch: loop {
        file.seek(SeekFrom::Start(offset_bytes))
            .map_err(|cause| RecoverError::Read {
                path: path.to_path_buf(),
                offset_bytes,
                cause,
            })?;
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_emit_chunks(true)
                .with_record_length_limit(scan.limit_bytes),
        );
        let mut read_bytes = offset_bytes;
        while let Some(event) = reader.next_event() {
            let broken = match event {
                Err(e) => describe_damage(&file, file_bytes, offset_bytes, &e.to_string()),
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let got = read_fully(&mut file, reader.insert(need)).map_err(|cause| {
                        RecoverError::Read {
                            path: path.to_path_buf(),
                            offset_bytes: read_bytes,
                            cause,
                        }
                    })?;
                    read_bytes += got as u64;
                    reader.notify_read(got);
                    continue;
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    let start_bytes = offset_bytes;
                    let record_bytes = RECORD_PREFIX_BYTES + data.len() as u64;
                    let outcome = if opcode == op::CHUNK && !scan.in_summary {
                        scan.chunk(data, visit)?
                    } else {
                        match parse_record(opcode, data) {
                            Err(e) => Err(format!("{} record: {e}", record_name(opcode))),
                            Ok(record) if scan.in_summary => {
                                scan.summary_record(&record);
                                Ok(())
                            }
                            Ok(record) => scan.data_record(record, visit)?,
                        }
                    };
                    match outcome {
                        Err(reason) if opcode != op::CHUNK => reason,
                        outcome => {
                            // A chunk's framing is intact: a damaged one is skipped.
                            if let Err(reason) = outcome {
                                scan.check.skipped.push(Damage {
                                    offset_bytes: start_bytes,
                                    lost_bytes: record_bytes,
                                    reason,
                                });
                            }
                            offset_bytes = start_bytes + record_bytes;
                            if scan.check.footer {
                                break 'stretch;
                            }
                            continue;
                        }
                    }
                }
            };
            let next_chunk = scan
                .summary
                .resume_offsets
                .iter()
                .copied()
                .find(|&c| c > offset_bytes && c < file_bytes);
            match next_chunk {
                Some(next) if !scan.in_summary && scan.check.header => {
                    scan.check.skipped.push(Damage {
                        offset_bytes,
                        lost_bytes: next - offset_bytes,
                        reason: broken,
                    });
                    offset_bytes = next;
                    continue 'stretch;
                }
                _ => {
                    scan.check.damage = Some(damage(offset_bytes, broken));
                    break 'stretch;
                }
            }
        }
        break;
    }
    scan.check.readable_bytes = offset_bytes;
    if scan.check.damage.is_none() {
        scan.check.damage = end_damage(&file, &mut scan.check, offset_bytes)
            .map(|r| damage(scan.check.readable_bytes, r));
    }
    let c = &mut scan.check;
    c.complete = c.header && c.data_end && c.footer && c.end_magic && c.damage.is_none();
    Ok(scan.check)
}

/// What is missing at the end of a file whose records all read, up to `offset_bytes`: the
/// header, data end, footer or end magic; `None` for a complete file. Sets `end_magic` and
/// counts the end magic as readable.
fn end_damage(file: &File, check: &mut LogCheck, offset_bytes: u64) -> Option<String> {
    if !check.header {
        return Some("the file ends before its header record".into());
    }
    if !check.footer {
        return Some(format!(
            "the file ends after its last whole record, without {}",
            if check.data_end {
                "its footer"
            } else {
                "its data end, summary and footer"
            }
        ));
    }
    let mut magic = [0u8; MAGIC_BYTES as usize];
    if file.read_exact_at(&mut magic, offset_bytes).is_err() || magic != mcap::MAGIC {
        return Some("no MCAP magic after the footer".into());
    }
    check.end_magic = true;
    check.readable_bytes = offset_bytes + MAGIC_BYTES;
    let after = check.file_bytes - check.readable_bytes;
    (after > 0).then(|| format!("{after} bytes after the end magic"))
}

/// What `path` holds and whether it is complete. An error only when it cannot be read at all
/// or is not MCAP; a damaged or cut file is a [`LogCheck`] with its [`Damage`].
pub fn check(path: &Path) -> Result<LogCheck, RecoverError> {
    scan(path, &mut |_| Ok(()))
}

/// Whether `a` and `b` name the same file (the same inode when `b` exists).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => a == b,
    }
}

/// Rewrites `input` as a complete MCAP file `out`: its header, schemas, channels, metadata and
/// attachments as far as they read, every message of its whole chunks, and a new summary
/// section. Refuses to write over `input`.
pub fn recover(input: &Path, out: &Path) -> Result<Recovery, RecoverError> {
    if same_file(input, out) {
        return Err(RecoverError::SameFile {
            path: out.to_path_buf(),
        });
    }
    let mut writer: Option<mcap::Writer<BufWriter<File>>> = None;
    let mut messages = 0u64;
    let write_error = |cause: mcap::McapError| match cause {
        mcap::McapError::Io(cause) => RecoverError::Io {
            path: out.to_path_buf(),
            cause,
        },
        cause => RecoverError::Write {
            path: out.to_path_buf(),
            cause,
        },
    };
    let check = scan(input, &mut |record| {
        if let Record::Header(h) = record {
            let file = File::create(out).map_err(RecoverError::io(out))?;
            let w = mcap::WriteOptions::new()
                .profile(h.profile.clone())
                .library(h.library.clone())
                .compression(Some(mcap::Compression::Zstd))
                .chunk_size(Some(CHUNK_SIZE_BYTES))
                .create(BufWriter::new(file))
                .map_err(write_error)?;
            writer = Some(w);
            return Ok(());
        }
        // The scan hands over the header first.
        let Some(w) = writer.as_mut() else {
            return Ok(());
        };
        match record {
            Record::Schema { header, data } => w
                .add_schema_with_id(header.id, &header.name, &header.encoding, data)
                .map(drop),
            Record::Channel(c) => w
                .add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .map(drop),
            Record::Message { header, data } => {
                messages += 1;
                w.write_to_known_channel(header, data)
            }
            Record::Metadata(m) => w.write_metadata(m),
            Record::Attachment { header, data, .. } => w.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                data: std::borrow::Cow::Borrowed(data),
            }),
            _ => Ok(()),
        }
        .map_err(write_error)
    })?;
    let Some(mut w) = writer else {
        let d = check.damage.clone().unwrap_or(Damage {
            offset_bytes: 0,
            lost_bytes: check.file_bytes,
            reason: "no header record".into(),
        });
        return Err(RecoverError::NothingReadable {
            path: input.to_path_buf(),
            offset_bytes: d.offset_bytes,
            reason: d.reason,
        });
    };
    w.finish().map_err(write_error)?;
    let file = w.into_inner().into_inner().map_err(|e| RecoverError::Io {
        path: out.to_path_buf(),
        cause: e.into_error(),
    })?;
    file.sync_all().map_err(RecoverError::io(out))?;
    let out_bytes = file.metadata().map_err(RecoverError::io(out))?.len();
    let lost_bytes = check.lost_bytes();
    Ok(Recovery {
        input: check,
        out: out.display().to_string(),
        out_bytes,
        messages,
        lost_bytes,
    })
}
