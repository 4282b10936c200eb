//! `touchdown can check --dbc FILE --map FILE [--json]`: a signal map held to its DBC before any
//! run ([`crate::can::map::SignalMap::check`]); exit 2 on an error.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use super::{CliError, print_stdout};
use crate::can::layout::Database;
use crate::can::map::{Finding, Severity, SignalMap};
use crate::can::wire::Wire;
use crate::config::CanConfig;

/// The controller's own CAN database and its signal map (`emulate`, `rig-controller`).
#[derive(Debug, Clone, Args)]
pub struct ProtocolArgs {
    /// The controller's CAN database (default: touchdown's own protocol,
    /// configs/touchdown.dbc); needs --map.
    #[arg(long, value_name = "FILE", requires = "map")]
    pub dbc: Option<PathBuf>,
    /// The signal map binding touchdown's quantities to the DBC's signals (TOML; see
    /// `touchdown can check`).
    #[arg(long, value_name = "FILE", requires = "dbc")]
    pub map: Option<PathBuf>,
}

/// A file of the protocol, for the run log.
pub type ProtocolFile = (String, Vec<u8>);

impl ProtocolArgs {
    /// The wire of the DBC and map given, else of the machine file's `[can]` section (its
    /// paths relative to `machine_file`), with both files for the log; the built-in protocol
    /// (and no files) when neither gives one. A map that does not fit its DBC is refused with
    /// every error `touchdown can check` gives.
    pub fn load(
        &self,
        machine_file: Option<&Path>,
        machine: Option<&CanConfig>,
    ) -> Result<(Wire, Vec<ProtocolFile>), CliError> {
        let from_file = machine.map(|c| {
            let dir = machine_file
                .and_then(Path::parent)
                .map_or_else(PathBuf::new, Path::to_path_buf);
            (dir.join(&c.dbc), dir.join(&c.map))
        });
        let (dbc, map) = match (&self.dbc, &self.map, &from_file) {
            (Some(d), Some(m), _) => (d, m),
            (_, _, Some((d, m))) => (d, m),
            _ => {
                let wire = Wire::builtin().map_err(|e| CliError::Failed(e.to_string()))?;
                return Ok((wire, Vec::new()));
            }
        };
        let dbc_text = read(dbc)?;
        let map_text = read(map)?;
        let parsed = SignalMap::from_toml(&map_text, &map.display().to_string()).map_err(|e| {
            CliError::Usage {
                option: "--map",
                reason: e.to_string(),
            }
        })?;
        let wire = Wire::new(&dbc_text, &parsed).map_err(|e| CliError::Usage {
            option: "--dbc/--map",
            reason: format!("{} with {}: {e}", dbc.display(), map.display()),
        })?;
        let name = |p: &PathBuf| {
            p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        };
        Ok((
            wire,
            vec![
                (name(dbc), dbc_text.into_bytes()),
                (name(map), map_text.into_bytes()),
            ],
        ))
    }
}

/// The `can` subcommands.
#[derive(Debug, Subcommand)]
pub enum CanCommand {
    /// Checks a signal map against a DBC: unknown messages and signals, signals whose range or
    /// steps cannot carry their quantity, enumerations without their names, counters and
    /// checksums that overlap data, ids used twice. Exit 2 on an error.
    Check(CheckArgs),
}

/// Arguments of `touchdown can check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The controller's CAN database.
    #[arg(long, value_name = "FILE")]
    pub dbc: PathBuf,
    /// The signal map (TOML); without it, touchdown's own protocol's map.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// One JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

fn read(path: &PathBuf) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|cause| CliError::Usage {
        option: "--dbc/--map",
        reason: format!("{}: {cause}", path.display()),
    })
}

/// Runs `touchdown can`.
pub fn run(command: &CanCommand) -> Result<(), CliError> {
    let CanCommand::Check(args) = command;
    let dbc_text = read(&args.dbc)?;
    let bad = |reason: String| CliError::Usage {
        option: "--dbc",
        reason: format!("{}: {reason}", args.dbc.display()),
    };
    let db = Database::parse(&dbc_text).map_err(|e| bad(e.to_string()))?;
    let map = match &args.map {
        Some(path) => {
            SignalMap::from_toml(&read(path)?, &path.display().to_string()).map_err(|e| {
                CliError::Usage {
                    option: "--map",
                    reason: e.to_string(),
                }
            })?
        }
        None => SignalMap::builtin(),
    };
    let findings = map.check(&db);
    let errors = findings
        .iter()
        .filter(|f| f.severity == Severity::Error)
        .count();
    let bound = map.send.len() + map.receive.len();
    print_stdout(&if args.json {
        serde_json::json!({
            "dbc": args.dbc.display().to_string(),
            "map": args.map.as_ref().map(|p| p.display().to_string()),
            "messages": db.messages.len(),
            "quantities_bound": bound,
            "errors": errors,
            "findings": findings,
        })
        .to_string()
            + "\n"
    } else {
        text(args, &db, bound, &findings)
    })?;
    if errors > 0 {
        return Err(CliError::Usage {
            option: "--map",
            reason: format!("{errors} error(s): the map cannot work with this DBC"),
        });
    }
    Ok(())
}

fn text(args: &CheckArgs, db: &Database, bound: usize, findings: &[Finding]) -> String {
    let mut t = format!(
        "{} over {}: {} messages, {bound} quantities bound: ",
        args.map
            .as_ref()
            .map_or("touchdown's own map".to_string(), |p| p
                .display()
                .to_string()),
        args.dbc.display(),
        db.messages.len(),
    );
    if findings.is_empty() {
        t += "ok\n";
    } else {
        t += &format!("{} finding(s)\n", findings.len());
    }
    for f in findings {
        t += &format!(
            "  {} {}{}: {}\n",
            match f.severity {
                Severity::Error => "error  ",
                Severity::Warning => "warning",
            },
            f.key,
            f.signal
                .as_ref()
                .map_or(String::new(), |s| format!(" ({s})")),
            f.message
        );
    }
    t
}
