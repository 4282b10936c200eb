//! The MCAP log of an offline drop, high-fidelity or reduced.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::json;

use super::{CHUNK_SIZE_BYTES, LogError};
use crate::config::{BallDynamics, DropConfig, MachineConfig};
use crate::sim::offline::DropModel;
use crate::sim::trace::{DropEvent, DropSample, DropSummary};

/// Topic of the rotor's spin and journal orbits.
pub const TOPIC_ROTOR: &str = "/rotor/state";
/// Topic of the auxiliary bearings' contacts, races and balls.
pub const TOPIC_CONTACT: &str = "/ab/contact";
/// Topic of the damper film forces.
pub const TOPIC_SFD: &str = "/sfd/force";
/// Topic of dissipated energy.
pub const TOPIC_ENERGY: &str = "/energy";
/// Topic of the bearings' temperatures and thermal growths.
pub const TOPIC_THERMAL: &str = "/ab/thermal";
/// Topic of events (first contact, whirl onset).
pub const TOPIC_EVENTS: &str = "/events";

const SCHEMA_ROTOR: &str = r#"{"type":"object","title":"touchdown.RotorState","properties":{"time_s":{"type":"number"},"spin_speed_rpm":{"type":"number"},"spin_angle_rad":{"type":"number"},"journals":{"type":"array","items":{"type":"object","properties":{"x_um":{"type":"number"},"y_um":{"type":"number"},"penetration_um":{"type":"number"}}}}}}"#;
const SCHEMA_CONTACT: &str = r#"{"type":"object","title":"touchdown.BearingContact","properties":{"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"contact_force_n":{"type":"number"},"friction_force_n":{"type":"number"},"slip_m_s":{"type":"number"},"inner_x_um":{"type":"number"},"inner_y_um":{"type":"number"},"inner_speed_rpm":{"type":"number"},"outer_x_um":{"type":"number"},"outer_y_um":{"type":"number"},"cage_angle_rad":{"type":"number"},"ball_inner_loads_n":{"type":"array","items":{"type":"number"}},"ball_inner_angles_deg":{"type":"array","items":{"type":"number"}}}}}}}"#;
const SCHEMA_SFD: &str = r#"{"type":"object","title":"touchdown.SfdForce","properties":{"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"fx_n":{"type":"number"},"fy_n":{"type":"number"}}}}}}"#;
const SCHEMA_ENERGY: &str = r#"{"type":"object","title":"touchdown.Energy","properties":{"time_s":{"type":"number"},"friction_j":{"type":"number"},"contact_damping_j":{"type":"number"},"drag_j":{"type":"number"},"sfd_j":{"type":"number"},"heat_to_ambient_j":{"type":"number"}}}"#;
const SCHEMA_THERMAL: &str = r#"{"type":"object","title":"touchdown.BearingThermal","properties":{"time_s":{"type":"number"},"bearings":{"type":"array","items":{"type":"object","properties":{"inner_race_c":{"type":"number"},"balls_c":{"type":"number"},"outer_race_c":{"type":"number"},"housing_c":{"type":"number"},"shaft_c":{"type":"number"},"inner_growth_um":{"type":"number"},"outer_growth_um":{"type":"number"},"ball_growth_um":{"type":"number"}}}}}}"#;
const SCHEMA_EVENT: &str = r#"{"type":"object","title":"touchdown.Event","properties":{"kind":{"type":"string"},"bearing":{"type":"integer"},"time_s":{"type":"number"}}}"#;

/// An open drop log.
pub struct DropLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; 6],
    sequence: u32,
    with_sfd: bool,
    /// The first write that failed, for [`DropLog::finish`].
    failed: Option<LogError>,
}

#[derive(Serialize)]
struct Journal {
    x_um: f64,
    y_um: f64,
    penetration_um: f64,
}

impl DropLog {
    /// Creates the file, its schemas and channels, and writes the resolved configuration as
    /// metadata and as an attachment.
    pub fn create(
        path: &Path,
        config: &MachineConfig,
        options: &DropConfig,
        fluid_inertia: bool,
        model: DropModel,
    ) -> Result<Self, LogError> {
        let io = |cause| LogError::Io {
            path: path.to_path_buf(),
            cause,
        };
        let mc = |cause| LogError::Mcap {
            path: path.to_path_buf(),
            cause,
        };
        let file = File::create(path).map_err(io)?;
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(format!("touchdown {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE_BYTES))
            .create(BufWriter::new(file))
            .map_err(mc)?;
        let mut channel = |topic: &str, schema_name: &str, schema: &str| -> Result<u16, LogError> {
            let id = writer
                .add_schema(schema_name, "jsonschema", schema.as_bytes())
                .map_err(mc)?;
            writer
                .add_channel(id, topic, "json", &BTreeMap::new())
                .map_err(mc)
        };
        let channels = [
            channel(TOPIC_ROTOR, "touchdown.RotorState", SCHEMA_ROTOR)?,
            channel(TOPIC_CONTACT, "touchdown.BearingContact", SCHEMA_CONTACT)?,
            channel(TOPIC_SFD, "touchdown.SfdForce", SCHEMA_SFD)?,
            channel(TOPIC_ENERGY, "touchdown.Energy", SCHEMA_ENERGY)?,
            channel(TOPIC_EVENTS, "touchdown.Event", SCHEMA_EVENT)?,
            channel(TOPIC_THERMAL, "touchdown.BearingThermal", SCHEMA_THERMAL)?,
        ];
        let resolved = toml::to_string(config).unwrap_or_default();
        let mut meta = BTreeMap::new();
        meta.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        meta.insert("kind".to_string(), format!("{} drop", model.name()));
        meta.insert(
            "support".to_string(),
            format!("{:?}", options.support).to_lowercase(),
        );
        meta.insert("fluid_inertia".to_string(), fluid_inertia.to_string());
        let balls = match model {
            DropModel::HighFidelity => options.balls,
            DropModel::Reduced => BallDynamics::QuasiStatic,
        };
        meta.insert("balls".to_string(), balls.name().to_string());
        meta.insert(
            "time_step_s".to_string(),
            model.step_s(config, options).to_string(),
        );
        meta.insert("duration_s".to_string(), options.duration_s.to_string());
        meta.insert(
            "sfd_update_interval_s".to_string(),
            options.sfd_update_interval_s.to_string(),
        );
        meta.insert("config_toml".to_string(), resolved.clone());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "touchdown.run".to_string(),
                metadata: meta,
            })
            .map_err(mc)?;
        writer
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: "config.toml".to_string(),
                media_type: "application/toml".to_string(),
                data: std::borrow::Cow::Owned(resolved.into_bytes()),
            })
            .map_err(mc)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels,
            sequence: 0,
            with_sfd: options.support == crate::config::SupportKind::Sfd,
            failed: None,
        })
    }

    fn put(
        &mut self,
        channel: usize,
        time_s: f64,
        value: &serde_json::Value,
    ) -> Result<(), LogError> {
        let data = serde_json::to_vec(value).unwrap_or_default();
        let t = (time_s * 1e9).round().max(0.0) as u64;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time: t,
            publish_time: t,
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|cause| LogError::Mcap {
                path: self.path.clone(),
                cause,
            })
    }

    /// Writes one sample and its events.
    pub fn write(&mut self, s: &DropSample, events: &[DropEvent]) -> Result<(), LogError> {
        let rpm = 30.0 / std::f64::consts::PI;
        let journals: Vec<Journal> = s
            .bearings
            .iter()
            .map(|b| Journal {
                x_um: b.journal_xy_m[0] * 1e6,
                y_um: b.journal_xy_m[1] * 1e6,
                penetration_um: b.penetration_m * 1e6,
            })
            .collect();
        self.put(0, s.time_s, &json!({"time_s": s.time_s, "spin_speed_rpm": s.spin_speed_rad_s * rpm, "spin_angle_rad": s.spin_angle_rad, "journals": journals}))?;
        let bearings: Vec<serde_json::Value> = s
            .bearings
            .iter()
            .map(|b| {
                json!({
                    "contact_force_n": b.contact_force_n,
                    "friction_force_n": b.friction_force_n,
                    "slip_m_s": b.slip_m_s,
                    "inner_x_um": b.inner_xy_m[0] * 1e6,
                    "inner_y_um": b.inner_xy_m[1] * 1e6,
                    "inner_speed_rpm": b.inner_speed_rad_s * rpm,
                    "outer_x_um": b.outer_xy_m[0] * 1e6,
                    "outer_y_um": b.outer_xy_m[1] * 1e6,
                    "cage_angle_rad": b.cage_angle_rad,
                    "ball_inner_loads_n": b.ball_inner_loads_n,
                    "ball_inner_angles_deg": b.ball_inner_angles_rad.iter().map(|a| a.to_degrees()).collect::<Vec<_>>(),
                })
            })
            .collect();
        self.put(
            1,
            s.time_s,
            &json!({"time_s": s.time_s, "bearings": bearings}),
        )?;
        if self.with_sfd {
            let f: Vec<serde_json::Value> = s
                .bearings
                .iter()
                .map(|b| json!({"fx_n": b.sfd_force_n[0], "fy_n": b.sfd_force_n[1]}))
                .collect();
            self.put(2, s.time_s, &json!({"time_s": s.time_s, "bearings": f}))?;
        }
        let thermal: Vec<serde_json::Value> = s
            .bearings
            .iter()
            .map(|b| {
                let t = b.temperatures_c;
                let g = b.thermal_growth_m;
                json!({"inner_race_c": t[0], "balls_c": t[1], "outer_race_c": t[2], "housing_c": t[3], "shaft_c": t[4],
                       "inner_growth_um": g[0] * 1e6, "outer_growth_um": g[1] * 1e6, "ball_growth_um": g[2] * 1e6})
            })
            .collect();
        self.put(
            5,
            s.time_s,
            &json!({"time_s": s.time_s, "bearings": thermal}),
        )?;
        let d = s.dissipated_j;
        self.put(3, s.time_s, &json!({"time_s": s.time_s, "friction_j": d[0], "contact_damping_j": d[1], "drag_j": d[2], "sfd_j": d[3], "heat_to_ambient_j": d[4]}))?;
        for e in events {
            let (t, v) = match e {
                DropEvent::FirstContact { time_s, .. } | DropEvent::WhirlOnset { time_s, .. } => {
                    (*time_s, serde_json::to_value(e).unwrap_or_default())
                }
            };
            self.put(4, t, &v)?;
        }
        Ok(())
    }

    /// [`DropLog::write`] as a drop's sample callback: `true` to go on. The first error stops
    /// the drop (`false` from then on) and is [`DropLog::finish`]'s.
    pub fn record(&mut self, s: &DropSample, events: &[DropEvent]) -> bool {
        if self.failed.is_none()
            && let Err(e) = self.write(s, events)
        {
            self.failed = Some(e);
        }
        self.failed.is_none()
    }

    /// Writes the summary as metadata and finalizes the file (summary section, indexes); the
    /// error of a failed [`DropLog::record`], if any.
    pub fn finish(mut self, summary: &DropSummary) -> Result<(), LogError> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        let mc = |cause| LogError::Mcap {
            path: self.path.clone(),
            cause,
        };
        let mut meta = BTreeMap::new();
        meta.insert(
            "summary_json".to_string(),
            serde_json::to_string(summary).unwrap_or_default(),
        );
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "touchdown.summary".to_string(),
                metadata: meta,
            })
            .map_err(mc)?;
        self.writer.finish().map_err(|cause| LogError::Mcap {
            path: self.path.clone(),
            cause,
        })?;
        Ok(())
    }
}
