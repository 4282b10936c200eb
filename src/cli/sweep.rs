//! `touchdown sweep run|case|slurm|collect`: design sweeps on this machine or as Slurm job
//! arrays, resumable, merged into one table with plots.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Args, Subcommand};

use super::{CliError, in_parallel, job_count, print_stdout};
use crate::sweep::exec::run_case;
use crate::sweep::merge::{Collected, write_merged};
use crate::sweep::result::{Manifest, Outcome, create_dir, write_atomic};
use crate::sweep::slurm::{self, ArrayLayout, SCRIPT_FILE};
use crate::sweep::{Sweep, SweepError, plots};

/// Arguments of `touchdown sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// What to do.
    #[command(subcommand)]
    pub action: SweepAction,
}

/// The sweep subcommands.
#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Runs the plan's cases on this machine, in parallel; cases already complete in DIR are not
    /// run again. Then merges the table and draws the plots.
    Run(RunArgs),
    /// Runs one case of the plan (what each Slurm array task does).
    Case(CaseArgs),
    /// Writes DIR/sweep.sbatch, a Slurm job array over the plan's cases; submits it with
    /// --submit.
    Slurm(SlurmArgs),
    /// Merges the results in DIR into the table and plots; lists failed or missing cases and
    /// exits 1 when there are any.
    Collect(CollectArgs),
}

/// Arguments of `touchdown sweep run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The sweep plan (TOML).
    pub plan: PathBuf,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Output directory; default: sweep-NAME.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Arguments of `touchdown sweep case`.
#[derive(Debug, Args)]
pub struct CaseArgs {
    /// The sweep plan (TOML).
    pub plan: PathBuf,
    /// The case's index (0 to cases − 1).
    #[arg(long, value_name = "I")]
    pub index: usize,
    /// Output directory; default: sweep-NAME.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Arguments of `touchdown sweep slurm`.
#[derive(Debug, Args)]
pub struct SlurmArgs {
    /// The sweep plan (TOML).
    pub plan: PathBuf,
    /// Output directory (on storage every node sees); default: sweep-NAME.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Submit the script with sbatch and print the job id.
    #[arg(long)]
    pub submit: bool,
    /// With --submit: wait until the array has finished and report its tasks' states.
    #[arg(long, requires = "submit")]
    pub wait: bool,
    /// Cases per array task.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub chunk: usize,
    /// Only the cases of DIR that are missing or failed.
    #[arg(long)]
    pub only_missing: bool,
}

/// Arguments of `touchdown sweep collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// The sweep's output directory.
    pub dir: PathBuf,
}

/// Runs `touchdown sweep`.
pub fn run(args: &SweepArgs) -> Result<(), CliError> {
    match &args.action {
        SweepAction::Run(a) => run_local(a),
        SweepAction::Case(a) => run_one(a),
        SweepAction::Slurm(a) => write_slurm(a),
        SweepAction::Collect(a) => collect(&a.dir),
    }
}

fn out_dir(out: &Option<PathBuf>, sweep: &Sweep) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| PathBuf::from(format!("sweep-{}", sweep.name)))
}

/// Merges what `dir` holds, draws the plots and prints the outcome; an error listing the
/// failed and missing cases when there are any.
fn finish(dir: &Path, manifest: &Manifest, head: &str) -> Result<(), CliError> {
    let collected = Collected::read(dir, manifest);
    let [csv, json] = write_merged(dir, manifest, &collected)?;
    let plots = plots::draw(dir, manifest, &collected)?;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{head}sweep {}: {} of {} cases complete",
        manifest.sweep,
        collected.complete.len(),
        collected.total
    );
    let _ = writeln!(t, "table: {} {}", csv.display(), json.display());
    if !plots.is_empty() {
        let _ = writeln!(
            t,
            "plots: {} in {}",
            plots.len(),
            dir.join("plots").display()
        );
    }
    print_stdout(&t)?;
    if collected.is_complete() {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "{} failed and {} missing of {} cases in {}:\n{}rerun with `touchdown sweep run` (it skips complete cases) or `touchdown sweep slurm --only-missing`",
            collected.failed.len(),
            collected.missing.len(),
            collected.total,
            dir.display(),
            collected.problems(20)
        )))
    }
}

fn run_local(args: &RunArgs) -> Result<(), CliError> {
    let sweep = Sweep::load(&args.plan)?;
    let dir = out_dir(&args.out, &sweep);
    let manifest = Manifest::of(&sweep);
    manifest.store(&dir)?;
    let before = Collected::read(&dir, &manifest);
    let pending: Vec<&crate::sweep::Case> = before
        .to_run()
        .into_iter()
        .filter_map(|i| sweep.cases.get(i))
        .collect();
    let jobs = job_count(args.jobs, pending.len());
    eprintln!(
        "sweep {}: {} cases ({} model), {} complete already, {} to run, {jobs} at a time",
        sweep.name,
        sweep.cases.len(),
        sweep.model.name(),
        before.complete.len(),
        pending.len()
    );
    let started = Instant::now();
    let duration_s = sweep
        .cases
        .first()
        .and_then(|c| c.config.drop.as_ref())
        .map_or(0.0, |d| d.duration_s)
        * sweep.angles_deg.len() as f64;
    let progress = std::io::stderr().is_terminal().then(|| {
        let total_ms = (duration_s * 1e3 * pending.len() as f64).round() as u64;
        let bar = indicatif::ProgressBar::new(total_ms.max(1));
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} sweep [{bar:40}] {msg}, {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_message(format!("0/{} cases", pending.len()));
        bar
    });
    let simulated_us = AtomicU64::new(0);
    let finished = AtomicUsize::new(0);
    let results = in_parallel(&pending, jobs, |case| {
        let mut last_us = 0u64;
        let record = run_case(&sweep, case, &dir, "sweep run", |t| {
            let now_us = (t * 1e6) as u64;
            let now = simulated_us.fetch_add(now_us.saturating_sub(last_us), Ordering::Relaxed)
                + now_us.saturating_sub(last_us);
            last_us = now_us;
            if let Some(bar) = &progress {
                bar.set_position(now / 1000);
            }
        })?;
        // Cases without progress reports (the reduced model) advance the bar when done.
        let case_us = (duration_s * 1e6) as u64;
        simulated_us.fetch_add(case_us.saturating_sub(last_us), Ordering::Relaxed);
        let n = finished.fetch_add(1, Ordering::Relaxed) + 1;
        let (verdict, reason) = match record.outcome {
            Outcome::Complete => ("done in", String::new()),
            Outcome::Failed => (
                "FAILED after",
                format!(": {}", record.error.as_deref().unwrap_or("")),
            ),
        };
        let line = format!(
            "case {} ({}) {verdict} {:.1} s [{n}/{}]{reason}",
            case.index,
            case.parameters_text(),
            record.provenance.wall_time_s,
            pending.len()
        );
        match &progress {
            Some(bar) => {
                bar.set_message(format!("{n}/{} cases", pending.len()));
                bar.set_position(simulated_us.load(Ordering::Relaxed) / 1000);
                bar.println(line);
            }
            None => eprintln!("{line}"),
        }
        Ok::<(), CliError>(())
    });
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    for r in results.into_iter().flatten() {
        r?;
    }
    let head = format!(
        "ran {} cases in {:.1} s ({} complete already)\n",
        pending.len(),
        started.elapsed().as_secs_f64(),
        before.complete.len()
    );
    finish(&dir, &manifest, &head)
}

fn run_one(args: &CaseArgs) -> Result<(), CliError> {
    let sweep = Sweep::load(&args.plan)?;
    let case = sweep.case(args.index)?;
    let dir = out_dir(&args.out, &sweep);
    let manifest = Manifest::of(&sweep);
    manifest.store(&dir)?;
    let Some(mc) = manifest.cases.get(case.index) else {
        return Err(SweepError::NoSuchCase {
            plan: sweep.plan.clone(),
            index: args.index,
            cases: sweep.cases.len(),
        }
        .into());
    };
    let status = crate::sweep::result::case_status(&dir, &manifest.sweep, manifest.keep_mcap, mc);
    if status.is_complete() {
        return print_stdout(&format!(
            "sweep {} case {}: complete already\n",
            sweep.name, case.index
        ));
    }
    let record = run_case(&sweep, case, &dir, "sweep case", |_| {})?;
    match record.outcome {
        Outcome::Complete => print_stdout(&format!(
            "sweep {} case {} ({}): done in {:.1} s\n",
            sweep.name,
            case.index,
            case.parameters_text(),
            record.provenance.wall_time_s
        )),
        Outcome::Failed => Err(CliError::Failed(format!(
            "sweep {} case {} ({}): {}",
            sweep.name,
            case.index,
            case.parameters_text(),
            record.error.unwrap_or_default()
        ))),
    }
}

fn absolute(p: &Path) -> Result<PathBuf, CliError> {
    std::fs::canonicalize(p).map_err(|cause| CliError::Write {
        path: p.to_path_buf(),
        cause,
    })
}

fn write_slurm(args: &SlurmArgs) -> Result<(), CliError> {
    if args.chunk == 0 {
        return Err(CliError::Usage {
            option: "--chunk",
            reason: "must be at least 1".into(),
        });
    }
    let sweep = Sweep::load(&args.plan)?;
    let dir = out_dir(&args.out, &sweep);
    let manifest = Manifest::of(&sweep);
    manifest.store(&dir)?;
    create_dir(&dir.join("slurm"))?;
    let dir = absolute(&dir)?;
    let plan = absolute(&args.plan)?;
    let exe = std::env::current_exe()
        .and_then(std::fs::canonicalize)
        .map_err(|cause| CliError::Write {
            path: PathBuf::from("<the touchdown binary>"),
            cause,
        })?;
    let cases: Vec<usize> = if args.only_missing {
        Collected::read(&dir, &manifest).to_run()
    } else {
        (0..sweep.cases.len()).collect()
    };
    if cases.is_empty() {
        return print_stdout(&format!(
            "sweep {}: all {} cases complete in {}: nothing to submit\n",
            sweep.name,
            sweep.cases.len(),
            dir.display()
        ));
    }
    let layout = ArrayLayout {
        cases,
        chunk: args.chunk,
    };
    let text = slurm::script(&sweep, &exe, &plan, &dir, &layout)?;
    let script = dir.join(SCRIPT_FILE);
    write_atomic(&script, text.as_bytes())?;
    let tasks = layout.task_ids();
    if tasks
        .last()
        .is_some_and(|&t| t >= slurm::DEFAULT_MAX_ARRAY_SIZE)
    {
        eprintln!(
            "note: task ids reach {}; Slurm's default MaxArraySize is {}: use --chunk if sbatch refuses the array",
            tasks.last().copied().unwrap_or(0),
            slurm::DEFAULT_MAX_ARRAY_SIZE
        );
    }
    let mut t = String::new();
    let _ = writeln!(
        t,
        "sweep {}: {} of {} cases in {} array tasks (--array={}): {}",
        sweep.name,
        layout.cases.len(),
        sweep.cases.len(),
        tasks.len(),
        layout.spec(sweep.slurm.max_running),
        script.display()
    );
    if !args.submit {
        let _ = writeln!(
            t,
            "submit with: sbatch {}; then: touchdown sweep collect {}",
            script.display(),
            dir.display()
        );
        return print_stdout(&t);
    }
    let id = slurm::submit(&script)?;
    let _ = writeln!(t, "submitted job {id}");
    print_stdout(&t)?;
    if !args.wait {
        return Ok(());
    }
    let started = Instant::now();
    let states = slurm::wait(&id)?;
    let listed: Vec<String> = states.iter().map(|(s, n)| format!("{n} {s}")).collect();
    print_stdout(&format!(
        "job {id} finished in {:.1} s: {}\n",
        started.elapsed().as_secs_f64(),
        listed.join(", ")
    ))?;
    if states.iter().all(|(s, _)| s == "COMPLETED") {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "job {id}: not every task completed ({}); see {} and `touchdown sweep collect {}`",
            listed.join(", "),
            dir.join("slurm").display(),
            dir.display()
        )))
    }
}

fn collect(dir: &Path) -> Result<(), CliError> {
    let manifest = Manifest::read(dir)?;
    finish(dir, &manifest, "")
}
