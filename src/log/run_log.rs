//! The MCAP log of a real-time emulator run, and the logger thread that writes it.
//!
//! The solver thread pushes [`LogRecord`]s into a bounded queue with `try_send` (a full queue is
//! counted, never waited on); the logger thread drains it into a [`RunLog`]. A write failure
//! (disk full) stops the writing, not the draining, so the solver never blocks on the log.
//!
//! Log time: simulated time in nanoseconds for state, thermal, event and CAN messages; the
//! step's deadline on the loop's clock for `/rt/timing`. CAN messages carry the wall clock of the
//! bridge (ns since the Unix epoch) as their publish time and in their `wall_time_ns`. State messages hold no wall-clock time, so equal
//! records give byte-identical messages. Sequence numbers count from 1 on each channel, so a
//! reader sees gaps per channel.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, TryRecvError};
use serde::Serialize;

use super::{CHUNK_SIZE_BYTES, LogError};
use crate::can::codec::MAX_DATA_BYTES;
use crate::can::record::{CanDirection, CanRecord};
use crate::emulator::record::{Event, EventKind, LogRecord, StateSample, ThermalSample, flags};
use crate::rt::timing::StepTiming;
use crate::sim::reduced::BEARINGS;

/// Topic of the rotor: spin, journal orbits, magnetic bearings, bus and flags.
pub const TOPIC_ROTOR: &str = "/rotor/state";
/// Topic of the auxiliary bearings' contacts and outer races.
pub const TOPIC_CONTACT: &str = "/ab/contact";
/// Topic of the damper film forces (zero without a damper).
pub const TOPIC_SFD: &str = "/sfd/force";
/// Topic of the bearings' thermal networks.
pub const TOPIC_THERMAL: &str = "/ab/thermal";
/// Topic of the solver's per-step timing.
pub const TOPIC_TIMING: &str = "/rt/timing";
/// Topic of events.
pub const TOPIC_EVENTS: &str = "/events";

/// Topic of the CAN frames the bridge received.
pub const TOPIC_CAN_RX: &str = "/can/rx";
/// Topic of the CAN frames the bridge sent.
pub const TOPIC_CAN_TX: &str = "/can/tx";

/// Topic of the controller commands the solver applied.
pub const TOPIC_COMMANDS: &str = "/ctrl/commands";

/// Name of the logger thread.
pub const LOGGER_THREAD_NAME: &str = "touchdown-logger";

const SCHEMA_ROTOR: &str = r#"{"type":"object","title":"touchdown.RotorState","properties":{"step":{"type":"integer"},"time_s":{"type":"number"},"spin_speed_rpm":{"type":"number"},"spin_angle_rad":{"type":"number"},"journals":{"type":"array","items":{"type":"object","properties":{"x_um":{"type":"number"},"y_um":{"type":"number"},"orbit_radius_um":{"type":"number"},"orbit_turns":{"type":"number","description":"the journal's orbit angle unwrapped since the start, in turns: rising with forward whirl, falling with backward"},"penetration_um":{"type":"number"}}}},"amb":{"type":"array","items":{"type":"object","properties":{"x_um":{"type":"number"},"y_um":{"type":"number"},"current_x_a":{"type":"number"},"current_y_a":{"type":"number"},"force_x_n":{"type":"number"},"force_y_n":{"type":"number"}}}},"bus_voltage_v":{"type":"number"},"substeps":{"type":"integer"},"flags":{"type":"object","properties":{"powered":{"type":"boolean"},"power_good":{"type":"boolean"},"amplifiers_enabled":{"type":"boolean"},"levitation_enabled":{"type":"boolean"},"contact_a":{"type":"boolean"},"contact_b":{"type":"boolean"},"backward_whirl":{"type":"boolean"}}}}}"#;
const SCHEMA_CONTACT: &str = r#"{"type":"object","title":"touchdown.BearingContact","properties":{"step":{"type":"integer"},"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"contact_force_n":{"type":"number"},"friction_force_n":{"type":"number"},"slip_m_s":{"type":"number"},"inner_speed_rpm":{"type":"number"},"outer_x_um":{"type":"number"},"outer_y_um":{"type":"number"},"ball_temperature_rise_c":{"type":"number"}}}}}}"#;
const SCHEMA_SFD: &str = r#"{"type":"object","title":"touchdown.SfdForce","properties":{"step":{"type":"integer"},"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"fx_n":{"type":"number"},"fy_n":{"type":"number"}}}}}}"#;
const SCHEMA_THERMAL: &str = r#"{"type":"object","title":"touchdown.BearingThermal","properties":{"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"inner_race_c":{"type":"number"},"balls_c":{"type":"number"},"outer_race_c":{"type":"number"},"housing_c":{"type":"number"},"shaft_c":{"type":"number"}}}}}}"#;
const SCHEMA_TIMING: &str = r#"{"type":"object","title":"touchdown.StepTiming","properties":{"step":{"type":"integer"},"deadline_ns":{"type":"integer"},"lateness_ns":{"type":"integer"},"compute_ns":{"type":"integer"},"period_ns":{"type":"integer"},"overruns":{"type":"integer"}}}"#;
const SCHEMA_EVENT: &str = r#"{"type":"object","title":"touchdown.Event","properties":{"time_s":{"type":"number"},"kind":{"type":"string"},"bearing":{"type":"integer"},"value":{"type":"number"}}}"#;
const SCHEMA_CAN: &str = r#"{"type":"object","title":"touchdown.CanFrame","properties":{"time_s":{"type":"number","description":"simulated time of the latest state at the bridge"},"wall_time_ns":{"type":"integer","description":"wall clock at the bridge, ns since the Unix epoch"},"id":{"type":"integer"},"extended":{"type":"boolean"},"remote":{"type":"boolean"},"fd":{"type":"boolean","description":"a CAN FD frame"},"len":{"type":"integer"},"data":{"type":"string","description":"data bytes, hex"}}}"#;

const SCHEMA_COMMAND: &str = r#"{"type":"object","title":"touchdown.Command","properties":{"step":{"type":"integer","description":"the command was applied before this step"},"time_s":{"type":"number"},"command":{"type":"object","properties":{"kind":{"type":"string"},"value":{}}}}}"#;

/// The channels, in the order of [`Channel`]: topic, schema name, JSON schema. Every message is
/// JSON (`json` message encoding, `jsonschema` schema encoding).
pub const CHANNELS: [(&str, &str, &str); 9] = [
    (TOPIC_ROTOR, "touchdown.RotorState", SCHEMA_ROTOR),
    (TOPIC_CONTACT, "touchdown.BearingContact", SCHEMA_CONTACT),
    (TOPIC_SFD, "touchdown.SfdForce", SCHEMA_SFD),
    (TOPIC_THERMAL, "touchdown.BearingThermal", SCHEMA_THERMAL),
    (TOPIC_TIMING, "touchdown.StepTiming", SCHEMA_TIMING),
    (TOPIC_EVENTS, "touchdown.Event", SCHEMA_EVENT),
    (TOPIC_CAN_RX, "touchdown.CanFrame", SCHEMA_CAN),
    (TOPIC_CAN_TX, "touchdown.CanFrame", SCHEMA_CAN),
    (TOPIC_COMMANDS, "touchdown.Command", SCHEMA_COMMAND),
];

#[derive(Clone, Copy)]
enum Channel {
    Rotor,
    Contact,
    Sfd,
    Thermal,
    Timing,
    Events,
    CanRx,
    CanTx,
    Commands,
}

/// What a run log records about its run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMeta {
    /// The resolved machine configuration (TOML).
    pub config_toml: String,
    /// The resolved scenario (TOML); empty for runs without one.
    pub scenario_toml: String,
    /// The configuration files as given: file name and contents, attached verbatim.
    pub attachments: Vec<(String, Vec<u8>)>,
    /// Solver step rate.
    pub rate_hz: f64,
    /// Whether the run used the virtual clock (as fast as possible) instead of the wall clock.
    pub virtual_time: bool,
    /// The command line of the run.
    pub command_line: String,
    /// The CAN bus of the bridge: an interface name, or `loopback` (in-process); `None`
    /// without a bridge.
    pub can_bus: Option<String>,
}

/// What [`RunLog::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunLogStats {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// File size.
    pub bytes: u64,
}

/// The first I/O error of a [`FileSink`].
type SharedIoError = Arc<Mutex<Option<io::Error>>>;

/// The file under the MCAP writer. It keeps the first I/O error, which the mcap crate may
/// report without its OS error (wrapped as a record error), so the log can say "No space left
/// on device".
struct FileSink {
    file: BufWriter<File>,
    error: SharedIoError,
}

impl FileSink {
    fn keep<T>(&self, result: io::Result<T>) -> io::Result<T> {
        result.map_err(|e| {
            if e.kind() == io::ErrorKind::Interrupted {
                return e; // retried by `write_all`, not a failure
            }
            let copy = match e.raw_os_error() {
                Some(code) => io::Error::from_raw_os_error(code),
                None => io::Error::new(e.kind(), e.to_string()),
            };
            let mut first = self.error.lock().unwrap_or_else(PoisonError::into_inner);
            first.get_or_insert(e);
            copy
        })
    }
}

impl Write for FileSink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let r = self.file.write(buf);
        self.keep(r)
    }

    fn flush(&mut self) -> io::Result<()> {
        let r = self.file.flush();
        self.keep(r)
    }
}

impl Seek for FileSink {
    fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
        let r = self.file.seek(pos);
        self.keep(r)
    }
}

/// An MCAP error of `path`, as the I/O error under it if the file failed.
fn mcap_error(path: &Path, io_error: &SharedIoError, cause: mcap::McapError) -> LogError {
    let io = io_error
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .take();
    match (io, cause) {
        (Some(cause), _) | (None, mcap::McapError::Io(cause)) => LogError::Io {
            path: path.to_path_buf(),
            cause,
        },
        (None, cause) => LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        },
    }
}

/// What sees each message after the log has written it (the live view, [`crate::live`]). It
/// runs on the logger's thread, never on the solver's.
pub trait LogTap: Send {
    /// A message on `topic` at `log_time_ns`, its JSON exactly as written.
    fn message(&mut self, topic: &'static str, log_time_ns: u64, json: &[u8]);
    /// A state sample, after its three messages.
    fn state(&mut self, sample: &StateSample);
}

/// An open run log. Dropped unfinished, it still gets its MCAP summary section, but no
/// `touchdown.summary`.
pub struct RunLog {
    tap: Option<Box<dyn LogTap>>,
    path: PathBuf,
    writer: mcap::Writer<FileSink>,
    io_error: SharedIoError,
    channels: [u16; CHANNELS.len()],
    sequences: [u32; CHANNELS.len()],
    messages: u64,
    buffer: Vec<u8>,
}

/// What the logger thread hands back when its queue closes.
pub struct LoggerReport {
    /// The log, still open: [`RunLog::finish`] it with the run's summary.
    pub log: RunLog,
    /// Records received from the queue, written or not.
    pub records: u64,
    /// Messages written to the log.
    pub messages: u64,
    /// Records not written because of [`Self::error`]: the one that failed and all after it.
    pub records_lost: u64,
    /// The first write error; no record after it was written.
    pub error: Option<LogError>,
}

/// Media type of an attached configuration file, from its extension.
fn media_type(name: &str) -> &'static str {
    match Path::new(name).extension().and_then(|e| e.to_str()) {
        Some("toml") => "application/toml",
        Some("dbc") | Some("txt") => "text/plain",
        Some("json") => "application/json",
        _ => "application/octet-stream",
    }
}

/// Simulated seconds as log time in nanoseconds (negative and NaN become 0).
fn log_time_ns(time_s: f64) -> u64 {
    (time_s * 1e9).round().max(0.0) as u64
}

const RPM_PER_RAD_S: f64 = 30.0 / std::f64::consts::PI;

#[derive(Serialize)]
struct JournalMsg {
    x_um: f64,
    y_um: f64,
    orbit_radius_um: f64,
    orbit_turns: f64,
    penetration_um: f64,
}

#[derive(Serialize)]
struct AmbMsg {
    x_um: f64,
    y_um: f64,
    current_x_a: f64,
    current_y_a: f64,
    force_x_n: f64,
    force_y_n: f64,
}

#[derive(Serialize)]
struct FlagsMsg {
    powered: bool,
    power_good: bool,
    amplifiers_enabled: bool,
    levitation_enabled: bool,
    contact_a: bool,
    contact_b: bool,
    backward_whirl: bool,
}

#[derive(Serialize)]
struct RotorMsg {
    step: u64,
    time_s: f64,
    spin_speed_rpm: f64,
    spin_angle_rad: f64,
    journals: [JournalMsg; BEARINGS],
    amb: [AmbMsg; BEARINGS],
    bus_voltage_v: f64,
    substeps: u32,
    flags: FlagsMsg,
}

#[derive(Serialize)]
struct ContactMsg {
    contact_force_n: f64,
    friction_force_n: f64,
    slip_m_s: f64,
    inner_speed_rpm: f64,
    outer_x_um: f64,
    outer_y_um: f64,
    ball_temperature_rise_c: f64,
}

#[derive(Serialize)]
struct SfdMsg {
    fx_n: f64,
    fy_n: f64,
}

#[derive(Serialize)]
struct PerBearing<T> {
    step: u64,
    time_s: f64,
    bearings: [T; BEARINGS],
}

#[derive(Serialize)]
struct ThermalLumps {
    inner_race_c: f64,
    balls_c: f64,
    outer_race_c: f64,
    housing_c: f64,
    shaft_c: f64,
}

#[derive(Serialize)]
struct ThermalMsg {
    time_s: f64,
    bearings: [ThermalLumps; BEARINGS],
}

#[derive(Serialize)]
struct EventMsg {
    time_s: f64,
    kind: EventKind,
    #[serde(skip_serializing_if = "Option::is_none")]
    bearing: Option<u8>,
    #[serde(skip_serializing_if = "Option::is_none")]
    value: Option<f64>,
}

#[derive(Serialize)]
struct CommandMsg {
    step: u64,
    time_s: f64,
    command: crate::emulator::Command,
}

#[derive(Serialize)]
struct CanMsg {
    time_s: f64,
    wall_time_ns: u64,
    id: u32,
    extended: bool,
    remote: bool,
    fd: bool,
    len: u8,
    data: HexBytes,
}

/// Data bytes as lowercase hex, without an allocation.
struct HexBytes([u8; MAX_DATA_BYTES], u8);

impl Serialize for HexBytes {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        const DIGITS: &[u8; 16] = b"0123456789abcdef";
        let mut text = [0u8; 2 * MAX_DATA_BYTES];
        let len = usize::from(self.1).min(MAX_DATA_BYTES);
        for (pair, b) in text.chunks_exact_mut(2).zip(&self.0[..len]) {
            pair[0] = DIGITS[usize::from(b >> 4)];
            pair[1] = DIGITS[usize::from(b & 0xF)];
        }
        // Only ASCII hex digits were written.
        serializer.serialize_str(std::str::from_utf8(&text[..2 * len]).unwrap_or_default())
    }
}

fn can_msg(c: &CanRecord) -> CanMsg {
    CanMsg {
        time_s: c.sim_time_s,
        wall_time_ns: c.wall_time_ns,
        id: c.frame.id,
        extended: c.frame.extended,
        remote: c.frame.remote,
        fd: c.frame.fd,
        len: c.frame.len,
        data: HexBytes(c.frame.data, c.frame.payload().len() as u8),
    }
}

/// The `/rotor/state`, `/ab/contact` and `/sfd/force` messages of a state sample, exactly as
/// the log writes them (for replay's bit-for-bit comparison).
pub fn state_messages(s: &StateSample) -> [(&'static str, Vec<u8>); 3] {
    let json = |v: serde_json::Result<Vec<u8>>| v.unwrap_or_default();
    [
        (TOPIC_ROTOR, json(serde_json::to_vec(&rotor_msg(s)))),
        (TOPIC_CONTACT, json(serde_json::to_vec(&contact_msg(s)))),
        (TOPIC_SFD, json(serde_json::to_vec(&sfd_msg(s)))),
    ]
}

fn rotor_msg(s: &StateSample) -> RotorMsg {
    let journal = |b: usize| JournalMsg {
        x_um: s.journal_xy_m[b][0] * 1e6,
        y_um: s.journal_xy_m[b][1] * 1e6,
        orbit_radius_um: s.orbit_radius_m[b] * 1e6,
        orbit_turns: s.orbit_angle_rad[b] / std::f64::consts::TAU,
        penetration_um: s.penetration_m[b] * 1e6,
    };
    let amb = |b: usize| AmbMsg {
        x_um: s.amb_xy_m[b][0] * 1e6,
        y_um: s.amb_xy_m[b][1] * 1e6,
        current_x_a: s.amb_current_a[b][0],
        current_y_a: s.amb_current_a[b][1],
        force_x_n: s.amb_force_n[b][0],
        force_y_n: s.amb_force_n[b][1],
    };
    let has = |bit: u32| s.flags & bit != 0;
    RotorMsg {
        step: s.step,
        time_s: s.sim_time_s,
        spin_speed_rpm: s.spin_speed_rad_s * RPM_PER_RAD_S,
        spin_angle_rad: s.spin_angle_rad,
        journals: std::array::from_fn(journal),
        amb: std::array::from_fn(amb),
        bus_voltage_v: s.bus_voltage_v,
        substeps: s.substeps,
        flags: FlagsMsg {
            powered: has(flags::POWERED),
            power_good: has(flags::POWER_GOOD),
            amplifiers_enabled: has(flags::AMPLIFIERS_ENABLED),
            levitation_enabled: has(flags::LEVITATION_ENABLED),
            contact_a: has(flags::CONTACT_A),
            contact_b: has(flags::CONTACT_B),
            backward_whirl: has(flags::BACKWARD_WHIRL),
        },
    }
}

fn contact_msg(s: &StateSample) -> PerBearing<ContactMsg> {
    PerBearing {
        step: s.step,
        time_s: s.sim_time_s,
        bearings: std::array::from_fn(|b| ContactMsg {
            contact_force_n: s.contact_force_n[b],
            friction_force_n: s.friction_force_n[b],
            slip_m_s: s.slip_m_s[b],
            inner_speed_rpm: s.inner_speed_rad_s[b] * RPM_PER_RAD_S,
            outer_x_um: s.outer_xy_m[b][0] * 1e6,
            outer_y_um: s.outer_xy_m[b][1] * 1e6,
            ball_temperature_rise_c: s.ball_temperature_rise_c[b],
        }),
    }
}

fn sfd_msg(s: &StateSample) -> PerBearing<SfdMsg> {
    PerBearing {
        step: s.step,
        time_s: s.sim_time_s,
        bearings: std::array::from_fn(|b| SfdMsg {
            fx_n: s.sfd_force_n[b][0],
            fy_n: s.sfd_force_n[b][1],
        }),
    }
}

fn thermal_msg(t: &ThermalSample) -> ThermalMsg {
    ThermalMsg {
        time_s: t.sim_time_s,
        bearings: std::array::from_fn(|b| {
            let [inner_race_c, balls_c, outer_race_c, housing_c, shaft_c] = t.temperatures_c[b];
            ThermalLumps {
                inner_race_c,
                balls_c,
                outer_race_c,
                housing_c,
                shaft_c,
            }
        }),
    }
}

fn event_msg(e: &Event) -> EventMsg {
    EventMsg {
        time_s: e.sim_time_s,
        kind: e.kind,
        bearing: e.bearing,
        value: e.value,
    }
}

impl RunLog {
    /// Creates the file, its schemas and channels, the `touchdown.run` metadata (version, rate,
    /// clock, command line, resolved configuration) and one attachment per given file.
    pub fn create(path: &Path, meta: &RunMeta) -> Result<Self, LogError> {
        let io_error = SharedIoError::default();
        let mc = |cause| mcap_error(path, &io_error, cause);
        let file = File::create(path).map_err(|cause| LogError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(format!("touchdown {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE_BYTES))
            .create(FileSink {
                file: BufWriter::new(file),
                error: Arc::clone(&io_error),
            })
            .map_err(mc)?;
        let mut channels = [0u16; CHANNELS.len()];
        for (id, (topic, schema_name, schema)) in channels.iter_mut().zip(CHANNELS) {
            let schema_id = writer
                .add_schema(schema_name, "jsonschema", schema.as_bytes())
                .map_err(mc)?;
            *id = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(mc)?;
        }
        let fields = [
            ("version", env!("CARGO_PKG_VERSION").to_string()),
            ("kind", "real-time run".to_string()),
            ("rate_hz", meta.rate_hz.to_string()),
            ("virtual_time", meta.virtual_time.to_string()),
            ("command_line", meta.command_line.clone()),
            ("config_toml", meta.config_toml.clone()),
            ("scenario_toml", meta.scenario_toml.clone()),
            ("can_bus", meta.can_bus.clone().unwrap_or_default()),
        ];
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "touchdown.run".to_string(),
                metadata: fields.map(|(k, v)| (k.to_string(), v)).into(),
            })
            .map_err(mc)?;
        for (name, data) in &meta.attachments {
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: name.clone(),
                    media_type: media_type(name).to_string(),
                    data: std::borrow::Cow::Borrowed(data),
                })
                .map_err(mc)?;
        }
        Ok(Self {
            tap: None,
            path: path.to_path_buf(),
            writer,
            io_error,
            channels,
            sequences: [0; CHANNELS.len()],
            messages: 0,
            buffer: Vec::with_capacity(1024),
        })
    }

    /// Hands every message written from now on to `tap` as well.
    pub fn set_tap(&mut self, tap: Box<dyn LogTap>) {
        self.tap = Some(tap);
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes one message: `value` as JSON on `channel` at `log_time_ns`.
    fn put<T: Serialize>(
        &mut self,
        channel: Channel,
        log_time_ns: u64,
        value: &T,
    ) -> Result<(), LogError> {
        self.put_published(channel, log_time_ns, log_time_ns, value)
    }

    /// Writes one message with a publish time of its own.
    fn put_published<T: Serialize>(
        &mut self,
        channel: Channel,
        log_time_ns: u64,
        publish_time_ns: u64,
        value: &T,
    ) -> Result<(), LogError> {
        let c = channel as usize;
        let sequence = self.sequences[c].wrapping_add(1);
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, value).map_err(|e| LogError::BadMessage {
            path: self.path.clone(),
            topic: CHANNELS[c].0.to_string(),
            sequence,
            log_time_ns,
            reason: e.to_string(),
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[c],
            sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, &self.buffer)
            .map_err(|cause| mcap_error(&self.path, &self.io_error, cause))?;
        self.sequences[c] = sequence;
        self.messages += 1;
        if let Some(tap) = self.tap.as_mut() {
            tap.message(CHANNELS[c].0, log_time_ns, &self.buffer);
        }
        Ok(())
    }

    /// Writes one record: a state sample as `/rotor/state`, `/ab/contact` and `/sfd/force`
    /// messages; timing, thermal samples and events as one message each.
    pub fn write(&mut self, record: &LogRecord) -> Result<(), LogError> {
        match record {
            LogRecord::State(s) => {
                let t = log_time_ns(s.sim_time_s);
                self.put(Channel::Rotor, t, &rotor_msg(s))?;
                self.put(Channel::Contact, t, &contact_msg(s))?;
                self.put(Channel::Sfd, t, &sfd_msg(s))?;
                if let Some(tap) = self.tap.as_mut() {
                    tap.state(s);
                }
                Ok(())
            }
            LogRecord::Timing(timing) => {
                self.put::<StepTiming>(Channel::Timing, timing.deadline_ns, timing)
            }
            LogRecord::Thermal(t) => {
                self.put(Channel::Thermal, log_time_ns(t.sim_time_s), &thermal_msg(t))
            }
            LogRecord::Event(e) => {
                self.put(Channel::Events, log_time_ns(e.sim_time_s), &event_msg(e))
            }
            LogRecord::Command(c) => self.put(
                Channel::Commands,
                log_time_ns(c.sim_time_s),
                &CommandMsg {
                    step: c.step,
                    time_s: c.sim_time_s,
                    command: c.command,
                },
            ),
            LogRecord::Can(c) => {
                let channel = match c.direction {
                    CanDirection::Rx => Channel::CanRx,
                    CanDirection::Tx => Channel::CanTx,
                };
                self.put_published(
                    channel,
                    log_time_ns(c.sim_time_s),
                    c.wall_time_ns,
                    &can_msg(c),
                )
            }
        }
    }

    /// Writes `summary_json` as the `touchdown.summary` metadata (key `summary_json`), writes the
    /// summary section and indexes, and flushes and syncs the file.
    pub fn finish(mut self, summary_json: &serde_json::Value) -> Result<RunLogStats, LogError> {
        let mc = |cause| mcap_error(&self.path, &self.io_error, cause);
        let io = |cause| LogError::Io {
            path: self.path.clone(),
            cause,
        };
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "touchdown.summary".to_string(),
                metadata: [("summary_json".to_string(), summary_json.to_string())].into(),
            })
            .map_err(mc)?;
        self.writer.finish().map_err(mc)?;
        // `BufWriter`'s drop ignores a failed flush: flush explicitly to see it.
        let file = self
            .writer
            .into_inner()
            .file
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        let bytes = file.metadata().map_err(io)?.len();
        Ok(RunLogStats {
            path: self.path,
            messages: self.messages,
            bytes,
        })
    }
}

/// How long the logger sleeps when its queue is empty.
pub const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(1);

/// Starts the logger thread (named [`LOGGER_THREAD_NAME`]): it writes every record of `rx` to
/// `log` until every sender is dropped, then hands the log back in its report. After a write
/// error it writes nothing more but keeps draining the queue, so senders never find it stuck.
pub fn spawn_logger(
    rx: Receiver<LogRecord>,
    mut log: RunLog,
) -> Result<JoinHandle<LoggerReport>, LogError> {
    std::thread::Builder::new()
        .name(LOGGER_THREAD_NAME.to_string())
        .spawn(move || {
            let mut records = 0u64;
            let mut records_lost = 0u64;
            let mut error = None;
            // Polled, not blocked on: a sender then never has a sleeping receiver to wake, so
            // the solver's `try_send` stays free of system calls.
            loop {
                match rx.try_recv() {
                    Ok(record) => {
                        records += 1;
                        if error.is_none()
                            && let Err(e) = log.write(&record)
                        {
                            error = Some(e);
                        }
                        if error.is_some() {
                            records_lost += 1;
                        }
                    }
                    Err(TryRecvError::Empty) => std::thread::sleep(POLL_INTERVAL),
                    Err(TryRecvError::Disconnected) => break,
                }
            }
            LoggerReport {
                messages: log.messages,
                records,
                records_lost,
                error,
                log,
            }
        })
        .map_err(|cause| LogError::Thread { cause })
}
