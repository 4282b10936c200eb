//! The Slurm job array of a sweep: the sbatch script, its submission, and waiting for it.
//!
//! With `chunk = 1` the array's task ids are the case indices themselves (`--array=0-99%8`, or
//! just the missing ones: `--array=3,17-19`); each task runs `touchdown sweep case PLAN --index
//! $SLURM_ARRAY_TASK_ID --out DIR`. With `chunk = K` task `t` runs the cases at positions
//! `tK .. tK + K − 1` of the script's case list, one after the other. Slurm's default
//! `MaxArraySize` is 1001, so task ids above 1000 need a larger setting or a chunk.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use super::SweepError;
use super::plan::Sweep;

/// The script's file name in a sweep directory.
pub const SCRIPT_FILE: &str = "sweep.sbatch";

/// Slurm's default `MaxArraySize`: task ids must stay below it.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// `0-3,7,9-10`: ascending ids as Slurm's array ranges.
pub fn ranges(ids: &[usize]) -> String {
    let mut s = String::new();
    let mut i = 0;
    while i < ids.len() {
        let start = ids[i];
        let mut end = start;
        while i + 1 < ids.len() && ids[i + 1] == end + 1 {
            i += 1;
            end = ids[i];
        }
        if !s.is_empty() {
            s.push(',');
        }
        if end == start {
            let _ = write!(s, "{start}");
        } else {
            let _ = write!(s, "{start}-{end}");
        }
        i += 1;
    }
    s
}

/// The array of a submission: which task ids, and which cases each runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArrayLayout {
    /// The cases this submission runs, ascending.
    pub cases: Vec<usize>,
    /// Cases per task.
    pub chunk: usize,
}

impl ArrayLayout {
    /// The array task ids: the case indices for chunks of one, else 0 to tasks − 1.
    pub fn task_ids(&self) -> Vec<usize> {
        if self.chunk <= 1 {
            self.cases.clone()
        } else {
            (0..self.cases.len().div_ceil(self.chunk)).collect()
        }
    }

    /// The `--array` value, with `%max_running` when given.
    pub fn spec(&self, max_running: Option<u32>) -> String {
        let mut s = ranges(&self.task_ids());
        if let Some(m) = max_running {
            let _ = write!(s, "%{m}");
        }
        s
    }
}

/// `'text'` for bash, with embedded quotes escaped.
fn quoted(p: &Path) -> Result<String, SweepError> {
    let s = p.to_str().ok_or_else(|| {
        SweepError::Slurm(format!(
            "{} is not UTF-8: sbatch scripts need UTF-8 paths",
            p.display()
        ))
    })?;
    if s.contains(['\n', '\r']) {
        return Err(SweepError::Slurm(format!("{s:?} has a line break")));
    }
    Ok(format!("'{}'", s.replace('\'', r"'\''")))
}

/// The sbatch script: resources from the plan's `[slurm]`, the array, and the loop that runs
/// each task's cases with `exe sweep case`. All paths must be absolute.
pub fn script(
    sweep: &Sweep,
    exe: &Path,
    plan: &Path,
    dir: &Path,
    layout: &ArrayLayout,
) -> Result<String, SweepError> {
    let o = &sweep.slurm;
    let mut s = String::new();
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(
        s,
        "# touchdown sweep \"{}\": {} of its {} cases, {} per array task. Written by `touchdown sweep slurm`;",
        sweep.name,
        layout.cases.len(),
        sweep.cases.len(),
        layout.chunk.max(1)
    );
    let _ = writeln!(
        s,
        "# each task runs `touchdown sweep case`; `touchdown sweep collect DIR` merges the results."
    );
    let job_name = o
        .job_name
        .clone()
        .unwrap_or_else(|| format!("touchdown-{}", sweep.name));
    let _ = writeln!(s, "#SBATCH --job-name={job_name}");
    let _ = writeln!(s, "#SBATCH --array={}", layout.spec(o.max_running));
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", o.cpus_per_task);
    if let Some(m) = &o.mem {
        let _ = writeln!(s, "#SBATCH --mem={m}");
    }
    if let Some(t) = &o.time {
        let _ = writeln!(s, "#SBATCH --time={t}");
    }
    if let Some(p) = &o.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    let log_dir = dir.join("slurm");
    let log_dir = log_dir
        .to_str()
        .ok_or_else(|| SweepError::Slurm(format!("{} is not UTF-8", log_dir.display())))?;
    if log_dir.contains(char::is_whitespace) {
        return Err(SweepError::Slurm(format!(
            "{log_dir}: #SBATCH --output cannot take a path with spaces"
        )));
    }
    let _ = writeln!(s, "#SBATCH --output={log_dir}/%A_%a.out");
    for e in &o.extra {
        let _ = writeln!(s, "#SBATCH {e}");
    }
    let _ = writeln!(s, "set -u");
    let _ = writeln!(s, "touchdown={}", quoted(exe)?);
    let _ = writeln!(s, "plan={}", quoted(plan)?);
    let _ = writeln!(s, "out={}", quoted(dir)?);
    if layout.chunk <= 1 {
        let _ = writeln!(s, "cases=(\"$SLURM_ARRAY_TASK_ID\")");
    } else {
        let _ = write!(s, "all=(");
        for (k, i) in layout.cases.iter().enumerate() {
            if k > 0 {
                s.push(if k % 20 == 0 { '\n' } else { ' ' });
            }
            let _ = write!(s, "{i}");
        }
        let _ = writeln!(s, ")");
        let _ = writeln!(
            s,
            "cases=(\"${{all[@]:$((SLURM_ARRAY_TASK_ID * {0})):{0}}}\")",
            layout.chunk
        );
    }
    let _ = writeln!(s, "status=0");
    let _ = writeln!(s, "for i in \"${{cases[@]}}\"; do");
    let _ = writeln!(
        s,
        "\t\"$touchdown\" sweep case \"$plan\" --index \"$i\" --out \"$out\" || status=1"
    );
    let _ = writeln!(s, "done");
    let _ = writeln!(s, "exit $status");
    Ok(s)
}

fn run(cmd: &mut Command, what: &str) -> Result<String, SweepError> {
    let out = cmd
        .output()
        .map_err(|e| SweepError::Slurm(format!("cannot run {what}: {e} (is Slurm installed?)")))?;
    if !out.status.success() {
        return Err(SweepError::Slurm(format!(
            "{what} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Submits the script with `sbatch --parsable`; returns the job id.
pub fn submit(script: &Path) -> Result<String, SweepError> {
    let out = run(
        Command::new("sbatch").arg("--parsable").arg(script),
        "sbatch",
    )?;
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(SweepError::Slurm(format!(
            "sbatch printed no job id: {out:?}"
        )));
    }
    Ok(id)
}

/// How the tasks of a finished array ended: (state, count), e.g. `("COMPLETED", 8)`.
pub type TaskStates = Vec<(String, usize)>;

/// Waits until no task of job `id` is queued or running (polling `squeue` every half second),
/// then reports the tasks' end states from `scontrol show job`.
pub fn wait(id: &str) -> Result<TaskStates, SweepError> {
    loop {
        let queued = run(
            Command::new("squeue").args(["-h", "-j", id, "-o", "%i"]),
            "squeue",
        )?;
        if queued.trim().is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    let shown = run(
        Command::new("scontrol").args(["-o", "show", "job", id]),
        "scontrol show job",
    )?;
    let mut states: TaskStates = Vec::new();
    for line in shown.lines() {
        let Some(state) = line
            .split_whitespace()
            .find_map(|w| w.strip_prefix("JobState="))
        else {
            continue;
        };
        match states.iter_mut().find(|(s, _)| s == state) {
            Some((_, n)) => *n += 1,
            None => states.push((state.to_string(), 1)),
        }
    }
    states.sort();
    Ok(states)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compress_runs() {
        assert_eq!(ranges(&[0, 1, 2, 3]), "0-3");
        assert_eq!(ranges(&[3, 7, 12, 13, 14, 20]), "3,7,12-14,20");
        assert_eq!(ranges(&[5]), "5");
        assert_eq!(ranges(&[]), "");
    }

    #[test]
    fn chunks_number_their_tasks() {
        let l = ArrayLayout {
            cases: vec![1, 4, 5, 6, 9],
            chunk: 2,
        };
        assert_eq!(l.task_ids(), [0, 1, 2]);
        assert_eq!(l.spec(Some(4)), "0-2%4");
        let l = ArrayLayout {
            cases: vec![1, 4, 5, 6, 9],
            chunk: 1,
        };
        assert_eq!(l.spec(None), "1,4-6,9");
    }
}
