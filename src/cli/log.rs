//! `touchdown log check` and `touchdown log recover`: what a run log holds, and a complete copy
//! of one a killed run or a full disk cut short.
//!
//! Exit codes of `check`: 0 complete, 2 incomplete (cut or damaged), 1 unreadable (missing,
//! not MCAP). `recover`: 0 when it wrote the copy (what was lost is in its report), 2 when the
//! output is the input, 1 when nothing could be recovered.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{CliError, print_stdout};
use crate::log::recover::{LogCheck, Recovery, check, recover};

/// The `log` subcommands.
#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Per-topic message counts, time range, chunks, and whether the summary, footer and end
    /// magic are there; for a cut file, what is readable and where the damage starts. Exit
    /// status 0 complete, 2 incomplete, 1 unreadable.
    Check(CheckArgs),
    /// Rewrites a truncated log as a complete MCAP file: schemas, channels, metadata,
    /// attachments and every message up to the last whole chunk.
    Recover(RecoverArgs),
}

/// Arguments of `touchdown log check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The MCAP file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// One JSON object on stdout instead of the report.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `touchdown log recover`.
#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged MCAP file (left untouched).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// The recovered file; must not be FILE.
    #[arg(long, value_name = "FIXED")]
    pub out: PathBuf,
    /// One JSON object on stdout instead of the report.
    #[arg(long)]
    pub json: bool,
}

/// Runs a `log` subcommand.
pub fn run(command: &LogCommand) -> Result<(), CliError> {
    match command {
        LogCommand::Check(args) => {
            let c = check(&args.file)?;
            print_stdout(&if args.json {
                json_line(&c)
            } else {
                check_text(&c)
            })?;
            match c.incomplete_error() {
                Some(e) => Err(e.into()),
                None => Ok(()),
            }
        }
        LogCommand::Recover(args) => {
            super::check_output("--out", &args.out)?;
            let r = recover(&args.file, &args.out)?;
            print_stdout(&if args.json {
                json_line(&r)
            } else {
                recovery_text(&r)
            })
        }
    }
}

fn json_line<T: serde::Serialize>(value: &T) -> String {
    let mut s = serde_json::to_string(value).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
    s.push('\n');
    s
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// Nanoseconds of log time as seconds, or a dash.
fn seconds(t_ns: Option<u64>) -> String {
    t_ns.map_or("-".into(), |t| format!("{:.6} s", t as f64 * 1e-9))
}

fn check_text(c: &LogCheck) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {} MCAP file, {} bytes",
        c.path,
        if c.complete { "complete" } else { "INCOMPLETE" },
        c.file_bytes
    );
    let _ = writeln!(
        t,
        "  header {}, data end {}, summary {}, footer {}, end magic {}",
        yes(c.header),
        yes(c.data_end),
        yes(c.summary),
        yes(c.footer),
        yes(c.end_magic)
    );
    let _ = writeln!(
        t,
        "  {} {} chunks, {} messages, log time {} to {}; {} schemas, {} channels",
        if c.complete { "all" } else { "readable:" },
        c.chunks,
        c.messages,
        seconds(c.start_time_ns),
        seconds(c.end_time_ns),
        c.schemas,
        c.channels
    );
    for (topic, n) in &c.topics {
        let _ = writeln!(t, "    {topic}: {n}");
    }
    let _ = writeln!(
        t,
        "  metadata: {}; attachments: {}",
        list(&c.metadata),
        list(&c.attachments)
    );
    if let Some(n) = c.statistics_message_count {
        let _ = writeln!(t, "  summary statistics: {n} messages");
    }
    for d in &c.skipped {
        let _ = writeln!(
            t,
            "  skipped {} damaged bytes at offset {}: {}",
            d.lost_bytes, d.offset_bytes, d.reason
        );
    }
    if let Some(d) = &c.damage {
        let _ = writeln!(
            t,
            "  damaged from offset {} ({} bytes unreadable): {}",
            d.offset_bytes, d.lost_bytes, d.reason
        );
    }
    t
}

fn list(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

fn recovery_text(r: &Recovery) -> String {
    let c = &r.input;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "recovered {} into {} ({} bytes): {} messages in {} chunks, log time {} to {}; {} schemas, {} channels, metadata: {}; attachments: {}",
        c.path,
        r.out,
        r.out_bytes,
        r.messages,
        c.chunks,
        seconds(c.start_time_ns),
        seconds(c.end_time_ns),
        c.schemas,
        c.channels,
        list(&c.metadata),
        list(&c.attachments)
    );
    for d in &c.skipped {
        let _ = writeln!(
            t,
            "lost: {} bytes at offset {} (skipped; the messages in them cannot be counted): {}",
            d.lost_bytes, d.offset_bytes, d.reason
        );
    }
    match &c.damage {
        Some(d) => {
            let _ = writeln!(
                t,
                "lost: {} of {} bytes, from offset {} to the end: {}{}",
                d.lost_bytes,
                c.file_bytes,
                d.offset_bytes,
                d.reason,
                if d.lost_bytes > 0 {
                    " (the messages in them cannot be counted)"
                } else {
                    ""
                }
            );
        }
        None if c.skipped.is_empty() => {
            let _ = writeln!(t, "lost: nothing (the input was complete)");
        }
        None => {}
    }
    t
}
