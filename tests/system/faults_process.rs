//! Process faults, end to end with the product binary: an emulator killed with SIGKILL (its log
//! checked and recovered, its shared-memory resources cleaned by the next emulator), a log cut at
//! any offset, and a disk that fills up in the middle of a run.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use touchdown::log::read::read_raw_topics;
use touchdown::log::run_log::{TOPIC_ROTOR, TOPIC_TIMING};
use touchdown::runtime::shm::node_counts;

fn prefix(test: &str) -> String {
    common::iox2_prefix(&format!("fp_{test}"))
}

use common::{finish, touchdown_command as touchdown};

/// A child process killed (SIGKILL) and reaped when dropped, so a failing test leaves no
/// emulator behind.
struct Running(Child);

impl Running {
    /// SIGKILL now; the status it ended with.
    fn kill(&mut self) -> std::process::ExitStatus {
        self.0.kill().expect("SIGKILL");
        self.0.wait().expect("reaped")
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `touchdown log check --json FILE`: exit code and report.
fn log_check(file: &Path) -> (i32, serde_json::Value, String) {
    let out = common::run(&["log", "check", "--json", path_str(file)]);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    let report = if out.stdout.trim().is_empty() {
        serde_json::Value::Null
    } else {
        json(&out.stdout)
    };
    (out.code, report, out.stderr)
}

/// `touchdown log recover --json FILE --out FIXED`: exit code, report, stderr.
fn log_recover(file: &Path, fixed: &Path) -> (i32, serde_json::Value, String) {
    let out = common::run(&[
        "log",
        "recover",
        "--json",
        path_str(file),
        "--out",
        path_str(fixed),
    ]);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
    let report = if out.stdout.trim().is_empty() {
        serde_json::Value::Null
    } else {
        json(&out.stdout)
    };
    (out.code, report, out.stderr)
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

fn wait_until(what: &str, limit: Duration, mut condition: impl FnMut() -> bool) {
    let started = Instant::now();
    while !condition() {
        assert!(started.elapsed() < limit, "{what} within {limit:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The `step` field of every `/rotor/state` and `/rt/timing` message of `file`: each channel's
/// sequence numbers count 1, 2, 3, ... and its log times strictly increase, and the steps advance
/// by one stride (the log decimation) from step 0. Returns the state messages and the last
/// state step.
fn assert_state_gapless(file: &Path) -> (u64, u64) {
    let topics = read_raw_topics(file, &[TOPIC_ROTOR, TOPIC_TIMING]).expect("the log reads");
    let mut last_state_step = 0;
    for topic in [TOPIC_ROTOR, TOPIC_TIMING] {
        let messages = &topics[topic];
        assert!(messages.len() > 2, "{topic}: {} messages", messages.len());
        let steps: Vec<u64> = messages
            .iter()
            .map(|m| u(&json(std::str::from_utf8(&m.data).expect("utf-8"))["step"]))
            .collect();
        let stride = steps[1] - steps[0];
        assert!(stride > 0, "{topic}: steps {} then {}", steps[0], steps[1]);
        for (k, (m, w)) in messages.iter().zip(messages.windows(2)).enumerate() {
            assert_eq!(m.sequence, k as u32 + 1, "{topic}: message {k}");
            assert!(
                w[1].log_time_ns > w[0].log_time_ns,
                "{topic}: log time {} after {}",
                w[1].log_time_ns,
                w[0].log_time_ns
            );
        }
        for (k, w) in steps.windows(2).enumerate() {
            assert_eq!(w[1] - w[0], stride, "{topic}: gap after message {k}");
        }
        if topic == TOPIC_ROTOR {
            assert_eq!(steps[0], 0, "the state starts with the initial sample");
            last_state_step = *steps.last().expect("steps");
        }
    }
    (topics[TOPIC_ROTOR].len() as u64, last_state_step)
}

/// The Python `mcap` reader reads `fixed` through to its summary, and sees what `check` saw.
fn assert_python_reads_all_of(fixed: &Path, check: &serde_json::Value) {
    let py = common::check_mcap(fixed);
    assert_eq!(py["bad_json"], 0, "{py}");
    assert_eq!(py["statistics_message_count"], check["messages"], "{py}");
    let counts: BTreeMap<String, u64> =
        serde_json::from_value(py["counts"].clone()).expect("counts");
    let expected: BTreeMap<String, u64> =
        serde_json::from_value(check["topics"].clone()).expect("topics");
    assert_eq!(counts, expected, "{py}");
    assert_eq!(py["metadata"], check["metadata"], "{py}");
    assert_eq!(py["attachments"], check["attachments"], "{py}");
}

/// An emulator killed with SIGKILL in the middle of a real-time run: `log check` says its log is
/// incomplete (exit 2) and how much is readable, `log recover` writes a complete file holding
/// exactly that many messages (the Python reader reads it to its summary), and the recovered
/// state and timing channels run from step 0 without a gap. Prints the figures.
#[test]
fn sigkill_mid_run_loses_only_the_open_chunk_and_recovers_the_rest() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("killed.mcap");
    let mut child = Running(
        touchdown(
            &[
                "emulate",
                "--no-realtime",
                "--no-publish",
                "--duration-s",
                "120",
                "--out",
                path_str(&log),
            ],
            &prefix("sigkill"),
        )
        .spawn()
        .expect("spawn"),
    );
    const CHUNKS_BEFORE_KILL: u64 = 3;
    wait_until(
        "the log holds whole chunks",
        Duration::from_secs(120),
        || {
            log.exists() && {
                let (_, c, _) = log_check(&log);
                c["chunks"].as_u64().unwrap_or(0) >= CHUNKS_BEFORE_KILL
            }
        },
    );
    // `Child::kill` is SIGKILL: the emulator gets no chance to finish its log.
    let status = child.kill();
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&status),
        Some(libc::SIGKILL)
    );

    let file_bytes = std::fs::metadata(&log).expect("the log").len();
    let (code, check, stderr) = log_check(&log);
    assert_eq!(code, 2, "an incomplete log: {stderr}");
    assert_eq!(check["complete"], false, "{check}");
    assert_eq!(check["header"], true, "{check}");
    assert_eq!(check["footer"], false, "{check}");
    assert_eq!(u(&check["file_bytes"]), file_bytes, "{check}");
    assert!(u(&check["chunks"]) >= CHUNKS_BEFORE_KILL, "{check}");
    let damage = &check["damage"];
    let offset_bytes = u(&damage["offset_bytes"]);
    let lost_bytes = u(&damage["lost_bytes"]);
    assert_eq!(offset_bytes + lost_bytes, file_bytes, "{check}");
    assert_eq!(u(&check["readable_bytes"]), offset_bytes, "{check}");
    assert!(
        stderr.contains(path_str(&log)) && stderr.contains(&format!("offset {offset_bytes}")),
        "the error names the file and the offset: {stderr}"
    );

    let fixed = dir.path().join("fixed.mcap");
    let (code, recovery, stderr) = log_recover(&log, &fixed);
    assert_eq!(code, 0, "{stderr}");
    let messages = u(&check["messages"]);
    assert_eq!(u(&recovery["messages"]), messages, "{recovery}");
    assert_eq!(u(&recovery["lost_bytes"]), lost_bytes, "{recovery}");
    assert_eq!(
        std::fs::metadata(&log).expect("the input").len(),
        file_bytes,
        "the input is left as it was"
    );

    let (code, fixed_check, stderr) = log_check(&fixed);
    assert_eq!(code, 0, "the recovered log is complete: {stderr}");
    assert_eq!(fixed_check["complete"], true, "{fixed_check}");
    assert_eq!(fixed_check["topics"], check["topics"], "{fixed_check}");
    assert_eq!(
        fixed_check["statistics_message_count"], check["messages"],
        "{fixed_check}"
    );
    assert_python_reads_all_of(&fixed, &check);
    let metadata = check["metadata"].as_array().expect("metadata");
    assert!(metadata.iter().any(|m| m == "touchdown.run"), "{check}");
    assert!(
        !check["attachments"]
            .as_array()
            .expect("attachments")
            .is_empty()
    );

    let (states, last_step) = assert_state_gapless(&fixed);
    println!(
        "SIGKILL: log {file_bytes} bytes, {lost_bytes} bytes lost after offset {offset_bytes}; \
         recovered {messages} messages in {} chunks ({states} state messages, up to step \
         {last_step}), into {} bytes",
        check["chunks"], recovery["out_bytes"]
    );
}

/// A complete log of the default scenario, 1 s in virtual time: several chunks.
fn virtual_time_log(dir: &Path, name: &str) -> PathBuf {
    let log = dir.join(format!("{name}.mcap"));
    let (code, _, stderr) = finish(
        touchdown(
            &[
                "emulate",
                "--virtual-time",
                "--no-publish",
                "--duration-s",
                "1",
                "--out",
                path_str(&log),
            ],
            &prefix(name),
        )
        .spawn()
        .expect("spawn"),
        Duration::from_secs(120),
    );
    assert_eq!(code, 0, "{stderr}");
    log
}

/// A complete virtual-time log cut at offsets in its magic, its header, the middle and the end
/// of each chunk, its summary and its end magic: `log check` says incomplete (exit 2) with the
/// damage at or before the cut and exactly the chunks that end before the cut; `log recover`
/// either writes a complete file the Python reader reads with the messages `check` counted, or
/// (nothing before the header) fails with exit 1 naming the file and the offset. Never a panic.
#[test]
fn recover_handles_a_log_cut_at_any_offset() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = virtual_time_log(dir.path(), "cuts");
    let bytes = std::fs::read(&log).expect("the log");
    let (code, whole, _) = log_check(&log);
    assert_eq!(code, 0, "{whole}");
    let summary = mcap::Summary::read(&bytes)
        .expect("the summary reads")
        .expect("a summary");
    let chunk_ends: Vec<u64> = summary
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .collect();
    assert!(chunk_ends.len() >= 3, "{} chunks", chunk_ends.len());
    assert_eq!(u(&whole["chunks"]), chunk_ends.len() as u64);
    let data_end_bytes = summary
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .max()
        .expect("chunks");
    let file_bytes = bytes.len() as u64;
    let mut cuts = vec![0, 4, 8, 12];
    for c in &summary.chunk_indexes {
        cuts.push(c.chunk_start_offset + c.chunk_length / 2);
        cuts.push(c.chunk_start_offset + c.chunk_length);
    }
    let footer = mcap::read::footer(&bytes).expect("a footer");
    cuts.extend([footer.summary_start + 5, file_bytes - 8, file_bytes - 1]);
    cuts.sort_unstable();

    let mut recovered_before = 0;
    for cut in cuts {
        let cut_file = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&cut_file, &bytes[..cut as usize]).expect("write the cut");
        let (code, check, stderr) = log_check(&cut_file);
        assert_eq!(code, 2, "cut at {cut}: {check} {stderr}");
        let offset = u(&check["damage"]["offset_bytes"]);
        assert!(offset <= cut, "cut at {cut}: damage at {offset}");
        assert!(
            stderr.contains(path_str(&cut_file)) && stderr.contains(&format!("offset {offset}")),
            "cut at {cut}: {stderr}"
        );
        let whole_chunks = chunk_ends.iter().filter(|&&end| end <= cut).count() as u64;
        assert_eq!(u(&check["chunks"]), whole_chunks, "cut at {cut}: {check}");
        if cut > data_end_bytes {
            assert_eq!(
                check["messages"], whole["messages"],
                "cut at {cut}: {check}"
            );
        }

        let fixed = dir.path().join(format!("fixed-{cut}.mcap"));
        let (code, recovery, stderr) = log_recover(&cut_file, &fixed);
        if check["header"] == true {
            assert_eq!(code, 0, "cut at {cut}: {stderr}");
            assert_eq!(recovery["messages"], check["messages"], "cut at {cut}");
            let (code, fixed_check, stderr) = log_check(&fixed);
            assert_eq!(code, 0, "cut at {cut}: {stderr}");
            assert_eq!(fixed_check["messages"], check["messages"], "cut at {cut}");
            assert_python_reads_all_of(&fixed, &check);
            let messages = u(&check["messages"]);
            assert!(messages >= recovered_before, "cut at {cut}");
            recovered_before = messages;
        } else {
            assert_eq!(code, 1, "cut at {cut}: {recovery}");
            assert!(
                stderr.contains(path_str(&cut_file))
                    && stderr.contains(&format!("offset {offset}")),
                "cut at {cut}: {stderr}"
            );
            assert!(!fixed.exists(), "cut at {cut}: no output without a header");
        }
    }
    assert_eq!(recovered_before, u(&whole["messages"]));

    // The input is never overwritten.
    let (code, _, stderr) = log_recover(&log, &log);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("refusing to overwrite"), "{stderr}");
    assert_eq!(std::fs::read(&log).expect("the log"), bytes);
    // A file that is not MCAP is unreadable: exit 1, naming the file.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").expect("write");
    let (code, _, stderr) = log_check(&junk);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains(path_str(&junk)) && stderr.contains("not an MCAP file"));
}

/// Messages per topic of each chunk of a complete log, read by the independent Python `mcap`
/// package (`scripts/mcap_chunks.py`): offset, length and counts.
fn python_chunks(log: &Path) -> Vec<(u64, u64, BTreeMap<String, u64>)> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/mcap_chunks.py");
    let listing = common::python_json(&[path_str(&script)], log);
    listing["chunks"]
        .as_array()
        .expect("chunks")
        .iter()
        .map(|c| {
            let counts = serde_json::from_value(c["counts"].clone()).expect("counts");
            (u(&c["offset"]), u(&c["length"]), counts)
        })
        .collect()
}

/// Issue 22, 1: a log with bytes flipped inside one chunk (16 random bytes: CRC, decompression
/// or record lengths fail), or with that chunk's record length overwritten (its framing broken):
/// `log check` reports the damaged stretch by offset and reads every other chunk (exit 2), and
/// `log recover` keeps every message of the other chunks — the Python reader finds exactly the
/// original's messages less those of the damaged chunk. Never an abort: before the fix, seeds of
/// this kind made the mcap crate allocate 3.6e18 bytes.
#[test]
fn a_corrupted_chunk_is_reported_by_offset_and_recover_keeps_every_other() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = virtual_time_log(dir.path(), "corrupt");
    let bytes = std::fs::read(&log).expect("the log");
    let (_, whole, _) = log_check(&log);
    let chunks = python_chunks(&log);
    assert!(chunks.len() >= 4, "{chunks:?}");
    let mut whole_topics: BTreeMap<String, u64> =
        serde_json::from_value(whole["topics"].clone()).expect("topics");
    whole_topics.retain(|_, n| *n > 0);
    let data_end_at = mcap::read::footer(&bytes).expect("a footer").summary_start - 13;
    let mut rng = touchdown::rng::SplitMix64::new(22);
    for case in 0..8 {
        let k = 1 + case % (chunks.len() - 1);
        let (offset, length, in_chunk) = &chunks[k];
        let mut damaged = bytes.clone();
        let framing_broken = case >= 6;
        if framing_broken {
            // The record length, just after the opcode.
            let at = *offset as usize + 1;
            damaged[at..at + 8].copy_from_slice(&(rng.next_u64() | 1 << 62).to_le_bytes());
        } else {
            for _ in 0..16 {
                let at = offset + 9 + rng.next_u64() % (length - 9);
                damaged[at as usize] ^= 1 + (rng.next_u64() % 255) as u8;
            }
        }
        let file = dir.path().join(format!("damaged-{case}.mcap"));
        std::fs::write(&file, &damaged).expect("write");
        let (code, check, stderr) = log_check(&file);
        assert_eq!(code, 2, "case {case}: {check} {stderr}");
        let skipped = check["skipped"].as_array().expect("skipped");
        assert_eq!(skipped.len(), 1, "case {case}: {check}");
        assert_eq!(u(&skipped[0]["offset_bytes"]), *offset, "case {case}");
        // Reading resumes at the next chunk, or at the data end record (opcode, length, CRC)
        // just before the summary.
        let next = chunks.get(k + 1).map_or(data_end_at, |c| c.0);
        let lost = if framing_broken {
            next - offset
        } else {
            *length
        };
        assert_eq!(u(&skipped[0]["lost_bytes"]), lost, "case {case}: {check}");
        assert!(check["damage"].is_null(), "case {case}: {check}");
        assert!(
            stderr.contains(&format!("offset {offset}")) && stderr.contains(path_str(&file)),
            "case {case}: {stderr}"
        );
        let expected: BTreeMap<String, u64> = whole_topics
            .iter()
            .map(|(t, n)| (t.clone(), n - in_chunk.get(t).copied().unwrap_or(0)))
            .filter(|(_, n)| *n > 0)
            .collect();
        let topics: BTreeMap<String, u64> =
            serde_json::from_value(check["topics"].clone()).expect("topics");
        assert_eq!(topics, expected, "case {case}");

        let fixed = dir.path().join(format!("fixed-{case}.mcap"));
        let (code, recovery, stderr) = log_recover(&file, &fixed);
        assert_eq!(code, 0, "case {case}: {stderr}");
        assert_eq!(u(&recovery["lost_bytes"]), lost, "case {case}");
        let (code, fixed_check, stderr) = log_check(&fixed);
        assert_eq!(code, 0, "case {case}: {stderr}");
        assert_eq!(fixed_check["messages"], check["messages"], "case {case}");
        assert_python_reads_all_of(&fixed, &check);
    }
}

/// An emulator publishing its state, killed with SIGKILL, leaves its iceoryx2 node behind; the
/// next `touchdown emulate` with the same prefix and instance starts, reports the dead nodes it
/// cleaned (at least the killed publisher's) and a monitor receives its state without a gap.
#[test]
fn the_next_emulator_cleans_up_after_one_killed_with_sigkill() {
    let prefix = prefix("stale");
    let dir = tempfile::tempdir().expect("temp dir");
    let first_log = dir.path().join("first.mcap");
    let mut first = Running(
        touchdown(
            &[
                "emulate",
                "--no-realtime",
                "--duration-s",
                "120",
                "--out",
                path_str(&first_log),
            ],
            &prefix,
        )
        .spawn()
        .expect("spawn the first emulator"),
    );
    // The first emulator publishes: a monitor gets a few samples from it.
    let (code, out, err) = finish(
        touchdown(
            &["monitor", "--json", "--count", "5", "--timeout-s", "60"],
            &prefix,
        )
        .spawn()
        .expect("spawn monitor"),
        Duration::from_secs(120),
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["received"], 5);
    first.kill();
    // The killed emulator's node is dead, its resources stale.
    let before = node_counts(Some(&prefix)).expect("list the nodes");
    assert!(before.dead >= 1, "{before:?}");

    let second_log = dir.path().join("second.mcap");
    let second = touchdown(
        &[
            "emulate",
            "--no-realtime",
            "--duration-s",
            "4",
            "--json",
            "--out",
            path_str(&second_log),
        ],
        &prefix,
    )
    .spawn()
    .expect("spawn the second emulator");
    // iceoryx2 nodes clean dead nodes when they are created, so a monitor started before the
    // emulator's publisher would clean the killed one's first: start it once the emulator has
    // logged a whole chunk (a fifth of a simulated second), long after its publisher opened.
    wait_until(
        "a whole chunk in the second emulator's log",
        Duration::from_secs(60),
        || second_log.exists() && log_check(&second_log).1["chunks"].as_u64().unwrap_or(0) >= 1,
    );
    let (mcode, mout, merr) = finish(
        touchdown(
            &["monitor", "--json", "--count", "200", "--timeout-s", "30"],
            &prefix,
        )
        .spawn()
        .expect("spawn monitor"),
        Duration::from_secs(120),
    );
    let (code, out, err) = finish(second, Duration::from_secs(120));
    // INCONCLUSIVE (3) when the machine stalled the emulator around its power loss: what is
    // tested here is the clean-up.
    assert!(code == 0 || code == 3, "{err}");
    let r = json(&out);
    // The second emulator removes them at its start, unless a node another process created
    // in between (iceoryx2 cleans dead nodes as it creates one) was first: none is left.
    let cleaned = u(&r["shm"]["stale_nodes_cleaned"]);
    let after = node_counts(Some(&prefix)).expect("list the nodes");
    assert_eq!(
        after.dead, 0,
        "{after:?}; the emulator cleaned {cleaned}: {r}"
    );
    assert!(r["shm"]["error"].is_null(), "{r}");
    assert!(u(&r["shm"]["published"]) > 0, "{r}");
    assert_eq!(mcode, 0, "{merr}");
    let m = json(&mout);
    assert_eq!(m["received"], 200, "{m}");
    assert_eq!(m["gaps"], 0, "{m}");
    println!(
        "iceoryx2 nodes dead after the kill: {}; cleaned by the next emulator: {cleaned}; \
         dead after its start: {}; monitor received {}",
        before.dead, after.dead, m["received"]
    );
}

/// A small tmpfs mounted for one test, unmounted when dropped.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    /// `None` (the test is skipped) where mounting is not allowed.
    fn mount(size_bytes: u64) -> Option<Self> {
        let dir = tempfile::tempdir().expect("temp dir");
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size_bytes}"), "tmpfs"])
            .arg(dir.path())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self { dir })
    }

    fn path(&self) -> PathBuf {
        self.dir.path().to_path_buf()
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

/// A disk that fills up in the middle of a virtual-time run: the solver runs all its steps to the
/// scenario's end, the drop is computed and the verdict evaluated, the report names the logger's
/// failure (ENOSPC, the file, the records lost) and the exit status is 1 because evidence was
/// lost; `log recover` turns what reached the disk into a complete log.
#[test]
fn a_full_disk_stops_the_logger_not_the_solver() {
    const DISK_BYTES: u64 = 400 * 1024;
    let Some(disk) = SmallDisk::mount(DISK_BYTES) else {
        eprintln!("skipped: cannot mount a tmpfs (needs root)");
        return;
    };
    let log = disk.path().join("run.mcap");
    let (code, out, err) = finish(
        touchdown(
            &[
                "emulate",
                "--virtual-time",
                "--no-publish",
                "--json",
                "--duration-s",
                "1",
                "--out",
                path_str(&log),
            ],
            &prefix("fulldisk"),
        )
        .spawn()
        .expect("spawn"),
        Duration::from_secs(120),
    );
    assert_eq!(code, 1, "evidence was lost: {err}");
    let r = json(&out);
    assert_eq!(u(&r["timing"]["steps"]), 10_000, "{r}");
    let sim_time_s = r["sim_time_s"].as_f64().expect("time");
    assert!((sim_time_s - 1.0).abs() < 1e-9, "{sim_time_s}");
    assert!(r["drop"]["touchdown_time_s"].as_f64().is_some(), "{r}");
    assert!(r["verdict"]["pass"].is_boolean(), "{r}");
    assert!(r["error"].is_null(), "{r}");
    let error = r["log"]["error"].as_str().expect("the logger's error");
    assert!(
        error.contains("No space left on device") && error.contains(path_str(&log)),
        "{error}"
    );
    let records_lost = u(&r["log"]["records_lost"]);
    assert!(records_lost > 0, "{r}");
    assert!(error.contains(&format!("{records_lost} of ")), "{error}");
    assert!(
        err.contains("incomplete") && err.contains("records lost"),
        "the message says evidence was lost: {err}"
    );
    let file_bytes = std::fs::metadata(&log).expect("the log").len();
    assert_eq!(u(&r["log"]["bytes"]), file_bytes, "{r}");

    let (code, check, _) = log_check(&log);
    assert_eq!(code, 2, "{check}");
    let elsewhere = tempfile::tempdir().expect("temp dir");
    let fixed = elsewhere.path().join("fixed.mcap");
    let (code, recovery, stderr) = log_recover(&log, &fixed);
    assert_eq!(code, 0, "{stderr}");
    let messages = u(&recovery["messages"]);
    assert!(
        messages > 0 && messages <= u(&r["log"]["messages"]),
        "{recovery}"
    );
    assert_python_reads_all_of(&fixed, &check);
    assert_state_gapless(&fixed);
    println!(
        "full disk ({DISK_BYTES} bytes): run to {sim_time_s} s, {records_lost} records lost; \
         {file_bytes} bytes on disk, {messages} messages recovered"
    );
}
