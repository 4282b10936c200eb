//! `touchdown can check`: a signal map held to a controller's DBC before any run. The vendor
//! protocol's map passes, touchdown's own protocol passes as its built-in map, and each broken map
//! of tests/data/maps is refused with exit 2 and the finding its first `# expect:` line names
//! (key | signal or - | text), so a new case is a new file.

use std::path::Path;

use serde_json::Value;

use crate::common::run;

const VENDOR_DBC: &str = "tests/data/vendor-style.dbc";

#[test]
fn the_vendor_protocols_map_and_touchdowns_own_pass() {
    let r = run(&[
        "can",
        "check",
        "--dbc",
        VENDOR_DBC,
        "--map",
        "tests/data/vendor-style.map.toml",
        "--json",
    ]);
    assert_eq!(r.code, 0, "{}{}", r.stdout, r.stderr);
    let v: Value = serde_json::from_str(r.stdout.trim()).expect("JSON");
    assert_eq!(v["errors"], 0);
    assert_eq!(v["findings"], Value::Array(Vec::new()), "{v}");
    assert_eq!(v["quantities_bound"], 20);
    let own = run(&["can", "check", "--dbc", "configs/touchdown.dbc"]);
    assert_eq!(own.code, 0, "{}{}", own.stdout, own.stderr);
    assert!(
        own.stdout.contains("29 quantities bound: ok"),
        "{}",
        own.stdout
    );
}

#[test]
fn each_broken_map_is_refused_naming_its_key_and_signal() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/maps");
    let mut cases = 0;
    for entry in std::fs::read_dir(&dir).expect("tests/data/maps") {
        let path = entry.expect("entry").path();
        let text = std::fs::read_to_string(&path).expect("map");
        let expect = text
            .lines()
            .find_map(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} has no # expect: line", path.display()));
        let [key, signal, says]: [&str; 3] = expect
            .split(" | ")
            .collect::<Vec<_>>()
            .try_into()
            .unwrap_or_else(|_| panic!("{}: key | signal | text", path.display()));
        let r = run(&[
            "can",
            "check",
            "--dbc",
            VENDOR_DBC,
            "--map",
            path.to_str().expect("utf-8"),
            "--json",
        ]);
        assert_eq!(r.code, 2, "{}: {}{}", path.display(), r.stdout, r.stderr);
        let v: Value = serde_json::from_str(r.stdout.trim()).expect("JSON");
        let findings = v["findings"].as_array().expect("findings");
        let signal = (signal != "-").then_some(signal);
        assert!(
            findings.iter().any(|f| f["key"] == key
                && f["signal"].as_str() == signal
                && f["severity"] == "error"
                && f["message"].as_str().is_some_and(|m| m.contains(says))),
            "{}: no error {key} ({signal:?}) saying {says:?} in {findings:#?}",
            path.display()
        );
        assert!(r.stderr.contains("error(s)"), "{}", r.stderr);
        cases += 1;
    }
    assert!(cases >= 15, "{cases} broken maps");
}

#[test]
fn a_dbc_with_an_id_used_twice_or_a_map_that_is_not_toml_is_refused() {
    let dbc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(VENDOR_DBC))
        .expect("DBC");
    let twice = crate::common::write_temp(
        "twice.dbc",
        &dbc.replace("BO_ 288 CTRL_REQUEST: 8", "BO_ 801 CTRL_REQUEST: 8"),
    );
    let r = run(&["can", "check", "--dbc", twice.path_str()]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("CTRL_REQUEST") && r.stderr.contains("MACHINE_STATUS's as well"),
        "{}",
        r.stderr
    );
    let garbage = crate::common::write_temp("map.toml", "[send\nspeed = 3");
    let r = run(&[
        "can",
        "check",
        "--dbc",
        VENDOR_DBC,
        "--map",
        garbage.path_str(),
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("map.toml"), "{}", r.stderr);
    let typo = crate::common::write_temp("map.toml", "[sned]\nspeed = \"A.B\"\n");
    let r = run(&[
        "can",
        "check",
        "--dbc",
        VENDOR_DBC,
        "--map",
        typo.path_str(),
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("sned"), "{}", r.stderr);
}
