//! Design sweeps: plan errors, case expansion, Monte-Carlo reproducibility, results that do not
//! depend on where a case ran (alone, in one local run, in Slurm array tasks), resuming a
//! killed sweep, and a single-node Slurm cluster started by `scripts/slurm.sh`.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::run;
use touchdown::rng::SplitMix64;
use touchdown::sweep::{Sweep, SweepError};

/// A plan file in `dir` named `name.toml`.
fn plan(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Six short high-fidelity damper drops: three clearances (a range) by fluid inertia on and
/// off (a list).
const SIX_DROPS: &str = r#"
base = "paper"
[set]
"drop.duration_s" = 0.02
[[axes]]
path = "sfd.radial_clearance_m"
range = { from = 0.15e-3, to = 0.35e-3, count = 3 }
[[axes]]
path = "sfd.fluid_inertia"
values = [true, false]
[slurm]
time = "00:05:00"
mem = "1G"
"#;

fn plan_error(text: &str) -> SweepError {
    Sweep::from_toml_str(text, Path::new("/plans/p.toml")).unwrap_err()
}

#[test]
fn unknown_paths_are_named_with_the_file_and_axis() {
    let e = plan_error(
        "base = \"paper\"\n[[axes]]\npath = \"sfd.radial_clearance_m\"\nvalues = [1e-4]\n[[axes]]\npath = \"sfd.clearance_m\"\nvalues = [1e-4]\n",
    );
    assert!(matches!(e, SweepError::UnknownPath { .. }), "{e:?}");
    let m = e.to_string();
    assert!(
        m.starts_with("/plans/p.toml: axes[1]: unknown parameter path `sfd.clearance_m`"),
        "{m}"
    );
    assert!(
        m.contains("radial_clearance_m"),
        "the known keys are listed: {m}"
    );

    // A missing section or array entry on the way.
    let m = plan_error(
        "base = \"paper\"\n[[axes]]\npath = \"sdf.radial_clearance_m\"\nvalues = [1e-4]\n",
    )
    .to_string();
    assert!(m.contains("axes[0]") && m.contains("has no `sdf`"), "{m}");
    let m = plan_error(
        "base = \"paper\"\n[[axes]]\npath = \"rotor.unbalances[2].magnitude_kg_m\"\nvalues = [1e-5]\n",
    )
    .to_string();
    assert!(m.contains("`rotor.unbalances` has 2 entries"), "{m}");
    // The fixed settings are checked the same way.
    let m = plan_error(
        "base = \"paper\"\n[set]\n\"drop.duraton_s\" = 0.1\n[[axes]]\npath = \"sfd.fluid_inertia\"\nvalues = [true]\n",
    )
    .to_string();
    assert!(
        m.starts_with("/plans/p.toml: set: unknown parameter path `drop.duraton_s`"),
        "{m}"
    );
}

#[test]
fn empty_axes_and_bad_values_are_clear_errors() {
    for axis in [
        "values = []",
        "range = { from = 1e-4, to = 2e-4, count = 0 }",
    ] {
        let e = plan_error(&format!(
            "base = \"paper\"\n[[axes]]\npath = \"sfd.radial_clearance_m\"\n{axis}\n"
        ));
        assert_eq!(
            e.to_string(),
            "/plans/p.toml: axes[0] (sfd.radial_clearance_m): the axis is empty: it needs at least one value"
        );
    }
    // A value the configuration rejects names the axis, the path, the value and the reason.
    let m = plan_error(
        "base = \"paper\"\n[[axes]]\npath = \"sfd.radial_clearance_m\"\nvalues = [1e-4, -1e-4]\n",
    )
    .to_string();
    assert_eq!(
        m,
        "/plans/p.toml: axes[0]: sfd.radial_clearance_m = -0.0001: sfd.radial_clearance_m: must be a positive finite number, got -0.0001"
    );
    let m =
        plan_error("base = \"paper\"\n[[axes]]\npath = \"sfd.fluid_inertia\"\nvalues = [1.5]\n")
            .to_string();
    assert!(
        m.contains("axes[0]: sfd.fluid_inertia = 1.5") && m.contains("invalid type"),
        "{m}"
    );
    // A random axis needs [monte_carlo]; a plan needs an axis.
    let m = plan_error(
        "base = \"paper\"\n[[axes]]\npath = \"sfd.radial_clearance_m\"\nrandom = { min = 1e-4, max = 2e-4 }\n",
    )
    .to_string();
    assert!(
        m.contains("monte_carlo") && m.contains("axes[0] is random"),
        "{m}"
    );
    let m = plan_error("base = \"paper\"\n").to_string();
    assert!(m.contains("no [[axes]]"), "{m}");
    let m = plan_error(
        "base = \"paper\"\nangles = 0\n[[axes]]\npath = \"sfd.fluid_inertia\"\nvalues = [true]\n",
    )
    .to_string();
    assert_eq!(m, "/plans/p.toml: angles: must be 1 to 360, got 0");
}

/// A case of a plan with `angles = 3` drops at 0, 120 and 240 degrees (issue 20: the whirl is
/// bistable in the rotor's angle at power loss): each drop's figures are what `touchdown drop
/// --phase-deg` gives for the same case, and the summary and the CSV carry their medians, ranges
/// and the whirl's fraction.
#[test]
fn a_sweep_case_summarizes_its_drops_over_angles() {
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "angles",
        r#"
base = "paper"
model = "reduced"
angles = 3
[set]
"drop.duration_s" = 0.05
[[axes]]
path = "drop.support"
values = ["soft"]
"#,
    );
    let out_dir = dir.path().join("out");
    let out = run(&["sweep", "run", s(&p), "--out", s(&out_dir)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let record: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("cases/case-000000.json")).unwrap(),
    )
    .unwrap();
    let summary = &record["summary"];
    let by_angle = summary["by_angle"].as_array().unwrap();
    let angles: Vec<f64> = by_angle
        .iter()
        .map(|d| d["angle_deg"].as_f64().unwrap())
        .collect();
    assert_eq!(angles, [0.0, 120.0, 240.0]);
    let mut forces = Vec::new();
    for d in by_angle {
        let alone = run(&[
            "drop",
            "--model",
            "reduced",
            "--support",
            "soft",
            "--duration-s",
            "0.05",
            "--phase-deg",
            &d["angle_deg"].to_string(),
            "--json",
            "--out",
            s(&dir.path().join("alone.mcap")),
        ]);
        assert_eq!(alone.code, 0, "{}", alone.stderr);
        let alone: serde_json::Value = serde_json::from_str(&alone.stdout).unwrap();
        for key in [
            "max_contact_force_n",
            "max_penetration_um",
            "whirl_ratio",
            "backward_whirl",
        ] {
            assert_eq!(d[key], alone[key], "{key} at {}", d["angle_deg"]);
        }
        forces.push(d["max_contact_force_n"].as_f64().unwrap());
    }
    forces.sort_by(f64::total_cmp);
    assert_eq!(summary["max_contact_force_n"].as_f64().unwrap(), forces[1]);
    assert_eq!(
        summary["max_contact_force_n_range"],
        serde_json::json!([forces[0], forces[2]])
    );
    let whirling = by_angle
        .iter()
        .filter(|d| d["backward_whirl"] == true)
        .count();
    assert_eq!(summary["backward_whirl_drops"], whirling);
    assert_eq!(summary["drops"], 3);
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let column = |name: &str| rows[0].iter().position(|c| *c == name).unwrap();
    assert_eq!(
        rows[1][column("backward_whirl_fraction")]
            .parse::<f64>()
            .unwrap(),
        whirling as f64 / 3.0
    );
    assert_eq!(
        rows[1][column("max_contact_force_n_max")]
            .parse::<f64>()
            .unwrap(),
        forces[2]
    );
}

/// Through the command line: exit code 2, the message on stderr, and nothing run or written.
#[test]
fn plan_errors_stop_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "bad",
        "base = \"paper\"\n[[axes]]\npath = \"sfd.radial_clearance_m\"\nvalues = [2e-4]\n[[axes]]\npath = \"auxiliary_bearing.friction\"\nvalues = [0.3]\n",
    );
    let out_dir = dir.path().join("out");
    for sub in ["run", "slurm"] {
        let out = run(&["sweep", sub, s(&p), "--out", s(&out_dir)]);
        assert_eq!(out.code, 2, "{}", out.stderr);
        assert!(
            out.stderr
                .contains("bad.toml: axes[1]: unknown parameter path `auxiliary_bearing.friction`"),
            "{}",
            out.stderr
        );
        assert!(!out_dir.exists(), "sweep {sub} wrote {}", out_dir.display());
    }
}

#[test]
fn lists_times_ranges_expand_first_axis_slowest() {
    let sweep = Sweep::from_toml_str(SIX_DROPS, Path::new("six.toml")).unwrap();
    assert_eq!(sweep.name, "six");
    assert_eq!(sweep.cases.len(), 6);
    let expected = [
        (0.15e-3, true),
        (0.15e-3, false),
        (0.25e-3, true),
        (0.25e-3, false),
        (0.35e-3, true),
        (0.35e-3, false),
    ];
    for (case, (clearance_m, inertia)) in sweep.cases.iter().zip(expected) {
        let sfd = case.config.sfd.as_ref().unwrap();
        assert_eq!(sfd.radial_clearance_m, clearance_m, "case {}", case.index);
        assert_eq!(sfd.fluid_inertia, inertia, "case {}", case.index);
        assert_eq!(case.config.drop.as_ref().unwrap().duration_s, 0.02);
        assert_eq!(case.parameters[0].0, "sfd.radial_clearance_m");
        assert_eq!(case.parameters[0].1.as_f64(), Some(clearance_m));
        assert_eq!(case.parameters[1].1.as_bool(), Some(inertia));
    }
    let mut hashes: Vec<&str> = sweep.cases.iter().map(|c| c.hash.as_str()).collect();
    hashes.sort_unstable();
    hashes.dedup();
    assert_eq!(hashes.len(), 6, "every case definition has its own hash");
    // The expansion is a pure function of the plan.
    let again = Sweep::from_toml_str(SIX_DROPS, Path::new("six.toml")).unwrap();
    assert_eq!(again.cases, sweep.cases);
}

#[test]
fn monte_carlo_samples_are_reproducible_for_a_seed() {
    let text = |seed: u64| {
        format!(
            r#"
base = "paper"
[[axes]]
path = "sfd.fluid_inertia"
values = [true, false]
[[axes]]
path = "auxiliary_bearing.dynamic_friction"
random = {{ min = 0.2, max = 0.4 }}
[[axes]]
path = "rotor.unbalances[0].magnitude_kg_m"
random = {{ min = 1e-5, max = 1e-4, distribution = "log_uniform" }}
[monte_carlo]
samples = 5
seed = {seed}
"#
        )
    };
    let a = Sweep::from_toml_str(&text(42), Path::new("mc.toml")).unwrap();
    let b = Sweep::from_toml_str(&text(42), Path::new("mc.toml")).unwrap();
    let c = Sweep::from_toml_str(&text(43), Path::new("mc.toml")).unwrap();
    assert_eq!(a.cases.len(), 10, "2 grid points x 5 samples");
    assert_eq!(a.cases, b.cases);
    let friction = |s: &Sweep, i: usize| {
        s.cases[i]
            .config
            .auxiliary_bearing
            .as_ref()
            .unwrap()
            .dynamic_friction
    };
    assert_ne!(friction(&a, 0), friction(&c, 0));
    // Sample k: the k-th pair of draws of SplitMix64(seed), friction first.
    let mut rng = SplitMix64::new(42);
    for k in 0..5 {
        let u_friction = rng.next_unit();
        let u_unbalance = rng.next_unit();
        let mu = 0.2 + (0.4 - 0.2) * u_friction;
        let unbalance = (1e-5f64.ln() + (1e-4f64.ln() - 1e-5f64.ln()) * u_unbalance).exp();
        // The sample is innermost: cases k and 5 + k share it.
        for i in [k, 5 + k] {
            assert_eq!(friction(&a, i), mu, "case {i}");
            let u = a.cases[i].config.rotor.unbalances[0].magnitude_kg_m;
            assert_eq!(u, unbalance, "case {i}");
            assert!((1e-5..=1e-4).contains(&u));
        }
        assert!(a.cases[k].config.sfd.as_ref().unwrap().fluid_inertia);
        assert!(!a.cases[5 + k].config.sfd.as_ref().unwrap().fluid_inertia);
    }
}

/// A case run alone (`sweep case`) gives the same bits as in a whole local run; a sweep
/// directory with cases missing is listed by `collect` (exit 1); `run` then skips the case
/// done alone; `sweep slurm` without --submit writes the array of just the missing cases.
#[test]
fn a_case_alone_equals_the_local_run_and_collect_lists_the_missing() {
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "reduced",
        r#"
base = "paper"
model = "reduced"
[set]
"drop.duration_s" = 0.03
"drop.support" = "soft"
[[axes]]
path = "auxiliary_bearing.dynamic_friction"
values = [0.25, 0.35, 0.45]
[slurm]
max_running = 2
cpus_per_task = 1
"#,
    );
    let whole = dir.path().join("whole");
    let pieces = dir.path().join("pieces");
    let out = run(&["sweep", "run", s(&p), "--jobs", "2", "--out", s(&whole)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stdout.contains("3 of 3 cases complete"),
        "{}",
        out.stdout
    );

    let out = run(&["sweep", "case", s(&p), "--index", "1", "--out", s(&pieces)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = run(&["sweep", "collect", s(&pieces)]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stdout.contains("1 of 3 cases complete"),
        "{}",
        out.stdout
    );
    assert!(
        out.stderr.contains("case 0: missing") && out.stderr.contains("case 2: missing"),
        "{}",
        out.stderr
    );
    let record = std::fs::read(pieces.join("cases/case-000001.json")).unwrap();

    let out = run(&[
        "sweep",
        "slurm",
        s(&p),
        "--only-missing",
        "--out",
        s(&pieces),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let script = std::fs::read_to_string(pieces.join("sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0,2%2\n"), "{script}");
    assert!(script.contains("#SBATCH --cpus-per-task=1\n"), "{script}");
    let exe = std::fs::canonicalize(env!("CARGO_BIN_EXE_touchdown")).unwrap();
    assert!(
        script.contains(&format!("touchdown='{}'\n", exe.display())),
        "{script}"
    );
    assert!(script.contains("sweep case \"$plan\" --index \"$i\" --out \"$out\""));

    let out = run(&["sweep", "run", s(&p), "--out", s(&pieces)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("1 complete already, 2 to run"),
        "{}",
        out.stderr
    );
    assert_eq!(
        std::fs::read(pieces.join("cases/case-000001.json")).unwrap(),
        record,
        "the case done alone is not run again"
    );
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(pieces.join(f)).unwrap(),
            "{f}"
        );
    }
    let csv = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 4, "{csv}");
    assert!(rows[0].starts_with(
        "index,auxiliary_bearing.dynamic_friction,max_penetration_um,max_contact_force_n,"
    ));
    assert!(rows[2].starts_with("1,0.35,"), "{}", rows[2]);
    // The reduced model drops the rotor onto its bearings: real contact forces.
    for row in &rows[1..] {
        let force: f64 = row.split(',').nth(3).unwrap().parse().unwrap();
        assert!(force > 1000.0, "{row}");
    }
}

/// Reads a drop log with the Python `mcap` package: messages per topic, the `touchdown.run`
/// metadata's kind and time step, and the `touchdown.summary` metadata.
const READ_DROP_LOG_PY: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    counts = {}
    for _, channel, _ in reader.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
print(json.dumps({
    "counts": counts,
    "kind": meta["touchdown.run"]["kind"],
    "time_step_s": float(meta["touchdown.run"]["time_step_s"]),
    "summary": json.loads(meta["touchdown.summary"]["summary_json"]),
}))
"#;

/// A reduced sweep keeps each case's MCAP log: the reduced drop at its 10 kHz step on the
/// high-fidelity drop's channels, read by Python `mcap`, its summary the case record's.
#[test]
fn a_reduced_sweep_keeps_each_cases_log() {
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "kept",
        r#"
base = "paper"
model = "reduced"
keep_mcap = true
[set]
"drop.duration_s" = 0.03
"drop.support" = "soft"
[[axes]]
path = "auxiliary_bearing.dynamic_friction"
values = [0.25, 0.45]
"#,
    );
    let out_dir = dir.path().join("out");
    let out = run(&["sweep", "run", s(&p), "--jobs", "2", "--out", s(&out_dir)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let mut forces = Vec::new();
    for case in 0..2 {
        let log = out_dir.join(format!("mcap/case-{case:06}.mcap"));
        let read = common::python_json(&["-c", READ_DROP_LOG_PY], &log);
        assert_eq!(read["kind"], "reduced drop", "{read}");
        assert_eq!(read["time_step_s"], 1e-4, "{read}");
        // 0.03 s at 100 us.
        for topic in ["/rotor/state", "/ab/contact", "/ab/thermal", "/energy"] {
            assert_eq!(read["counts"][topic], 300, "{topic}: {read}");
        }
        let record: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out_dir.join(format!("cases/case-{case:06}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(record["outcome"], "complete", "{record}");
        // One angle a case: its medians are the logged drop's figures.
        for key in ["max_contact_force_n", "max_penetration_um"] {
            assert_eq!(
                read["summary"][key], record["summary"][key],
                "case {case}: {key}"
            );
        }
        let first_contact = read["summary"]["first_contact_s"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|t| t.as_f64())
            .fold(f64::INFINITY, f64::min);
        assert_eq!(record["summary"]["first_contact_s"], first_contact);
        assert_eq!(record["summary"]["drops"], 1);
        forces.push(record["summary"]["max_contact_force_n"].as_f64().unwrap());
    }
    assert!(forces[0] > 1000.0 && forces[0] != forces[1], "{forces:?}");
}

/// A case whose drop fails (a time step far too long for the contacts) is recorded as failed
/// with its error, listed (exit 1), left out of the merge, and run again by the next `run`; a
/// kept MCAP log is part of a complete case.
#[test]
fn failed_cases_are_recorded_listed_and_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "steps",
        r#"
base = "paper"
keep_mcap = true
[set]
"drop.duration_s" = 0.005
"drop.output_interval_s" = 1e-4
[[axes]]
path = "drop.time_step_s"
values = [1e-6, 1e-4]
"#,
    );
    let out_dir = dir.path().join("out");
    let out = run(&["sweep", "run", s(&p), "--out", s(&out_dir)]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("1 failed and 0 missing of 2 cases")
            && out
                .stderr
                .contains("case 1: failed: the state became non-finite"),
        "{}",
        out.stderr
    );
    let record: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("cases/case-000001.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(record["outcome"], "failed");
    assert!(record["summary"].is_null());
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "the header and case 0: {csv}");
    let mcap = out_dir.join("mcap/case-000000.mcap");
    assert!(std::fs::metadata(&mcap).unwrap().len() > 1000);
    assert!(!out_dir.join("mcap/case-000001.mcap").exists());

    // Without its log, case 0 is not complete either.
    std::fs::remove_file(&mcap).unwrap();
    let out = run(&["sweep", "collect", s(&out_dir)]);
    assert_eq!(out.code, 1);
    assert!(
        out.stderr
            .contains("case 0: missing: its MCAP log is missing"),
        "{}",
        out.stderr
    );
    let out = run(&["sweep", "run", s(&p), "--out", s(&out_dir)]);
    assert_eq!(out.code, 1);
    assert!(
        out.stderr.contains("0 complete already, 2 to run"),
        "{}",
        out.stderr
    );
    assert!(mcap.is_file());
}

fn complete_cases(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("cases"))
        .map(|r| {
            r.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("case-") && n.ends_with(".json"))
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// A sweep killed (SIGKILL) after some cases finished resumes where it stopped: the finished
/// cases' files are left as they were (same bytes, inode and modification time) and the rest
/// run.
#[test]
fn a_killed_sweep_resumes_without_rerunning_finished_cases() {
    use std::os::unix::fs::MetadataExt;
    let dir = tempfile::tempdir().unwrap();
    let p = plan(
        dir.path(),
        "resume",
        r#"
base = "paper"
[set]
"drop.duration_s" = 0.04
[[axes]]
path = "sfd.radial_clearance_m"
values = [0.15e-3, 0.2e-3, 0.25e-3, 0.3e-3, 0.35e-3, 0.4e-3]
"#,
    );
    let out_dir = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["sweep", "run", s(&p), "--jobs", "1", "--out", s(&out_dir)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Watchdog only: the cases take about a second each.
    let deadline = Instant::now() + Duration::from_secs(300);
    while complete_cases(&out_dir).len() < 2 {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended early");
        assert!(Instant::now() < deadline, "no two cases finished in 300 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let finished: Vec<(PathBuf, Vec<u8>, u64, i64, i64)> = complete_cases(&out_dir)
        .into_iter()
        .map(|f| {
            let m = std::fs::metadata(&f).unwrap();
            let bytes = std::fs::read(&f).unwrap();
            (f, bytes, m.ino(), m.mtime(), m.mtime_nsec())
        })
        .collect();
    let n = finished.len();
    assert!(
        (2..6).contains(&n),
        "killed with {n} of 6 cases finished: the kill came too late to test resuming"
    );
    assert!(
        !out_dir.join("sweep.csv").exists(),
        "killed before the merge"
    );

    let out = run(&["sweep", "run", s(&p), "--jobs", "1", "--out", s(&out_dir)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr
            .contains(&format!("{n} complete already, {} to run", 6 - n)),
        "{}",
        out.stderr
    );
    assert_eq!(
        out.stderr.matches(" done in ").count(),
        6 - n,
        "only the unfinished cases run: {}",
        out.stderr
    );
    for (f, bytes, ino, mtime, mtime_nsec) in &finished {
        let m = std::fs::metadata(f).unwrap();
        assert_eq!(&std::fs::read(f).unwrap(), bytes, "{}", f.display());
        assert_eq!(
            (m.ino(), m.mtime(), m.mtime_nsec()),
            (*ino, *mtime, *mtime_nsec),
            "{} was rewritten",
            f.display()
        );
    }
    assert!(
        out.stdout.contains("6 of 6 cases complete"),
        "{}",
        out.stdout
    );
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
    let indices: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(indices, ["0", "1", "2", "3", "4", "5"]);
    // A third run has nothing left to do.
    let out = run(&["sweep", "run", s(&p), "--out", s(&out_dir)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("6 complete already, 0 to run"),
        "{}",
        out.stderr
    );
}

/// The single-node cluster of `scripts/slurm.sh`, stopped (by the PIDs it recorded) when
/// dropped, whether the test passed or not.
struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn script() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm.sh")
    }

    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(Self::script())
            .args(["down", s(&self.dir)])
            .status();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Whether this machine can run the cluster; in CI it must.
fn slurm_available() -> bool {
    let tools = ["slurmctld", "slurmd", "sbatch", "squeue", "munged"];
    let missing: Vec<&str> = tools
        .iter()
        .copied()
        .filter(|t| {
            !["/usr/sbin", "/usr/bin"]
                .iter()
                .any(|d| Path::new(d).join(t).is_file())
        })
        .collect();
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if missing.is_empty() && root {
        return true;
    }
    let why = if missing.is_empty() {
        "the cluster's daemons need root".to_string()
    } else {
        format!(
            "{} not installed (scripts/setup.sh installs Slurm and MUNGE)",
            missing.join(", ")
        )
    };
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "CI=true but the Slurm test cannot run: {why}"
    );
    eprintln!("SKIPPED slurm_job_array_matches_a_local_run: {why}");
    false
}

/// Runs touchdown with `SLURM_CONF`, under a watchdog (a hung array fails the test instead of
/// blocking it).
fn run_with_cluster(cluster: &Cluster, args: &[&str]) -> common::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .env("SLURM_CONF", cluster.conf())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(600);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("touchdown {args:?} still running after 600 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    common::Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A single-node Slurm cluster on this machine runs the sweep as job arrays (two cases per
/// task); the merged table is byte for byte the local run's. A removed result is listed by
/// `collect` and rerun alone by `--only-missing`.
#[test]
fn slurm_job_array_matches_a_local_run() {
    if !slurm_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = plan(dir.path(), "six", SIX_DROPS);
    let local = dir.path().join("local");
    let out = run(&["sweep", "run", s(&p), "--jobs", "2", "--out", s(&local)]);
    assert_eq!(out.code, 0, "{}", out.stderr);

    let cluster = Cluster {
        dir: dir.path().join("cluster"),
    };
    let up = Command::new(Cluster::script())
        .args(["up", s(&cluster.dir)])
        .env("SLURMCTLD_PORT", free_port().to_string())
        .env("SLURMD_PORT", free_port().to_string())
        .output()
        .unwrap();
    assert!(
        up.status.success(),
        "scripts/slurm.sh up failed: {}",
        String::from_utf8_lossy(&up.stderr)
    );
    let pids = std::fs::read_to_string(cluster.dir.join("pids")).unwrap();
    assert!(
        pids.contains("slurmctld ") && pids.contains("slurmd "),
        "{pids}"
    );

    let remote = dir.path().join("slurm");
    let args = [
        "sweep",
        "slurm",
        s(&p),
        "--out",
        s(&remote),
        "--chunk",
        "2",
        "--submit",
        "--wait",
    ];
    let out = run_with_cluster(&cluster, &args);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stdout.contains("in 3 array tasks (--array=0-2)"),
        "{}",
        out.stdout
    );
    assert!(out.stdout.contains(": 3 COMPLETED"), "{}", out.stdout);
    let out = run(&["sweep", "collect", s(&remote)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(local.join(f)).unwrap(),
            std::fs::read(remote.join(f)).unwrap(),
            "{f}: the array's merge differs from the local run's"
        );
    }
    // The cases did run in array tasks.
    let record: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(remote.join("cases/case-000003.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(record["provenance"]["runner"], "sweep case");
    assert_eq!(record["provenance"]["slurm_array_task_id"], "1");

    std::fs::remove_file(remote.join("cases/case-000004.json")).unwrap();
    let out = run(&["sweep", "collect", s(&remote)]);
    assert_eq!(out.code, 1);
    assert!(out.stderr.contains("case 4: missing"), "{}", out.stderr);
    let args = [
        "sweep",
        "slurm",
        s(&p),
        "--out",
        s(&remote),
        "--only-missing",
        "--submit",
        "--wait",
    ];
    let out = run_with_cluster(&cluster, &args);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stdout
            .contains("1 of 6 cases in 1 array tasks (--array=4)"),
        "{}",
        out.stdout
    );
    let out = run(&["sweep", "collect", s(&remote)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for f in ["sweep.csv", "sweep.json"] {
        assert_eq!(
            std::fs::read(local.join(f)).unwrap(),
            std::fs::read(remote.join(f)).unwrap(),
            "{f} after --only-missing"
        );
    }
    drop(cluster);
    assert!(
        !dir.path().join("cluster/pids").exists(),
        "slurm.sh down removes the PID list once the daemons are gone"
    );
}
