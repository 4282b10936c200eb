//! candump log files: the line format of Linux can-utils' `candump -l` (and `candump -L`, which
//! prints the same lines to stdout), read and written, and touchdown's convention for the
//! direction of a frame in them. Pure: text in, text out; the commands do the file I/O.
//!
//! A frame line is `(SSSSSSSSSS.uuuuuu) IFACE FRAME`: wall-clock seconds (zero-padded to 10
//! digits) and microseconds since the Unix epoch, the interface, and the frame in can-utils'
//! compact form (`sprint_canframe` of its lib.c): `ID#DATA` with 3 uppercase hex digits for a
//! standard id and 8 for an extended one, the data bytes as uppercase hex, and a remote frame as
//! `ID#R` followed by its length digit when that is not zero (`123#R`, `123#R8`). On reading,
//! lowercase hex and can-utils' optional `.` between data bytes are accepted, and so is the
//! ` R` / ` T` that `candump -x` appends (ignored); lines that do not start with `(` (blank
//! lines, comments, `DROPCOUNT` notes) are skipped, as `canplayer` skips them. A CAN FD frame is
//! `ID##F` and its data (up to 64 bytes), `F` the hex digit of its flags (BRS 1, ESI 2: can-utils'
//! lib.c); touchdown writes its FD frames with flags 0. Raw DLCs (`_X`) are rejected.
//!
//! # Directions
//!
//! A run log keeps the frames the emulator sent (`/can/tx`) apart from those it received
//! (`/can/rx`); a candump line has only its interface. touchdown writes the emulator's frames
//! under the interface `IFACE` and the frames it received under `IFACE-rx` ([`RX_SUFFIX`]):
//!
//! - `canplayer -I FILE.log vcan0=vcan0` plays exactly the emulator's frames onto vcan0:
//!   with assignments given, canplayer sends only the lines of an assigned interface.
//!   `canplayer -I FILE.log vcan0=vcan0-rx` plays the controller's side instead.
//! - [`import`] gives every line labelled `IFACE` back to `/can/tx` and every line labelled
//!   `IFACE-rx` to `/can/rx`, so export, import and export again is lossless.
//!
//! A file from elsewhere (a capture of a real bus) has no `-rx` labels: there a frame with the
//! id of one of the emulator's messages (`EMU_*` in the DBC) counts as sent by the emulator,
//! any other frame as received.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::can::record::{CanDirection, CanRecord};
use crate::can::{Frame, MessageKind, Protocol};

/// The suffix of the interface label of the frames the emulator received.
pub const RX_SUFFIX: &str = "-rx";

/// The interface of an export from a run on the in-process (`loopback`) bus.
pub const DEFAULT_INTERFACE: &str = "vcan0";

/// The longest interface an export writes: `IFACE-rx` must still fit Linux's interface names
/// (15 characters), which canplayer checks in its assignments.
pub const MAX_INTERFACE_CHARS: usize = 15 - RX_SUFFIX.len();

/// `CAN_ERR_FLAG` of Linux's `can.h`: an 8-digit id with this bit is an error frame.
const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// Why a line is not a candump frame line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    /// The timestamp is not `(SECONDS.MICROSECONDS)`.
    #[error(
        "timestamp {text:?}: expected (SECONDS.MICROSECONDS) with 6 digits of microseconds, as candump writes"
    )]
    Timestamp {
        /// The first field of the line.
        text: String,
    },
    /// The line ends before its interface or its frame.
    #[error("no {field} after the timestamp")]
    Missing {
        /// `interface` or `frame`.
        field: &'static str,
    },
    /// More fields follow the frame than `candump -x`'s `R` or `T`.
    #[error("unexpected {text:?} after the frame (only candump -x's R or T may follow)")]
    Trailing {
        /// The first unexpected field.
        text: String,
    },
    /// The id is not 3 or 8 hex digits before `#`.
    #[error(
        "frame {text:?}: expected ID#DATA with 3 hex digits for a standard id or 8 for an extended one"
    )]
    Id {
        /// The frame field.
        text: String,
    },
    /// A 3-digit id above 0x7FF, or an 8-digit one above 0x1FFFFFFF (not an error frame).
    #[error("frame {text:?}: id 0x{id:X} has more than {bits} bits")]
    IdRange {
        /// The frame field.
        text: String,
        /// The id.
        id: u32,
        /// 11 or 29.
        bits: u8,
    },
    /// A CAN FD frame (`ID##FLAGS DATA`) without its flags digit.
    #[error("frame {text:?}: a CAN FD frame needs a hex flags digit after `##`")]
    FdFlags {
        /// The frame field.
        text: String,
    },
    /// A remote frame's length is not one digit 0-8.
    #[error("frame {text:?}: a remote frame's length must be one digit from 0 to 8")]
    RemoteLength {
        /// The frame field.
        text: String,
    },
    /// A raw data length code (`_X`, can-utils' `len8_dlc`).
    #[error("frame {text:?}: a raw DLC (_X) cannot be kept: touchdown's frames have a length only")]
    RawDlc {
        /// The frame field.
        text: String,
    },
    /// The data are not up to 8 bytes of hex pairs.
    #[error("frame {text:?}: data {reason}")]
    Data {
        /// The frame field.
        text: String,
        /// What is wrong with them.
        reason: String,
    },
}

/// Errors of reading or writing candump text.
#[derive(Debug, thiserror::Error)]
pub enum CandumpError {
    /// A line of a file is not a candump frame line.
    #[error("{path}:{line}: {reason}")]
    Line {
        /// The file.
        path: PathBuf,
        /// Its line number, from 1.
        line: usize,
        /// What is wrong.
        reason: LineError,
    },
    /// A logged frame has no candump form.
    #[error("the frame 0x{id:X} on {interface} at wall time {wall_time_us} us: {reason}")]
    Unwritable {
        /// The frame's id.
        id: u32,
        /// The interface label it would have been written under.
        interface: String,
        /// Its wall time, microseconds since the Unix epoch.
        wall_time_us: u64,
        /// Why it cannot be written.
        reason: &'static str,
    },
    /// An interface name that cannot label a candump file's lines.
    #[error("interface {name:?}: {reason}")]
    Interface {
        /// The name.
        name: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A file with no frame line at all (empty, or only error frames and blank lines).
    #[error("{path}: no CAN frames to import ({lines} line(s), {error_frames} error frame(s))")]
    NoFrames {
        /// The file.
        path: PathBuf,
        /// Its lines.
        lines: usize,
        /// Error frames skipped.
        error_frames: u64,
    },
}

impl CandumpError {
    /// Whether the error is in the input (a line, a name) rather than in the logged data.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            CandumpError::Line { .. }
                | CandumpError::Interface { .. }
                | CandumpError::NoFrames { .. }
        )
    }
}

/// One frame line of a candump file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// Wall-clock time: microseconds since the Unix epoch.
    pub wall_time_us: u64,
    /// The interface label.
    pub interface: String,
    /// The frame.
    pub frame: Frame,
}

/// A line of a candump file, read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Line {
    /// A frame.
    Frame(Entry),
    /// A CAN error frame (an 8-digit id with `CAN_ERR_FLAG`, from `candump -e`): a bus event,
    /// not a frame; a run log has no place for it.
    ErrorFrame {
        /// Wall-clock time: microseconds since the Unix epoch.
        wall_time_us: u64,
        /// The interface label.
        interface: String,
    },
    /// Not a frame line (blank, or not starting with `(`): skipped, as canplayer skips it.
    Skipped,
}

fn hex_digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'A'..=b'F' => Some(c - b'A' + 10),
        b'a'..=b'f' => Some(c - b'a' + 10),
        _ => None,
    }
}

fn hex_number(digits: &str) -> Option<u32> {
    digits.bytes().try_fold(0u32, |acc, c| {
        hex_digit(c).map(|d| (acc << 4) | u32::from(d))
    })
}

/// `(SECONDS.MICROSECONDS)` as microseconds since the epoch.
fn parse_timestamp(text: &str) -> Result<u64, LineError> {
    let bad = || LineError::Timestamp {
        text: text.to_string(),
    };
    let inner = text
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(bad)?;
    let (seconds, micros) = inner.split_once('.').ok_or_else(bad)?;
    let all_digits = |s: &str| !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit());
    if !all_digits(seconds) || micros.len() != 6 || !all_digits(micros) {
        return Err(bad());
    }
    let seconds: u64 = seconds.parse().map_err(|_| bad())?;
    let micros: u64 = micros.parse().map_err(|_| bad())?;
    seconds
        .checked_mul(1_000_000)
        .and_then(|us| us.checked_add(micros))
        .ok_or_else(bad)
}

/// What a frame field holds.
enum Parsed {
    Frame(Frame),
    Error,
}

/// A frame field (`123#DEADBEEF`, `12345678#R4`).
fn parse_frame(text: &str) -> Result<Parsed, LineError> {
    let id_error = || LineError::Id {
        text: text.to_string(),
    };
    let (id_text, rest) = text.split_once('#').ok_or_else(id_error)?;
    let id = hex_number(id_text).ok_or_else(id_error)?;
    let range = |id: u32, bits: u8| LineError::IdRange {
        text: text.to_string(),
        id,
        bits,
    };
    let extended = match id_text.len() {
        3 if id > 0x7FF => return Err(range(id, 11)),
        3 => false,
        8 if id & CAN_ERR_FLAG != 0 => return Ok(Parsed::Error),
        8 if id > 0x1FFF_FFFF => return Err(range(id, 29)),
        8 => true,
        _ => return Err(id_error()),
    };
    let mut frame = Frame {
        id,
        extended,
        ..Frame::default()
    };
    let rest = match rest.strip_prefix('#') {
        Some(fd) => {
            let mut chars = fd.chars();
            if !chars.next().is_some_and(|c| c.is_ascii_hexdigit()) {
                return Err(LineError::FdFlags {
                    text: text.to_string(),
                });
            }
            frame.fd = true;
            chars.as_str()
        }
        None => rest,
    };
    if rest.contains('_') {
        return Err(LineError::RawDlc {
            text: text.to_string(),
        });
    }
    if let Some(len) = rest.strip_prefix(['R', 'r']).filter(|_| !frame.fd) {
        frame.remote = true;
        frame.len = match len.as_bytes() {
            [] => 0,
            [d @ b'0'..=b'8'] => d - b'0',
            _ => {
                return Err(LineError::RemoteLength {
                    text: text.to_string(),
                });
            }
        };
        return Ok(Parsed::Frame(frame));
    }
    let data_error = |reason: String| LineError::Data {
        text: text.to_string(),
        reason,
    };
    let digits: Vec<u8> = rest.bytes().filter(|&c| c != b'.').collect();
    if let Some(&c) = digits.iter().find(|&&c| hex_digit(c).is_none()) {
        return Err(data_error(format!(
            "hold {:?}, not a hex digit",
            char::from(c)
        )));
    }
    if !digits.len().is_multiple_of(2) {
        return Err(data_error(format!(
            "have an odd number of hex digits ({})",
            digits.len()
        )));
    }
    if digits.len() > 2 * usize::from(frame.max_len()) {
        return Err(data_error(format!(
            "have {} bytes; {} has at most {}",
            digits.len() / 2,
            if frame.fd {
                "an FD frame"
            } else {
                "a classic frame"
            },
            frame.max_len()
        )));
    }
    for (byte, pair) in frame.data.iter_mut().zip(digits.chunks_exact(2)) {
        // Both are hex digits (checked above).
        *byte = (hex_digit(pair[0]).unwrap_or(0) << 4) | hex_digit(pair[1]).unwrap_or(0);
    }
    frame.len = (digits.len() / 2) as u8;
    Ok(Parsed::Frame(frame))
}

/// Reads one line of a candump file (without its line break).
pub fn parse_line(line: &str) -> Result<Line, LineError> {
    let line = line.strip_suffix('\r').unwrap_or(line);
    if !line.starts_with('(') {
        return Ok(Line::Skipped);
    }
    let mut fields = line.split_ascii_whitespace();
    let wall_time_us = parse_timestamp(fields.next().unwrap_or_default())?;
    let interface = fields
        .next()
        .ok_or(LineError::Missing { field: "interface" })?
        .to_string();
    let frame = parse_frame(fields.next().ok_or(LineError::Missing { field: "frame" })?)?;
    let trailing = |text: &str| LineError::Trailing {
        text: text.to_string(),
    };
    match fields.next() {
        None | Some("R" | "T") => {}
        Some(extra) => return Err(trailing(extra)),
    }
    if let Some(extra) = fields.next() {
        return Err(trailing(extra));
    }
    Ok(match frame {
        Parsed::Frame(frame) => Line::Frame(Entry {
            wall_time_us,
            interface,
            frame,
        }),
        Parsed::Error => Line::ErrorFrame {
            wall_time_us,
            interface,
        },
    })
}

/// Why `frame` has no candump form, if it has none.
fn unwritable(frame: &Frame) -> Option<&'static str> {
    if frame.extended && frame.id > 0x1FFF_FFFF {
        Some("an extended id has 29 bits")
    } else if !frame.extended && frame.id > 0x7FF {
        Some("a standard id has 11 bits")
    } else if frame.len > frame.max_len() {
        Some(if frame.fd {
            "an FD frame has at most 64 data bytes"
        } else {
            "a classic frame has at most 8 data bytes"
        })
    } else if frame.fd && frame.remote {
        Some("an FD frame has no remote form")
    } else {
        None
    }
}

/// Appends `entry` as a candump line (with its line break) to `out`.
pub fn write_line(out: &mut String, entry: &Entry) -> Result<(), CandumpError> {
    let f = &entry.frame;
    if let Some(reason) = unwritable(f) {
        return Err(CandumpError::Unwritable {
            id: f.id,
            interface: entry.interface.clone(),
            wall_time_us: entry.wall_time_us,
            reason,
        });
    }
    let seconds = entry.wall_time_us / 1_000_000;
    let micros = entry.wall_time_us % 1_000_000;
    // Writing to a String cannot fail.
    let _ = write!(out, "({seconds:010}.{micros:06}) {} ", entry.interface);
    let _ = if f.extended {
        write!(out, "{:08X}#", f.id)
    } else {
        write!(out, "{:03X}#", f.id)
    };
    if f.fd {
        out.push_str("#0");
    }
    if f.remote {
        out.push('R');
        if f.len != 0 {
            let _ = write!(out, "{}", f.len);
        }
    } else {
        for b in f.payload() {
            let _ = write!(out, "{b:02X}");
        }
    }
    out.push('\n');
    Ok(())
}

/// The interface labels of one bus in a candump file: the emulator's frames under
/// [`Labels::tx`], the frames it received under [`Labels::rx`] (the same with [`RX_SUFFIX`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Labels {
    tx: String,
    rx: String,
}

impl Labels {
    /// The labels of `interface`: a name of at most [`MAX_INTERFACE_CHARS`] characters,
    /// without white space, that does not itself end with [`RX_SUFFIX`].
    pub fn new(interface: &str) -> Result<Labels, CandumpError> {
        let bad = |reason: String| CandumpError::Interface {
            name: interface.to_string(),
            reason,
        };
        if interface.is_empty() {
            return Err(bad("empty".into()));
        }
        if interface
            .chars()
            .any(|c| c.is_whitespace() || c.is_control())
        {
            return Err(bad("has white space".into()));
        }
        if interface.chars().count() > MAX_INTERFACE_CHARS {
            return Err(bad(format!(
                "longer than {MAX_INTERFACE_CHARS} characters: with {RX_SUFFIX:?} it would not fit a Linux interface name (15)"
            )));
        }
        if interface.ends_with(RX_SUFFIX) {
            return Err(bad(format!(
                "ends with {RX_SUFFIX:?}, the suffix of the received frames' label"
            )));
        }
        Ok(Labels {
            tx: interface.to_string(),
            rx: format!("{interface}{RX_SUFFIX}"),
        })
    }

    /// The labels of a run on `can_bus` (its `touchdown.run` metadata): that interface, or
    /// [`DEFAULT_INTERFACE`] for the in-process `loopback` bus or none.
    pub fn for_bus(can_bus: Option<&str>) -> Result<Labels, CandumpError> {
        match can_bus {
            None | Some("") | Some("loopback") => Labels::new(DEFAULT_INTERFACE),
            Some(bus) => Labels::new(bus),
        }
    }

    /// The label of the emulator's frames.
    pub fn tx(&self) -> &str {
        &self.tx
    }

    /// The label of the frames the emulator received.
    pub fn rx(&self) -> &str {
        &self.rx
    }

    /// The label of a frame in `direction`.
    pub fn of(&self, direction: CanDirection) -> &str {
        match direction {
            CanDirection::Tx => &self.tx,
            CanDirection::Rx => &self.rx,
        }
    }
}

/// A run log's frames as candump text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Export {
    /// The lines.
    pub text: String,
    /// Lines of frames the emulator sent.
    pub tx_frames: u64,
    /// Lines of frames it received.
    pub rx_frames: u64,
}

/// The frames of `records` (both directions, as a run log holds them, in file order) as
/// candump lines, merged in wall-time order (a stable sort: equal times keep their order),
/// labelled by `labels`; with `tx_only`, the emulator's frames only. Wall times are cut to
/// whole microseconds, candump's resolution.
pub fn export(
    records: &[CanRecord],
    labels: &Labels,
    tx_only: bool,
) -> Result<Export, CandumpError> {
    let mut order: Vec<&CanRecord> = records
        .iter()
        .filter(|r| !tx_only || r.direction == CanDirection::Tx)
        .collect();
    order.sort_by_key(|r| r.wall_time_ns);
    let mut out = Export {
        text: String::with_capacity(order.len() * 48),
        tx_frames: 0,
        rx_frames: 0,
    };
    for r in order {
        let entry = Entry {
            wall_time_us: r.wall_time_ns / 1000,
            interface: labels.of(r.direction).to_string(),
            frame: r.frame,
        };
        write_line(&mut out.text, &entry)?;
        match r.direction {
            CanDirection::Tx => out.tx_frames += 1,
            CanDirection::Rx => out.rx_frames += 1,
        }
    }
    Ok(out)
}

/// A candump file read as run-log records.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The frames in file order, with their direction; simulated time = wall time since the
    /// earliest frame.
    pub records: Vec<CanRecord>,
    /// The label of the emulator's frames, when the file has touchdown's labels (or one was
    /// given).
    pub tx_interface: Option<String>,
    /// Every interface label of a frame, in the order they first appear.
    pub interfaces: Vec<String>,
    /// Frames whose direction came from their id (no touchdown label).
    pub by_id: u64,
    /// CAN error frames, skipped.
    pub error_frames: u64,
    /// Lines that were not frame lines, skipped.
    pub skipped_lines: u64,
}

impl Imported {
    /// The bus to record in the run log's metadata: the emulator's interface, else the
    /// file's first interface.
    pub fn can_bus(&self) -> Option<&str> {
        self.tx_interface
            .as_deref()
            .or_else(|| self.interfaces.first().map(String::as_str))
    }
}

/// Whether the emulator sends the message with this id (an `EMU_*` message of the DBC).
pub fn sent_by_emulator(protocol: &Protocol, frame: &Frame) -> bool {
    use MessageKind::*;
    !frame.extended
        && matches!(
            protocol.kind_of(frame.id),
            Some(
                EmuPosA
                    | EmuPosB
                    | EmuSpeed
                    | EmuPower
                    | EmuTouchdown
                    | EmuAbHealth
                    | EmuAbDamage
                    | EmuHeartbeat
            )
        )
}

/// Reads the candump `text` (of the file `path`, named in errors) as run-log records. A
/// frame's direction: under `tx_interface` it was sent by the emulator, under
/// `tx_interface` + [`RX_SUFFIX`] received; without `tx_interface`, the file's first label that
/// ends with [`RX_SUFFIX`] names it. Frames under any other label (all of them in a file from
/// elsewhere) go by their id ([`sent_by_emulator`]). A file without a frame is an error.
pub fn import(
    text: &str,
    path: &Path,
    tx_interface: Option<&str>,
    protocol: &Protocol,
) -> Result<Imported, CandumpError> {
    let mut entries = Vec::new();
    let mut error_frames = 0;
    let mut skipped_lines = 0;
    let mut interfaces: Vec<String> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let parsed = parse_line(line).map_err(|reason| CandumpError::Line {
            path: path.to_path_buf(),
            line: i + 1,
            reason,
        })?;
        match parsed {
            Line::Frame(e) => {
                if !interfaces.contains(&e.interface) {
                    interfaces.push(e.interface.clone());
                }
                entries.push(e);
            }
            Line::ErrorFrame { .. } => error_frames += 1,
            Line::Skipped => skipped_lines += 1,
        }
    }
    if entries.is_empty() {
        return Err(CandumpError::NoFrames {
            path: path.to_path_buf(),
            lines: text.lines().count(),
            error_frames,
        });
    }
    let tx_interface = tx_interface.map(str::to_string).or_else(|| {
        interfaces
            .iter()
            .filter_map(|l| l.strip_suffix(RX_SUFFIX))
            .find(|base| !base.is_empty())
            .map(str::to_string)
    });
    let rx_interface = tx_interface.as_ref().map(|t| format!("{t}{RX_SUFFIX}"));
    let origin_us = entries.iter().map(|e| e.wall_time_us).min().unwrap_or(0);
    let mut by_id = 0;
    let records = entries
        .into_iter()
        .map(|e| {
            let direction = if tx_interface.as_ref() == Some(&e.interface) {
                CanDirection::Tx
            } else if rx_interface.as_ref() == Some(&e.interface) {
                CanDirection::Rx
            } else {
                by_id += 1;
                if sent_by_emulator(protocol, &e.frame) {
                    CanDirection::Tx
                } else {
                    CanDirection::Rx
                }
            };
            CanRecord {
                direction,
                wall_time_ns: e.wall_time_us.saturating_mul(1000),
                sim_time_s: (e.wall_time_us - origin_us) as f64 / 1e6,
                frame: e.frame,
            }
        })
        .collect();
    Ok(Imported {
        records,
        tx_interface,
        interfaces,
        by_id,
        error_frames,
        skipped_lines,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_of(line: &str) -> Entry {
        match parse_line(line) {
            Ok(Line::Frame(e)) => e,
            other => panic!("{line}: {other:?}"),
        }
    }

    fn error_of(line: &str) -> LineError {
        match parse_line(line) {
            Err(e) => e,
            Ok(other) => panic!("{line}: accepted as {other:?}"),
        }
    }

    fn written(entry: &Entry) -> String {
        let mut s = String::new();
        write_line(&mut s, entry).expect("writable");
        s
    }

    #[test]
    fn standard_data_frame() {
        let e = frame_of("(1436509052.249713) vcan0 044#2A366C2BBA");
        assert_eq!(e.wall_time_us, 1_436_509_052_249_713);
        assert_eq!(e.interface, "vcan0");
        assert_eq!(
            e.frame,
            Frame::standard(0x044, &[0x2A, 0x36, 0x6C, 0x2B, 0xBA])
        );
        assert_eq!(written(&e), "(1436509052.249713) vcan0 044#2A366C2BBA\n");
    }

    /// can-utils' FD form, `ID##F` then up to 64 bytes (lib.c `parse_canframe`): read with any
    /// flags, written with flags 0.
    #[test]
    fn fd_frames_read_and_write() {
        let data: String = (0u8..12).map(|b| format!("{b:02X}")).collect();
        let e = frame_of(&format!("(1.000000) vcan0 200##1{data}"));
        assert!(e.frame.fd && !e.frame.remote && !e.frame.extended);
        assert_eq!(e.frame.payload(), (0u8..12).collect::<Vec<_>>().as_slice());
        assert_eq!(
            written(&e),
            format!("(0000000001.000000) vcan0 200##0{data}\n")
        );
        let full: String = (0u8..64).map(|b| format!("{b:02x}")).collect();
        let e = frame_of(&format!("(1.000000) vcan0 12345678##0{full}"));
        assert!(e.frame.fd && e.frame.extended);
        assert_eq!(e.frame.len, 64);
        assert!(matches!(
            error_of(&format!("(1.000000) vcan0 200##0{full}00")),
            LineError::Data { .. }
        ));
    }

    #[test]
    fn extended_empty_and_eight_bytes() {
        let e = frame_of("(0000000001.000002) can1 1ABCDEF0#");
        assert!(e.frame.extended);
        assert_eq!((e.frame.id, e.frame.len), (0x1ABC_DEF0, 0));
        assert_eq!(written(&e), "(0000000001.000002) can1 1ABCDEF0#\n");
        let e = frame_of("(1.000000) vcan0 7FF#0001020304050607");
        assert_eq!(e.frame.payload(), &[0, 1, 2, 3, 4, 5, 6, 7]);
        // Seconds are zero-padded to 10 digits on writing.
        assert_eq!(
            written(&e),
            "(0000000001.000000) vcan0 7FF#0001020304050607\n"
        );
        // An 8-digit id is extended even when small.
        let e = frame_of("(1.000000) vcan0 00000123#11");
        assert!(e.frame.extended);
        assert_eq!(written(&e), "(0000000001.000000) vcan0 00000123#11\n");
    }

    #[test]
    fn remote_frames_with_and_without_length() {
        let e = frame_of("(1700000000.000001) vcan0 123#R");
        assert!(e.frame.remote);
        assert_eq!(e.frame.len, 0);
        assert_eq!(written(&e), "(1700000000.000001) vcan0 123#R\n");
        let e = frame_of("(1700000000.000001) vcan0 123#r8");
        assert!(e.frame.remote);
        assert_eq!(e.frame.len, 8);
        assert_eq!(written(&e), "(1700000000.000001) vcan0 123#R8\n");
        let e = frame_of("(1700000000.000001) vcan0 1234ABCD#R3");
        assert!(e.frame.remote && e.frame.extended);
        assert_eq!(written(&e), "(1700000000.000001) vcan0 1234ABCD#R3\n");
    }

    #[test]
    fn lenient_forms_are_read() {
        // Lowercase hex, separators, candump -x's direction flag, CRLF, padded interface.
        let e = frame_of("(1700000000.500000)  vcan0 1a0#de.ad.be.ef R\r");
        assert_eq!(e.frame.id, 0x1A0);
        assert_eq!(e.frame.payload(), &[0xDE, 0xAD, 0xBE, 0xEF]);
        assert_eq!(written(&e), "(1700000000.500000) vcan0 1A0#DEADBEEF\n");
        assert_eq!(frame_of("(1.000000) vcan0 100#00 T").frame.len, 1);
    }

    #[test]
    fn non_frame_lines_are_skipped_and_error_frames_told_apart() {
        for line in [
            "",
            "   ",
            "# a comment",
            "DROPCOUNT: dropped 3 CAN frames",
            " (1.000000) vcan0 123#",
        ] {
            assert_eq!(parse_line(line), Ok(Line::Skipped), "{line:?}");
        }
        assert_eq!(
            parse_line("(1.000000) vcan0 20000004#0004000000000000"),
            Ok(Line::ErrorFrame {
                wall_time_us: 1_000_000,
                interface: "vcan0".into()
            })
        );
    }

    #[test]
    fn bad_lines_say_what_is_wrong() {
        assert!(matches!(
            error_of("(1.5) vcan0 123#"),
            LineError::Timestamp { .. }
        ));
        assert!(matches!(
            error_of("(1.0000001) vcan0 123#"),
            LineError::Timestamp { .. }
        ));
        assert!(matches!(
            error_of("(abc.000000) vcan0 123#"),
            LineError::Timestamp { .. }
        ));
        assert!(matches!(
            error_of("(1.000000 vcan0 123#"),
            LineError::Timestamp { .. }
        ));
        assert!(matches!(
            error_of("(99999999999999999999.000000) vcan0 123#"),
            LineError::Timestamp { .. }
        ));
        assert_eq!(
            error_of("(1.000000)"),
            LineError::Missing { field: "interface" }
        );
        assert_eq!(
            error_of("(1.000000) vcan0"),
            LineError::Missing { field: "frame" }
        );
        assert!(matches!(
            error_of("(1.000000) vcan0 123"),
            LineError::Id { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 12#00"),
            LineError::Id { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 12G#00"),
            LineError::Id { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 12345#00"),
            LineError::Id { .. }
        ));
        assert_eq!(
            error_of("(1.000000) vcan0 800#00"),
            LineError::IdRange {
                text: "800#00".into(),
                id: 0x800,
                bits: 11
            }
        );
        assert!(matches!(
            error_of("(1.000000) vcan0 C0000000#00"),
            LineError::IdRange { bits: 29, .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 123##AABB"),
            LineError::Data { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 123##"),
            LineError::FdFlags { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 123#R9"),
            LineError::RemoteLength { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 123#R12"),
            LineError::RemoteLength { .. }
        ));
        assert!(matches!(
            error_of("(1.000000) vcan0 123#0011223344556677_F"),
            LineError::RawDlc { .. }
        ));
        let odd = error_of("(1.000000) vcan0 123#ABC");
        assert!(
            odd.to_string().contains("odd number of hex digits (3)"),
            "{odd}"
        );
        let not_hex = error_of("(1.000000) vcan0 123#ZZ");
        assert!(
            not_hex.to_string().contains("'Z', not a hex digit"),
            "{not_hex}"
        );
        let long = error_of("(1.000000) vcan0 123#001122334455667788");
        assert!(long.to_string().contains("9 bytes"), "{long}");
        assert!(matches!(
            error_of("(1.000000) vcan0 123#00 X"),
            LineError::Trailing { .. }
        ));
    }

    #[test]
    fn unwritable_frames_are_refused() {
        let entry = |frame| Entry {
            wall_time_us: 1,
            interface: "vcan0".into(),
            frame,
        };
        let mut s = String::new();
        for f in [
            Frame {
                id: 0x800,
                ..Frame::default()
            },
            Frame {
                id: 0x2000_0000,
                extended: true,
                ..Frame::default()
            },
            Frame {
                id: 0x100,
                len: 9,
                ..Frame::default()
            },
        ] {
            assert!(matches!(
                write_line(&mut s, &entry(f)),
                Err(CandumpError::Unwritable { .. })
            ));
        }
        assert!(s.is_empty());
    }

    #[test]
    fn labels() {
        let l = Labels::for_bus(Some("loopback")).expect("labels");
        assert_eq!((l.tx(), l.rx()), ("vcan0", "vcan0-rx"));
        assert_eq!(
            Labels::for_bus(Some("can1")).expect("labels").rx(),
            "can1-rx"
        );
        assert_eq!(Labels::for_bus(None).expect("labels").tx(), "vcan0");
        for bad in ["", "has space", "x-rx", "thirteen-char"] {
            assert!(Labels::new(bad).is_err(), "{bad:?}");
        }
        assert!(Labels::new("twelve-chars").is_ok());
    }

    fn record(direction: CanDirection, wall_time_ns: u64, id: u16, data: &[u8]) -> CanRecord {
        CanRecord {
            direction,
            wall_time_ns,
            sim_time_s: 0.0,
            frame: Frame::standard(id, data),
        }
    }

    #[test]
    fn export_merges_in_wall_time_order_and_import_restores_directions() {
        let protocol = Protocol::embedded().expect("protocol");
        let records = [
            record(CanDirection::Tx, 1_000_002_000, 0x100, &[1]),
            record(CanDirection::Rx, 1_000_001_999, 0x200, &[2]),
            // Same wall time as the first: after it (file order).
            record(CanDirection::Rx, 1_000_002_000, 0x2F0, &[3]),
        ];
        let labels = Labels::new("vcan0").expect("labels");
        let out = export(&records, &labels, false).expect("export");
        assert_eq!(
            out.text,
            "(0000000001.000001) vcan0-rx 200#02\n\
             (0000000001.000002) vcan0 100#01\n\
             (0000000001.000002) vcan0-rx 2F0#03\n"
        );
        assert_eq!((out.tx_frames, out.rx_frames), (1, 2));
        let tx_only = export(&records, &labels, true).expect("export");
        assert_eq!(tx_only.text, "(0000000001.000002) vcan0 100#01\n");

        let back = import(&out.text, Path::new("x.log"), None, &protocol).expect("import");
        assert_eq!(back.tx_interface.as_deref(), Some("vcan0"));
        assert_eq!(back.by_id, 0);
        let dirs: Vec<_> = back.records.iter().map(|r| r.direction).collect();
        assert_eq!(dirs, [CanDirection::Rx, CanDirection::Tx, CanDirection::Rx]);
        assert_eq!(back.records[0].sim_time_s, 0.0);
        assert_eq!(back.records[1].sim_time_s, 1e-6);
        assert_eq!(back.records[1].wall_time_ns, 1_000_002_000);
        let again = export(&back.records, &labels, false).expect("export");
        assert_eq!(again.text, out.text);
    }

    #[test]
    fn foreign_logs_go_by_message_id() {
        let protocol = Protocol::embedded().expect("protocol");
        let text = "(1.000000) can0 100#0011223344556677\n\
                    (1.000100) can0 200#0011223344556677\n\
                    (1.000200) can0 12345678#\n\
                    (1.000300) can0 123#\n";
        let back = import(text, Path::new("bus.log"), None, &protocol).expect("import");
        let dirs: Vec<_> = back.records.iter().map(|r| r.direction).collect();
        assert_eq!(
            dirs,
            [
                CanDirection::Tx,
                CanDirection::Rx,
                CanDirection::Rx,
                CanDirection::Rx
            ]
        );
        assert_eq!(back.by_id, 4);
        assert_eq!(back.tx_interface, None);
        assert_eq!(back.can_bus(), Some("can0"));
        // Named, the interface is the emulator's: all its frames are tx.
        let named = import(text, Path::new("bus.log"), Some("can0"), &protocol).expect("import");
        assert!(
            named
                .records
                .iter()
                .all(|r| r.direction == CanDirection::Tx)
        );
        assert_eq!(named.by_id, 0);
    }

    #[test]
    fn a_bad_line_names_the_file_and_line() {
        let protocol = Protocol::embedded().expect("protocol");
        let text = "(1.000000) vcan0 100#00\n\n(1.000001) vcan0 100#0\n";
        let err = import(text, Path::new("run.log"), None, &protocol).expect_err("rejected");
        let message = err.to_string();
        assert!(
            message.starts_with("run.log:3: frame \"100#0\""),
            "{message}"
        );
        assert!(err.is_bad_input());
    }
}
