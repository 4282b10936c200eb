//! Fuzz harnesses on stable Rust (issue 10): proptest drives random and mutated inputs into
//! the parsers that take outside input — the configuration loader, the CAN decoder, the
//! candump parser and the run-log reader behind replay — and each asserts that no input
//! panics and that every rejection comes with a message.
//!
//! Cases per target: `TOUCHDOWN_FUZZ_CASES` (default 5000; the replay model check runs on one
//! case in 50 of the mutated logs). Each target prints how many inputs it tried:
//! `cargo test --release --test fuzz -- --nocapture`. Inputs that once panicked are kept as
//! regression cases at the end of the file.

use crate::common;

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use touchdown::can::{Frame, Protocol};
use touchdown::config::{MachineConfig, PAPER_TOML, Source};
use touchdown::log::can_frames::read_can_records;
use touchdown::log::candump::{Line, import, parse_line};
use touchdown::log::read::{metadata, read_raw_topics, run_config};
use touchdown::log::recover::{check, recover};
use touchdown::log::run_log::{TOPIC_EVENTS, TOPIC_ROTOR};
use touchdown::replay::send::Schedule;
use touchdown::replay::verify::verify;
use touchdown::rig::controller::Fault;
use touchdown::runtime::run::run;
use touchdown::scenario::Scenario;

/// Cases per target.
fn cases() -> u32 {
    std::env::var("TOUCHDOWN_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5000)
}

/// A deterministic runner (the same inputs in every run) that does not write regression files.
fn runner() -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases: cases(),
            failure_persistence: None,
            ..Config::default()
        },
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    )
}

/// Runs `body` on `strategy`'s inputs; panics (the test fails) with the minimal failing input.
fn fuzz<S: Strategy>(name: &str, strategy: S, body: impl Fn(S::Value) -> Result<(), TestCaseError>)
where
    S::Value: std::fmt::Debug,
{
    let tried = AtomicU64::new(0);
    let result = runner().run(&strategy, |input| {
        tried.fetch_add(1, Ordering::Relaxed);
        body(input)
    });
    println!(
        "fuzz {name}: {} inputs tried (shrinking included)",
        tried.load(Ordering::Relaxed)
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

/// A mutation of a text or byte string: what to do at a position.
#[derive(Debug, Clone)]
enum Edit {
    /// Overwrite a byte.
    Set(usize, u8),
    /// Delete a range.
    Delete(usize, usize),
    /// Insert bytes.
    Insert(usize, Vec<u8>),
    /// Cut the end off.
    Truncate(usize),
    /// Copy a range elsewhere (duplicates records, keys, lines).
    Duplicate(usize, usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), 1usize..256, any::<usize>())
            .prop_map(|(a, n, b)| Edit::Duplicate(a, n, b)),
    ]
}

fn apply(bytes: &mut Vec<u8>, edits: &[Edit]) {
    for e in edits {
        let len = bytes.len().max(1);
        match e {
            Edit::Set(i, b) => {
                if let Some(x) = bytes.get_mut(i % len) {
                    *x = *b;
                }
            }
            Edit::Delete(i, n) => {
                let start = (i % len).min(bytes.len());
                let end = (start + n).min(bytes.len());
                bytes.drain(start..end);
            }
            Edit::Insert(i, b) => {
                let at = (i % len).min(bytes.len());
                bytes.splice(at..at, b.iter().copied());
            }
            Edit::Truncate(i) => bytes.truncate(i % len),
            Edit::Duplicate(a, n, b) => {
                let start = (a % len).min(bytes.len());
                let end = (start + n).min(bytes.len());
                let piece = bytes[start..end].to_vec();
                let at = (b % len).min(bytes.len());
                bytes.splice(at..at, piece);
            }
        }
    }
}

/// Numbers a parser must survive.
fn extreme_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("5e-324".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("18446744073709551615".to_string()),
        Just("\"text\"".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
    ]
}

/// The paper's machine with the value of one `key = value` line replaced.
fn config_with_number(line: usize, value: &str) -> String {
    let lines: Vec<&str> = PAPER_TOML.lines().collect();
    let assignments: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && !l.starts_with('[') && l.contains('=')
        })
        .collect();
    let target = assignments[line % assignments.len()];
    let mut out = String::with_capacity(PAPER_TOML.len() + 32);
    for (i, l) in lines.iter().enumerate() {
        if i == target {
            let key = l.split('=').next().unwrap_or_default();
            out.push_str(&format!("{key}= {value}"));
        } else {
            out.push_str(l);
        }
        out.push('\n');
    }
    out
}

/// A configuration input is accepted, or rejected with a message that names the source.
fn check_config(text: &str) -> Result<(), TestCaseError> {
    match MachineConfig::from_toml_str(text, Source::BuiltIn) {
        Ok(c) => {
            // What validation accepted is usable: it validates again and serializes.
            prop_assert!(c.validate().is_ok());
            prop_assert!(toml::to_string(&c).is_ok());
        }
        Err(e) => {
            let message = e.to_string();
            prop_assert!(message.starts_with("<built-in"), "{message}");
            prop_assert!(
                message.len() > "<built-in configs/paper.toml>: ".len(),
                "{message}"
            );
        }
    }
    Ok(())
}

/// The configuration loader on random text, mutated valid files and extreme numbers in every
/// key of the paper's machine.
#[test]
fn fuzz_config_loader() {
    fuzz("config/random-text", ".{0,400}", |text| check_config(&text));
    fuzz(
        "config/mutated-paper-bytes",
        proptest::collection::vec(edit(), 1..6),
        |edits| {
            let mut bytes = PAPER_TOML.as_bytes().to_vec();
            apply(&mut bytes, &edits);
            check_config(&String::from_utf8_lossy(&bytes))
        },
    );
    fuzz(
        "config/extreme-numbers",
        (any::<usize>(), extreme_number()),
        |(line, value)| check_config(&config_with_number(line, &value)),
    );
    fuzz(
        "config/extra-sections",
        (
            "(rt|rt\\.budget|test_hooks|test_hooks\\.non_finite|test_hooks\\.slow_step|test_hooks\\.clock_jump|test_hooks\\.penetration_push|amb|sfd)",
            "[a-z_]{1,24}",
            extreme_number(),
        ),
        |(section, key, value)| {
            check_config(&format!("{PAPER_TOML}\n[{section}]\n{key} = {value}\n"))
        },
    );
}

/// Issue 22: the DBC loader and the scenario loader on random text and on mutated copies of
/// the embedded DBC and the built-in scenario: each loads or fails with a message, never a
/// panic. A DBC the loader accepts decodes its own frames.
#[test]
fn fuzz_dbc_and_scenario_loaders() {
    let check_dbc = |text: &str| -> Result<(), TestCaseError> {
        // Any DBC's layouts: loaded or refused with a message; a loaded one codes its frames.
        match touchdown::can::layout::Database::parse(text) {
            Ok(db) => {
                for m in &db.messages {
                    let mut values = vec![None; m.signals.len()];
                    for fill in [0u8, 0xFF] {
                        let data = [fill; 64];
                        prop_assert!(m.decode(&data[..m.len], &mut values).is_ok());
                        let mut out = [0u8; 64];
                        prop_assert!(m.encode(&values, &mut out).is_ok());
                    }
                    prop_assert!(m.decode(&[], &mut values).is_err() || m.len == 0);
                }
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        match Protocol::from_dbc(text) {
            Ok(p) => {
                for m in p.messages() {
                    let f = Frame::standard(m.id, &[0u8; 8][..usize::from(m.dlc)]);
                    let _ = p.decode(&f);
                }
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        Ok(())
    };
    fuzz("dbc/random-text", ".{0,400}", |text| check_dbc(&text));
    fuzz(
        "dbc/mutated-vendor-style",
        proptest::collection::vec(edit(), 1..6),
        |edits| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/vendor-style.dbc");
            let mut bytes = std::fs::read(path).expect("the vendor DBC");
            apply(&mut bytes, &edits);
            check_dbc(&String::from_utf8_lossy(&bytes))
        },
    );
    fuzz(
        "dbc/mutated",
        proptest::collection::vec(edit(), 1..6),
        |edits| {
            let mut bytes = touchdown::can::EMBEDDED_DBC.as_bytes().to_vec();
            apply(&mut bytes, &edits);
            check_dbc(&String::from_utf8_lossy(&bytes))
        },
    );
    // Signal maps: random text and mutated copies of the vendor map, each read and checked
    // against the vendor DBC, or refused with a message naming the file; never a panic.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let vendor = touchdown::can::layout::Database::parse(
        &std::fs::read_to_string(root.join("tests/data/vendor-style.dbc")).expect("the DBC"),
    )
    .expect("the vendor DBC loads");
    let vendor_text =
        std::fs::read_to_string(root.join("tests/data/vendor-style.dbc")).expect("the DBC");
    let check_map = |text: &str| -> Result<(), TestCaseError> {
        match touchdown::can::map::SignalMap::from_toml(text, "fuzz.toml") {
            Ok(map) => {
                for f in map.check(&vendor) {
                    prop_assert!(!f.message.is_empty());
                }
                // A map that fits makes a wire that codes every message; one that does not is
                // refused with what is wrong.
                match touchdown::can::wire::Wire::new(&vendor_text, &map) {
                    Ok(wire) => {
                        let values = [Some(0.5); touchdown::can::wire::SLOTS];
                        for i in 0..wire.messages().len() {
                            let _ = wire.encode(i, &values, 3);
                        }
                    }
                    Err(e) => prop_assert!(!e.to_string().is_empty()),
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzz.toml"), "{e}"),
        }
        Ok(())
    };
    fuzz("map/random-text", ".{0,300}", |text| check_map(&text));
    let vendor_map =
        std::fs::read(root.join("tests/data/vendor-style.map.toml")).expect("the vendor map");
    fuzz(
        "map/mutated-vendor-map",
        proptest::collection::vec(edit(), 1..6),
        |edits| {
            let mut bytes = vendor_map.clone();
            apply(&mut bytes, &edits);
            check_map(&String::from_utf8_lossy(&bytes))
        },
    );
    let check_scenario = |text: &str| -> Result<(), TestCaseError> {
        if let Err(e) = Scenario::from_toml_str(text, Source::BuiltIn) {
            let message = e.to_string();
            prop_assert!(message.starts_with("<built-in"), "{message}");
        }
        Ok(())
    };
    fuzz("scenario/random-text", ".{0,300}", |text| {
        check_scenario(&text)
    });
    fuzz(
        "scenario/mutated",
        proptest::collection::vec(edit(), 1..6),
        |edits| {
            let mut bytes = touchdown::scenario::POWER_LOSS_TOML.as_bytes().to_vec();
            apply(&mut bytes, &edits);
            check_scenario(&String::from_utf8_lossy(&bytes))
        },
    );
}

/// Frames of the ids (with their extended flag) and lengths given, remote or not, FD or not, of
/// any payload.
fn frames(
    ids: impl Strategy<Value = (u32, bool)>,
    lens: impl Strategy<Value = u8>,
) -> impl Strategy<Value = Frame> {
    (ids, any::<bool>(), any::<bool>(), lens, any::<[u8; 32]>()).prop_map(
        |((id, extended), remote, fd, len, half)| {
            let mut data = [0u8; 64];
            data[..32].copy_from_slice(&half);
            data[32..].copy_from_slice(&half);
            Frame {
                id,
                extended,
                remote,
                fd,
                len,
                data,
            }
        },
    )
}

/// The CAN decoder on any frame: ids weighted to the protocol's, every length up to 15,
/// remote and extended flags, any payload. A decoded frame encodes and decodes to the same
/// message.
#[test]
fn fuzz_can_decoder() {
    let protocol = Protocol::embedded().expect("the embedded DBC");
    let ids: Vec<u32> = touchdown::can::MessageKind::ALL
        .iter()
        .map(|k| u32::from(protocol.message(*k).id))
        .collect();
    let id = prop_oneof![
        3 => proptest::sample::select(ids),
        1 => 0u32..0x800,
        1 => any::<u32>(),
    ];
    let frame = frames((id, any::<bool>()), 0u8..72);
    fuzz("can/decode", frame, |frame| {
        match protocol.decode(&frame) {
            Ok(d) => {
                let again = protocol
                    .decode(&d.message.encode(d.counter, &protocol).frame)
                    .map_err(|e| TestCaseError::fail(format!("re-encoded {frame:?}: {e}")))?;
                prop_assert_eq!(again.message.kind(), d.message.kind());
                prop_assert_eq!(again.counter, d.counter);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        Ok(())
    });
}

/// The wire of the second protocol (configs/protocols/amb-vendor) on any frame on its ids, of
/// either format and any length: refused with a message naming the frame, or decoded to values
/// that encode and decode again to the same.
#[test]
fn fuzz_wire_decoder() {
    use touchdown::can::map::{Direction, SignalMap};
    use touchdown::can::wire::{SLOTS, Wire};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/protocols");
    let read = |f: &str| std::fs::read_to_string(root.join(f)).expect(f);
    let map = SignalMap::from_toml(&read("amb-vendor.map.toml"), "map").expect("map");
    let wire = Wire::new(&read("amb-vendor.dbc"), &map).expect("wire");
    let ids: Vec<(u32, bool)> = wire
        .messages()
        .iter()
        .map(|m| (m.layout.id, m.layout.extended))
        .collect();
    let frame = frames(
        proptest::sample::select(ids),
        prop_oneof![3 => Just(8u8), 1 => Just(64u8), 1 => 0u8..72],
    );
    fuzz("wire/decode-vendor", frame, |frame| {
        for own in [Direction::Send, Direction::Receive] {
            let mut values = [None; SLOTS];
            match wire.decode(&frame, own, &mut values) {
                Ok(r) => {
                    let again = wire.encode(r.message, &values, r.counter.unwrap_or(0));
                    let mut back = [None; SLOTS];
                    wire.decode(&again, own, &mut back)
                        .map_err(|e| TestCaseError::fail(format!("re-encoded {frame:?}: {e}")))?;
                    for s in wire.messages()[r.message].slots() {
                        let (a, b) = (values[s].unwrap_or(0.0), back[s].unwrap_or(0.0));
                        prop_assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{s}: {a} {b}");
                    }
                }
                Err(e) => prop_assert!(e.to_string().contains("CAN frame"), "{e}"),
            }
        }
        Ok(())
    });
}

/// Lines of a valid `candump -L` log (data, empty, remote, extended, error frame, rx label).
const CANDUMP: &str = "\
(1700000000.000100) vcan0 100#0102030405060708
(1700000000.000200) vcan0-rx 301#0A0B
(1700000000.000300) vcan0 7FF#
(1700000000.000400) vcan0 123#R
(1700000000.000500) vcan0 123#R8
(1700000000.000600) vcan0 1ABCDEF0#DEADBEEF
(1700000000.000700) vcan0 20000080#0000000000000000
";

/// The candump parser on random lines and on mutated lines of a valid log, line by line and
/// as a whole file through the importer.
#[test]
fn fuzz_candump_parser() {
    let protocol = Protocol::embedded().expect("the embedded DBC");
    for line in CANDUMP.lines() {
        assert!(
            matches!(
                parse_line(line),
                Ok(Line::Frame(_) | Line::ErrorFrame { .. })
            ),
            "seed line {line:?}: {:?}",
            parse_line(line)
        );
    }
    let check = |text: &str| -> Result<(), TestCaseError> {
        for line in text.lines() {
            if let Err(e) = parse_line(line) {
                prop_assert!(!e.to_string().is_empty());
            }
        }
        if let Err(e) = import(text, Path::new("fuzz.log"), None, &protocol) {
            let message = e.to_string();
            prop_assert!(message.contains("fuzz.log"), "{message}");
        }
        Ok(())
    };
    fuzz(
        "candump/random-line",
        "\\(?[0-9.]{0,20}\\)? ?[a-z0-9-]{0,8} ?[0-9A-Fa-fR#.]{0,40}",
        |line| check(&line),
    );
    fuzz("candump/random-text", ".{0,200}", |text| check(&text));
    fuzz(
        "candump/mutated-log",
        proptest::collection::vec(edit(), 1..8),
        |edits| {
            let mut bytes = CANDUMP.as_bytes().to_vec();
            apply(&mut bytes, &edits);
            check(&String::from_utf8_lossy(&bytes))
        },
    );
}

/// A small real run log: 50 ms in real time with the reference controller on the loopback
/// bus and the power lost at 20 ms, so that it has state, events, commands and CAN frames.
fn small_run_log(path: &Path) {
    let mut config = MachineConfig::paper().expect("paper machine");
    // Not mlockall: it would stay on for the whole test process and fault in every buffer.
    config.rt.lock_memory = false;
    config.rt.fifo_priority = None;
    let mut scenario = Scenario::load_or_default(None).expect("scenario");
    scenario.duration_s = 0.05;
    for e in &mut scenario.events {
        e.at_s = 0.02;
    }
    let options =
        common::loopback_run_options(&config, &scenario, path, Fault::None, "tests/io/fuzz.rs");
    run(&config, &scenario, &options).expect("the seed run");
}

/// The run-log readers on mutated and truncated bytes of a real log: the raw reader, the
/// metadata and configuration reader, the CAN frame reader and the send schedule, `log check`,
/// on one case in 10 `log recover`, and on one case in 100 the whole verify path
/// (configuration, model, replayed steps). Each reads the log or fails with a message naming
/// the file, and no single allocation exceeds 16 MiB plus four times the file (a length read
/// from the file is bounded before anything is allocated).
#[test]
fn fuzz_run_log_reader() {
    let dir = tempfile::tempdir().expect("temp dir");
    let seed = dir.path().join("seed.mcap");
    small_run_log(&seed);
    let original = std::fs::read(&seed).expect("seed log");
    let seed_report = verify(&seed).expect("the seed log verifies");
    assert!(seed_report.divergence.is_none(), "{seed_report:?}");
    assert!(!read_can_records(&seed).expect("seed frames").is_empty());
    let verified = AtomicU64::new(0);
    let case = AtomicU64::new(0);
    let path = dir.path().join("mutated.mcap");
    let fixed = dir.path().join("recovered.mcap");
    let name = path.display().to_string();
    fuzz(
        "run-log/mutated",
        proptest::collection::vec(edit(), 1..5),
        |edits| {
            let mut bytes = original.clone();
            apply(&mut bytes, &edits);
            common::take_largest_allocation();
            std::fs::write(&path, &bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let named = |r: Result<(), String>| -> Result<(), TestCaseError> {
                if let Err(m) = r {
                    prop_assert!(m.contains(&name), "{m}");
                }
                Ok(())
            };
            named(
                read_raw_topics(&path, &[TOPIC_ROTOR, TOPIC_EVENTS])
                    .map(drop)
                    .map_err(|e| e.to_string()),
            )?;
            named(
                metadata(&path, "touchdown.run")
                    .map(drop)
                    .map_err(|e| e.to_string()),
            )?;
            named(run_config(&path).map(drop).map_err(|e| e.to_string()))?;
            named(read_can_records(&path).map(drop).map_err(|e| e.to_string()))?;
            named(
                Schedule::from_log(&path)
                    .map(drop)
                    .map_err(|e| e.to_string()),
            )?;
            named(check(&path).map(drop).map_err(|e| e.to_string()))?;
            let n = case.load(Ordering::Relaxed);
            if n.is_multiple_of(10) {
                match recover(&path, &fixed) {
                    // What recover writes is complete and holds what it says.
                    Ok(r) => {
                        let c = check(&fixed).map_err(|e| TestCaseError::fail(e.to_string()))?;
                        prop_assert!(c.complete, "{c:?}");
                        prop_assert_eq!(c.messages, r.messages);
                    }
                    Err(e) => prop_assert!(e.to_string().contains(&name), "{e}"),
                }
            }
            if case.fetch_add(1, Ordering::Relaxed).is_multiple_of(100) {
                verified.fetch_add(1, Ordering::Relaxed);
                named(verify(&path).map(drop).map_err(|e| e.to_string()))?;
            }
            let largest = common::take_largest_allocation();
            prop_assert!(
                largest <= (16 << 20) + 4 * bytes.len(),
                "an allocation of {largest} bytes for a {}-byte file",
                bytes.len()
            );
            Ok(())
        },
    );
    println!(
        "fuzz run-log/verify: {} mutated logs through the whole verify path",
        verified.load(Ordering::Relaxed)
    );
}

/// The byte offset of the first chunk record's `uncompressed_size` in an MCAP file (after the
/// magic, records are opcode, u64 length, body; a chunk's body starts with its start and end
/// times).
fn first_chunk_uncompressed_size_offset(bytes: &[u8]) -> usize {
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8 bytes"));
        if bytes[at] == 0x06 {
            return at + 9 + 16;
        }
        at += 9 + usize::try_from(len).expect("record length");
    }
    panic!("no chunk in the log");
}

/// Regression (found by `fuzz_run_log_reader`): a chunk whose `uncompressed_size` was corrupted
/// to 7,956,010,210,264,362,553 bytes made the mcap crate allocate that much and abort the
/// process. The readers now refuse the chunk with a message naming the file and the chunk.
#[test]
fn regression_corrupt_chunk_size_is_an_error_not_an_abort() {
    let dir = tempfile::tempdir().expect("temp dir");
    let seed = dir.path().join("seed.mcap");
    small_run_log(&seed);
    let mut bytes = std::fs::read(&seed).expect("seed log");
    let at = first_chunk_uncompressed_size_offset(&bytes);
    bytes[at..at + 8].copy_from_slice(&7_956_010_210_264_362_553u64.to_le_bytes());
    let path = dir.path().join("corrupt.mcap");
    std::fs::write(&path, &bytes).expect("write");
    let name = path.display().to_string();
    for e in [
        read_raw_topics(&path, &[TOPIC_ROTOR])
            .map(drop)
            .expect_err("raw topics"),
        read_can_records(&path).map(drop).expect_err("CAN records"),
    ] {
        let m = e.to_string();
        assert!(
            m.contains(&name) && m.contains("chunk 0") && m.contains("7956010210264362553"),
            "{m}"
        );
    }
    let e = verify(&path).expect_err("verify").to_string();
    assert!(e.contains("chunk 0"), "{e}");
}
