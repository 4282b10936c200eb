//! `touchdown can check --dbc FILE --map FILE [--json]`: a signal map held to its DBC before any
//! run ([`crate::can::map::SignalMap::check`]); exit 2 on an error.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{CliError, print_stdout};
use crate::can::layout::Database;
use crate::can::map::{Finding, Severity, SignalMap};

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
