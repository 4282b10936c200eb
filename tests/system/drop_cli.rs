//! `touchdown drop` and `touchdown plot` as a user runs them, and their MCAP logs read back by
//! the independent Python `mcap` package.

use crate::common;

use common::{check_mcap, run};

#[test]
fn drop_json_log_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("soft.mcap");
    let out = run(&[
        "drop",
        "--support",
        "soft",
        "--duration-s",
        "0.01",
        "--out",
        log.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    for key in [
        "max_penetration_um",
        "max_contact_force_n",
        "backward_whirl",
        "whirl_ratio",
        "sim_time_s",
        "wall_time_s",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}: {v}");
    }
    assert!((v["sim_time_s"].as_f64().unwrap() - 0.01).abs() < 1e-9);
    assert_eq!(v["balls"], "dynamic");
    // Near a free fall through the 0.3 mm gap, t = sqrt(2c/g) = 7.8 ms: the rotor's centre of
    // mass falls freely (tests/physics/drop.rs), the journals lag it a little as the released rotor
    // unbends from its levitated shape.
    let t_contact = v["first_contact_s"][0].as_f64().unwrap();
    let free_fall = (2.0 * 0.3e-3 / 9.80665f64).sqrt();
    assert!(
        t_contact > free_fall && t_contact < 1.1 * free_fall,
        "first contact {t_contact} s vs free fall {free_fall} s"
    );

    // 0.01 s at 20 us: 501 samples on each state channel, all JSON, schemas and metadata there.
    let check = check_mcap(&log);
    assert_eq!(check["counts"]["/rotor/state"], 501, "{check}");
    assert_eq!(check["counts"]["/ab/contact"], 501, "{check}");
    assert_eq!(check["bad_json"], 0);
    assert_eq!(check["encodings"]["/rotor/state"][1], "jsonschema");
    assert!(
        check["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m == "touchdown.run")
    );
    assert!(
        check["attachments"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m == "config.toml")
    );
    assert!(
        check["counts"]["/events"].as_u64().unwrap() >= 2,
        "first contact at both bearings: {check}"
    );

    let plots = dir.path().join("plots");
    let out = run(&[
        "plot",
        log.to_str().unwrap(),
        "--out",
        plots.to_str().unwrap(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    for name in [
        "soft-orbit-A.png",
        "soft-orbit-B.png",
        "soft-contact-force.png",
        "soft-speeds.png",
    ] {
        let bytes = std::fs::read(plots.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&bytes[..4], b"\x89PNG");
    }
}

#[test]
fn drop_rejects_bad_options_and_files() {
    let out = run(&["drop", "--duration-s", "-1"]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("--duration-s"), "{}", out.stderr);
    let out = run(&["drop", "--time-step-s", "0.01"]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("--time-step-s"), "{}", out.stderr);
    let out = run(&["drop", "--model", "reduced", "--balls", "dynamic"]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("--balls"), "{}", out.stderr);
    let dir = tempfile::tempdir().unwrap();
    let not_mcap = dir.path().join("x.mcap");
    std::fs::write(&not_mcap, b"not an mcap file").unwrap();
    let out = run(&[
        "plot",
        not_mcap.to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    // A file that is not MCAP is bad input (issue 22, 8).
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("x.mcap"), "{}", out.stderr);
}

/// `touchdown study` runs its cases' drops at rotor angles over a turn in parallel and reports
/// a row per case, each figure the median of the case's drops (issue 20: one drop cannot show a
/// case's whirl), with the paper's comparison plots; short drops keep it quick.
#[test]
fn clearance_study_table_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let res = run(&[
        "study",
        "clearance",
        "--jobs",
        "2",
        "--duration-s",
        "0.012",
        "--angles",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    let v: serde_json::Value = serde_json::from_str(&res.stdout).unwrap();
    assert_eq!(v["angles_deg"], serde_json::json!([0.0, 180.0]));
    let cases = v["cases"].as_array().unwrap();
    let labels: Vec<&str> = cases.iter().map(|c| c["label"].as_str().unwrap()).collect();
    assert_eq!(
        labels,
        [
            "soft",
            "sfd-0.127mm",
            "sfd-0.1905mm",
            "sfd-0.254mm",
            "sfd-0.381mm"
        ]
    );
    for c in cases {
        for key in [
            "max_penetration_um",
            "max_contact_force_n",
            "backward_whirl",
            "max_ball_temp_rise_c",
            "drops_to_failure",
        ] {
            assert!(c.get(key).is_some(), "{key} missing in {c}");
        }
        assert!(c["max_ball_temp_rise_c"].as_f64().unwrap() >= 0.0);
        assert!(std::path::Path::new(c["log"].as_str().unwrap()).is_file());
        // The median of two drops is their mean, inside their range; the whirl is counted.
        let drops = c["by_angle"].as_array().unwrap();
        assert_eq!(drops.len(), 2, "{c}");
        assert_eq!(c["drops"], 2, "{c}");
        let whirling = drops.iter().filter(|d| d["backward_whirl"] == true).count();
        assert_eq!(c["backward_whirl_drops"], whirling, "{c}");
        assert_eq!(c["backward_whirl_fraction"], whirling as f64 / 2.0, "{c}");
        for key in [
            "max_contact_force_n",
            "max_penetration_um",
            "max_ball_temp_rise_c",
        ] {
            let each: Vec<f64> = drops.iter().map(|d| d[key].as_f64().unwrap()).collect();
            let median = c[key].as_f64().unwrap();
            assert!(
                (median - 0.5 * (each[0] + each[1])).abs() <= 1e-9 * median.abs(),
                "{key}: {c}"
            );
            let range = &c[&format!("{key}_range")];
            assert_eq!(range[0].as_f64().unwrap(), each[0].min(each[1]), "{key}");
            assert_eq!(range[1].as_f64().unwrap(), each[0].max(each[1]), "{key}");
        }
    }
    // A smaller clearance is a stiffer, more damped support: the first impact penetrates less.
    let pen = |i: usize| cases[i]["max_penetration_um"].as_f64().unwrap();
    assert!(
        pen(1) < pen(4),
        "0.127 mm {} um vs 0.381 mm {} um",
        pen(1),
        pen(4)
    );
    for name in [
        "clearance-max-contact-force.png",
        "clearance-drops-to-failure.png",
        "clearance-backward-whirl-fraction.png",
        "compare-orbit-A.png",
        "compare-ball-temperature-A.png",
    ] {
        assert!(out.join(name).is_file(), "{name}");
    }
}

/// `drop --model reduced --phase-deg P` is the reduced model's drop of `validate-reduced` at that
/// rotor angle (the same figures to the bit), logged on the same channels at its 10 kHz step and
/// read back by Python `mcap`; turning the rotor changes the drop.
#[test]
fn reduced_drop_at_a_rotor_angle_is_validate_reduceds_and_logs_to_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let drop = |phase: &str, name: &str| {
        let log = dir.path().join(name);
        let out = run(&[
            "drop",
            "--model",
            "reduced",
            "--support",
            "soft",
            "--duration-s",
            "0.05",
            "--phase-deg",
            phase,
            "--out",
            log.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
        (v, log)
    };
    let (at_0, _) = drop("0", "r0.mcap");
    let (at_180, log) = drop("180", "r180.mcap");
    assert_eq!(at_180["model"], "reduced");
    assert_eq!(at_180["phase_deg"], 180.0);
    assert_ne!(at_0["max_contact_force_n"], at_180["max_contact_force_n"]);

    let out = run(&[
        "validate-reduced",
        "--cases",
        "soft",
        "--phases",
        "2",
        "--duration-s",
        "0.05",
        "--json",
    ]);
    assert!(out.code == 0 || out.code == 1, "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let drops = &v["cases"][0]["drops"];
    for (i, d) in [&at_0, &at_180].into_iter().enumerate() {
        for key in ["max_contact_force_n", "max_penetration_um", "whirl_ratio"] {
            assert_eq!(drops[i]["reduced"][key], d[key], "phase {i}: {key}");
        }
    }

    // 0.05 s at 100 us: 500 samples on each state channel and on the energy channel.
    let check = check_mcap(&log);
    for topic in ["/rotor/state", "/ab/contact", "/ab/thermal", "/energy"] {
        assert_eq!(check["counts"][topic], 500, "{topic}: {check}");
    }
    assert_eq!(check["bad_json"], 0);
    assert!(check["counts"]["/events"].as_u64().unwrap() >= 2, "{check}");
}
