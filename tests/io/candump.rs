//! `touchdown export --candump` and `touchdown import` on a real run log: export, import and
//! export again gives the same bytes, the imported frames are the logged ones (id, flags,
//! length, data, order, direction, microsecond wall times), the independent python-can reader
//! reads the export as the same frames; bad candump lines fail with the file and line.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use touchdown::can::Frame;
use touchdown::can::record::{CanDirection, CanRecord};
use touchdown::log::can_frames::{can_bus, read_can_records};

const BIN: &str = env!("CARGO_BIN_EXE_touchdown");

fn touchdown(args: &[&str]) -> common::Output {
    common::run(args)
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A real-time run of 0.5 s with the in-process reference controller on the loopback bus; its
/// scenario's verdict is not what is tested here.
fn real_run(dir: &Path) -> PathBuf {
    let out = dir.join("run.mcap");
    let o = Command::new(BIN)
        .args(["emulate", "--duration-s", "0.5", "--no-publish", "--out"])
        .arg(&out)
        .output()
        .expect("run emulate");
    // INCONCLUSIVE (3) when the VM stalled the emulator around the power loss (2.54 ms late
    // once in CI): the log, which is what is exported, is whole either way.
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "emulate failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// A frame as compared: direction, id, flags, length, data, wall time in microseconds.
type Key = (CanDirection, u32, bool, bool, u8, Vec<u8>, u64);

fn key(r: &CanRecord) -> Key {
    let f = &r.frame;
    (
        r.direction,
        f.id,
        f.extended,
        f.remote,
        f.len,
        if f.remote {
            vec![]
        } else {
            f.payload().to_vec()
        },
        r.wall_time_ns / 1000,
    )
}

/// The log's frames in wall-time order (a stable sort: equal times in file order).
fn logged_in_wall_order(path: &Path) -> Vec<CanRecord> {
    let mut records = read_can_records(path).expect("read the log's frames");
    records.sort_by_key(|r| r.wall_time_ns);
    records
}

#[test]
fn export_import_export_is_lossless_on_a_real_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = real_run(dir.path());
    let original = logged_in_wall_order(&run);
    let tx = original
        .iter()
        .filter(|r| r.direction == CanDirection::Tx)
        .count();
    let rx = original.len() - tx;
    // 0.5 s of feedback and the controller's commands and heartbeats.
    assert!(tx > 1000 && rx > 10, "{tx} tx, {rx} rx");
    assert_eq!(
        can_bus(&run).expect("metadata").as_deref(),
        Some("loopback")
    );

    let first = dir.path().join("first.log");
    let o = touchdown(&["export", path_str(&run), "--candump", path_str(&first)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains(&format!(
            "exported {} frames of {}",
            original.len(),
            path_str(&run)
        )) && o.stdout.contains(&format!(
            "{tx} sent by the emulator as vcan0, {rx} received as vcan0-rx"
        )),
        "{}",
        o.stdout
    );
    let text = std::fs::read_to_string(&first).expect("export");
    assert_eq!(text.lines().count(), original.len());
    // Every line as can-utils writes it, the emulator's under vcan0, the received under vcan0-rx.
    for (line, r) in text.lines().zip(&original) {
        let label = match r.direction {
            CanDirection::Tx => "vcan0",
            CanDirection::Rx => "vcan0-rx",
        };
        let us = r.wall_time_ns / 1000;
        let data: String = r
            .frame
            .payload()
            .iter()
            .map(|b| format!("{b:02X}"))
            .collect();
        let expected = format!(
            "({:010}.{:06}) {label} {:03X}#{data}",
            us / 1_000_000,
            us % 1_000_000,
            r.frame.id
        );
        assert_eq!(line, expected);
    }

    let imported = dir.path().join("imported.mcap");
    let o = touchdown(&["import", path_str(&first), "--out", path_str(&imported)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains(&format!(
            "imported {} frames of {}",
            original.len(),
            path_str(&first)
        )) && o
            .stdout
            .contains(&format!("{tx} sent by the emulator, {rx} received")),
        "{}",
        o.stdout
    );
    let back = read_can_records(&imported).expect("read the imported log");
    assert_eq!(
        back.iter().map(key).collect::<Vec<_>>(),
        original.iter().map(key).collect::<Vec<_>>()
    );
    // Simulated time: wall time since the first frame.
    let t0 = back[0].wall_time_ns;
    for r in &back {
        assert_eq!(r.sim_time_s, (r.wall_time_ns - t0) as f64 / 1e9);
    }
    assert_eq!(
        can_bus(&imported).expect("metadata").as_deref(),
        Some("vcan0")
    );
    let counts = common::check_mcap(&imported);
    assert_eq!(counts["counts"]["/can/tx"], tx as u64);
    assert_eq!(counts["counts"]["/can/rx"], rx as u64);

    let second = dir.path().join("second.log");
    let o = touchdown(&[
        "export",
        path_str(&imported),
        "--candump",
        path_str(&second),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        std::fs::read(&second).expect("second export"),
        text.as_bytes(),
        "export -> import -> export changed the file"
    );
    eprintln!(
        "round trip: {} frames ({tx} tx, {rx} rx) exported, imported and exported again byte for byte",
        original.len()
    );

    // python-can reads the export as the same frames, channels as the labels.
    let oracle = python_can_frames(&first);
    assert_eq!(oracle.len(), original.len());
    for (m, r) in oracle.iter().zip(&original) {
        let label = match r.direction {
            CanDirection::Tx => "vcan0",
            CanDirection::Rx => "vcan0-rx",
        };
        let data: String = r
            .frame
            .payload()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(m["channel"], label);
        assert_eq!(m["id"], u64::from(r.frame.id));
        assert_eq!(m["extended"], r.frame.extended);
        assert_eq!(m["remote"], r.frame.remote);
        assert_eq!(m["dlc"], u64::from(r.frame.len));
        assert_eq!(m["data"], data.as_str());
        assert_eq!(m["time_us"], r.wall_time_ns / 1000);
    }

    // --tx-only: the emulator's frames alone, all under vcan0; imported back, all tx (by id).
    let tx_only = dir.path().join("tx.log");
    let o = touchdown(&[
        "export",
        path_str(&run),
        "--candump",
        path_str(&tx_only),
        "--tx-only",
        "--iface",
        "can3",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let tx_text = std::fs::read_to_string(&tx_only).expect("tx-only export");
    assert_eq!(tx_text.lines().count(), tx);
    assert!(tx_text.lines().all(|l| l.split(' ').nth(1) == Some("can3")));
    let tx_imported = dir.path().join("tx.mcap");
    let o = touchdown(&[
        "import",
        path_str(&tx_only),
        "--out",
        path_str(&tx_imported),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains(&format!("{tx} by message id")),
        "{}",
        o.stdout
    );
    let tx_back = read_can_records(&tx_imported).expect("read");
    let tx_original: Vec<Key> = original
        .iter()
        .filter(|r| r.direction == CanDirection::Tx)
        .map(key)
        .collect();
    assert_eq!(tx_back.iter().map(key).collect::<Vec<_>>(), tx_original);
    assert_eq!(
        can_bus(&tx_imported).expect("metadata").as_deref(),
        Some("can3")
    );
}

fn python_can_frames(path: &Path) -> Vec<Value> {
    let out = Command::new(common::oracle_python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/candump_oracle.py"))
        .arg(path)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "python-can could not read {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("candump_oracle prints JSON");
    v["frames"].as_array().expect("frames").clone()
}

#[test]
fn a_foreign_candump_log_goes_by_message_id() {
    // As `candump -L -x any` prints it: padded interface names, R/T flags, a drop note,
    // an error frame, a remote frame, an extended id.
    let file = common::write_temp(
        "bus.log",
        "DROPCOUNT: dropped 1 CAN frame on 'can0' socket (total drops 1)\n\
         (1700000000.000000)  can0 100#0102030405060708 T\n\
         (1700000000.000250)  can0 200#0000000000000000 R\n\
         \n\
         (1700000000.000500)  can0 20000080#0000000000000000 R\n\
         (1700000000.000750)  can0 1F0#R8 R\n\
         (1700000000.001000)  can0 1ABCDE01#C0FFEE R\n",
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("bus.mcap");
    let o = touchdown(&["import", file.path_str(), "--out", path_str(&out)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("1 CAN error frames skipped"),
        "{}",
        o.stdout
    );
    let back = read_can_records(&out).expect("read");
    let got: Vec<(CanDirection, u32, bool, bool, u8, u64)> = back
        .iter()
        .map(|r| {
            (
                r.direction,
                r.frame.id,
                r.frame.extended,
                r.frame.remote,
                r.frame.len,
                r.wall_time_ns,
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            // EMU_POS_A: the emulator's.
            (
                CanDirection::Tx,
                0x100,
                false,
                false,
                8,
                1_700_000_000_000_000_000
            ),
            // CTRL_CMD: the controller's.
            (
                CanDirection::Rx,
                0x200,
                false,
                false,
                8,
                1_700_000_000_000_250_000
            ),
            // A remote frame with EMU_HEARTBEAT's id counts as the emulator's too.
            (
                CanDirection::Tx,
                0x1F0,
                false,
                true,
                8,
                1_700_000_000_000_750_000
            ),
            (
                CanDirection::Rx,
                0x1ABC_DE01,
                true,
                false,
                3,
                1_700_000_000_001_000_000
            ),
        ]
    );
    assert_eq!(back[3].frame.payload(), &[0xC0, 0xFF, 0xEE]);
    assert_eq!(
        back[0].frame,
        Frame::standard(0x100, &[1, 2, 3, 4, 5, 6, 7, 8])
    );
    assert_eq!(back[3].sim_time_s, 1e-3);
    assert_eq!(can_bus(&out).expect("metadata").as_deref(), Some("can0"));

    // Exported again, in can-utils' own form: remote length digit, 8-digit extended id.
    let again = dir.path().join("again.log");
    let o = touchdown(&["export", path_str(&out), "--candump", path_str(&again)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        std::fs::read_to_string(&again).expect("export"),
        "(1700000000.000000) can0 100#0102030405060708\n\
         (1700000000.000250) can0-rx 200#0000000000000000\n\
         (1700000000.000750) can0 1F0#R8\n\
         (1700000000.001000) can0-rx 1ABCDE01#C0FFEE\n"
    );
}

#[test]
fn bad_lines_fail_with_file_line_and_reason() {
    let cases = [
        (
            "(1700000000.000000) vcan0 100#00\n(1700000000.5) vcan0 100#00\n",
            2,
            "timestamp \"(1700000000.5)\"",
        ),
        (
            "\n\n(1.000000) vcan0 100#0\n",
            3,
            "odd number of hex digits (1)",
        ),
        ("(1.000000) vcan0\n", 1, "no frame after the timestamp"),
        (
            "(1.000000) vcan0 1000#00\n",
            1,
            "3 hex digits for a standard id or 8",
        ),
        (
            "(1.000000) vcan0 123##\n",
            1,
            "a CAN FD frame needs a hex flags digit",
        ),
        (
            "(1.000000) vcan0 123##00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\n",
            1,
            "an FD frame has at most 64",
        ),
        ("(1.000000) vcan0 123#001122334455667788\n", 1, "9 bytes"),
        ("(1.000000) vcan0 123#R9\n", 1, "a remote frame's length"),
        (
            "(1.000000) vcan0 900#00\n",
            1,
            "id 0x900 has more than 11 bits",
        ),
        ("(1.000000) vcan0 100#00 extra\n", 1, "unexpected \"extra\""),
    ];
    let dir = tempfile::tempdir().expect("tempdir");
    for (text, line, reason) in cases {
        let file = common::write_temp("bad.log", text);
        let out = dir.path().join("bad.mcap");
        let o = touchdown(&["import", file.path_str(), "--out", path_str(&out)]);
        assert_eq!(o.code, 2, "{text:?}: {}", o.stderr);
        let prefix = format!("touchdown: error: {}:{line}: ", file.path_str());
        assert!(
            o.stderr.starts_with(&prefix) && o.stderr.contains(reason),
            "{text:?}: {}",
            o.stderr
        );
        assert!(!out.exists(), "{text:?}: an MCAP was written");
    }
    // A file that is not there, and an export name that cannot label lines.
    let o = touchdown(&["import", "/nonexistent/x.log", "--out", "/tmp/x.mcap"]);
    assert_eq!(o.code, 2, "a missing input is bad input (issue 22, 8)");
    assert!(
        o.stderr.contains("cannot read /nonexistent/x.log"),
        "{}",
        o.stderr
    );
    let o = touchdown(&[
        "export",
        "/nonexistent/x.mcap",
        "--candump",
        "/tmp/x.log",
        "--iface",
        "vcan0-rx",
    ]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr
            .contains("interface \"vcan0-rx\": ends with \"-rx\""),
        "{}",
        o.stderr
    );
}
