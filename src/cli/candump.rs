//! `touchdown export RUN.mcap --candump FILE.log` and `touchdown import FILE.log --out RUN.mcap`:
//! a run log's CAN frames as a can-utils candump log and back (the format and the direction
//! labels: [`crate::log::candump`]).

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::{CliError, print_stdout};
use crate::can::Protocol;
use crate::can::record::CanDirection;
use crate::emulator::record::LogRecord;
use crate::log::can_frames::{can_bus, read_can_records};
use crate::log::candump::{CandumpError, Labels, RX_SUFFIX, export, import};
use crate::log::run_log::{RunLog, RunMeta};

/// Arguments of `touchdown export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The run log.
    #[arg(value_name = "RUN.mcap")]
    pub log: PathBuf,
    /// Write the log's CAN frames (`/can/tx` and `/can/rx`, merged in wall-time order) to this
    /// file in `candump -l` format.
    #[arg(long, value_name = "FILE.log")]
    pub candump: PathBuf,
    /// Interface of the emulator's frames; the frames it received are written under NAME-rx.
    /// Default: the run's CAN interface, vcan0 for a run on the in-process bus.
    #[arg(long, value_name = "NAME")]
    pub iface: Option<String>,
    /// Only the frames the emulator sent (`/can/tx`).
    #[arg(long)]
    pub tx_only: bool,
}

/// Arguments of `touchdown import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// A candump log (`candump -l` file or `candump -L` output).
    #[arg(value_name = "FILE.log")]
    pub file: PathBuf,
    /// The MCAP log to write, with the frames on `/can/tx` and `/can/rx`.
    #[arg(long, value_name = "RUN.mcap")]
    pub out: PathBuf,
    /// The interface of the emulator's frames (NAME-rx: the frames it received). Default:
    /// from a NAME-rx label in the file; without one, a frame with an emulator message id
    /// counts as sent by the emulator, any other as received.
    #[arg(long, value_name = "NAME")]
    pub tx_iface: Option<String>,
}

/// Runs `touchdown export`.
pub fn run_export(args: &ExportArgs) -> Result<(), CliError> {
    super::check_output("--candump", &args.candump)?;
    let labels = match &args.iface {
        Some(name) => Labels::new(name)?,
        None => Labels::for_bus(can_bus(&args.log)?.as_deref()).map_err(|e| {
            CliError::Failed(format!(
                "{}: the run's CAN bus cannot label candump lines ({e}): give --iface",
                args.log.display()
            ))
        })?,
    };
    let records = read_can_records(&args.log)?;
    let out = export(&records, &labels, args.tx_only)
        .map_err(|e| CliError::Failed(format!("{}: {e}", args.log.display())))?;
    std::fs::write(&args.candump, &out.text).map_err(|cause| CliError::Write {
        path: args.candump.clone(),
        cause,
    })?;
    let rx = if args.tx_only {
        String::new()
    } else {
        format!(", {} received as {}", out.rx_frames, labels.rx())
    };
    print_stdout(&format!(
        "exported {} frames of {} to {}: {} sent by the emulator as {}{rx}\n",
        out.tx_frames + out.rx_frames,
        args.log.display(),
        args.candump.display(),
        out.tx_frames,
        labels.tx(),
    ))
}

/// Runs `touchdown import`.
pub fn run_import(args: &ImportArgs) -> Result<(), CliError> {
    super::check_output("--out", &args.out)?;
    if let Some(name) = &args.tx_iface
        && (name.is_empty() || name.chars().any(char::is_whitespace))
    {
        return Err(CliError::Candump(CandumpError::Interface {
            name: name.clone(),
            reason: "not an interface name".into(),
        }));
    }
    let text = std::fs::read_to_string(&args.file).map_err(|cause| CliError::Read {
        path: args.file.clone(),
        cause,
    })?;
    let protocol = Protocol::embedded().map_err(|e| CliError::Failed(e.to_string()))?;
    let imported = import(&text, &args.file, args.tx_iface.as_deref(), &protocol)?;
    let meta = RunMeta {
        config_toml: String::new(),
        scenario_toml: String::new(),
        attachments: Vec::new(),
        rate_hz: 0.0,
        virtual_time: false,
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        can_bus: imported.can_bus().map(str::to_string),
    };
    let mut log = RunLog::create(&args.out, &meta)?;
    let (mut tx, mut rx) = (0u64, 0u64);
    for r in &imported.records {
        match r.direction {
            CanDirection::Tx => tx += 1,
            CanDirection::Rx => rx += 1,
        }
        log.write(&LogRecord::Can(*r))?;
    }
    let summary = json!({
        "kind": "candump import",
        "source": args.file.display().to_string(),
        "frames": imported.records.len(),
        "tx_frames": tx,
        "rx_frames": rx,
        "by_id": imported.by_id,
        "error_frames_skipped": imported.error_frames,
        "interfaces": imported.interfaces,
        "tx_interface": imported.tx_interface,
    });
    let stats = log.finish(&summary)?;
    let how = match &imported.tx_interface {
        Some(t) => format!("emulator's frames on {t}, received on {t}{RX_SUFFIX}"),
        None => "no touchdown labels".to_string(),
    };
    let mut text = format!(
        "imported {} frames of {} into {}: {tx} sent by the emulator, {rx} received ({how}; interfaces {}",
        imported.records.len(),
        args.file.display(),
        stats.path.display(),
        imported.interfaces.join(", "),
    );
    if imported.by_id > 0 {
        text += &format!("; {} by message id", imported.by_id);
    }
    text += ")\n";
    if imported.error_frames > 0 {
        text += &format!("{} CAN error frames skipped\n", imported.error_frames);
    }
    print_stdout(&text)
}
