//! `touchdown validate-reduced` as a user runs it: the reduced real-time model against the
//! high-fidelity drop on the paper's fixed and soft supports (section 8), and its drops at
//! several rotor angles at power loss. Offline runs: they need no real time.

use crate::common;

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// The inner-race life in drops (eq. 58) of both models within the factor 1.6 that the force
/// tolerance allows (life ∝ Q^(-m/3), m = 10: 1.15^(10/3) = 1.59).
fn assert_lives_agree(case: &serde_json::Value) {
    let life = |model: &str| {
        case[model]["drops_to_failure"]
            .as_f64()
            .unwrap_or_else(|| panic!("{model}: no life in {case}"))
    };
    let (hf, reduced) = (life("high_fidelity"), life("reduced"));
    println!(
        "{}: drops to failure, high fidelity {hf:.3}, reduced {reduced:.3}",
        case["label"]
    );
    assert!(hf > 0.0 && reduced > 0.0);
    let ratio = reduced / hf;
    assert!(
        (1.0 / 1.6..=1.6).contains(&ratio),
        "life ratio {ratio}: {case}"
    );
}

/// The paper's fixed outer race (section 8): a backward whirl and a life of a few drops, which
/// the reduced model's fatigue count (quasi-static balls, substeps) must reproduce.
#[test]
fn reduced_model_agrees_with_the_high_fidelity_drop_on_the_fixed_support() {
    let out = common::run(&[
        "validate-reduced",
        "--cases",
        "fixed",
        "--phases",
        "1",
        "--json",
    ]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    let r = json(&out.stdout);
    let case = &r["cases"][0];
    assert_eq!(case["label"], "fixed");
    assert_eq!(case["high_fidelity"]["backward_whirl"], true);
    assert_eq!(case["reduced"]["backward_whirl"], true);
    assert_lives_agree(case);
}

/// `--phases K` drops each case at K rotor angles at power loss: the drops differ (the unbalance
/// is turned), each model's figures are the medians over them, and the drop count is reported.
#[test]
fn validate_reduced_drops_each_case_at_several_rotor_angles() {
    let out = common::run(&[
        "validate-reduced",
        "--cases",
        "soft",
        "--phases",
        "2",
        "--duration-s",
        "0.05",
        "--json",
    ]);
    // A 50 ms drop is judged, not required to agree: only the ensemble's bookkeeping is tested.
    assert!(
        out.code == 0 || out.code == 1,
        "{}{}",
        out.stdout,
        out.stderr
    );
    let r = json(&out.stdout);
    assert_eq!(r["phases"], 2);
    assert_eq!(r["high_fidelity_balls"], "dynamic");
    let case = &r["cases"][0];
    let drops = case["drops"].as_array().expect("drops");
    let phase: Vec<f64> = drops
        .iter()
        .map(|d| d["phase_deg"].as_f64().expect("phase"))
        .collect();
    assert_eq!(phase, [0.0, 180.0]);
    for model in ["high_fidelity", "reduced"] {
        let peaks: Vec<f64> = drops
            .iter()
            .map(|d| d[model]["max_contact_force_n"].as_f64().expect("peak"))
            .collect();
        assert_ne!(
            peaks[0], peaks[1],
            "{model}: the rotor angle changed nothing"
        );
        let median = case[model]["max_contact_force_n"].as_f64().expect("median");
        assert!(
            (median - 0.5 * (peaks[0] + peaks[1])).abs() < 1e-9 * median,
            "{model}"
        );
        let range = &case[model]["max_contact_force_n_range"];
        assert_eq!(range[0].as_f64(), Some(peaks[0].min(peaks[1])));
        assert_eq!(range[1].as_f64(), Some(peaks[0].max(peaks[1])));
    }
    let bad = common::run(&["validate-reduced", "--phases", "0"]);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(bad.stderr.contains("--phases"), "{}", bad.stderr);
}

/// Issue 21, 1: `--random N --seed S` runs N drawn cases (the draw's seeding is a unit test of
/// `sim::validation`), each dropped with what it draws: both models end a 50 ms drop near the
/// drawn drop speed, and the table says what each case set. `--reference REPORT` reuses the
/// report's high-fidelity drops where the case and angle match, and runs the others.
#[test]
fn validate_reduced_draws_seeded_random_cases_and_runs_them_as_drawn() {
    let args = [
        "validate-reduced",
        "--random",
        "2",
        "--seed",
        "11",
        "--phases",
        "1",
        "--duration-s",
        "0.05",
        "--json",
    ];
    let out = common::run(&args);
    assert!(
        out.code == 0 || out.code == 1,
        "{}{}",
        out.stdout,
        out.stderr
    );
    let r = json(&out.stdout);
    assert_eq!(
        (r["random_cases"].as_u64(), r["seed"].as_u64()),
        (Some(2), Some(11))
    );
    let cases = r["cases"].as_array().expect("cases");
    let labels: Vec<&str> = cases.iter().filter_map(|c| c["label"].as_str()).collect();
    assert_eq!(labels, ["random-0", "random-1"]);
    for case in cases {
        let rpm = case["drop_speed_rpm"].as_f64().expect("a drawn speed");
        assert!((10_000.0..=20_000.0).contains(&rpm), "{case}");
        for model in ["high_fidelity", "reduced"] {
            let end = case[model]["final_spin_speed_rpm"].as_f64().expect("speed");
            assert!(
                (end / rpm - 1.0).abs() < 0.02,
                "{model}: {end} rpm after {rpm}: {case}"
            );
        }
    }
    // The report as a reference: the table's run reuses both high-fidelity drops; at two
    // angles, the 0° drops are reused and the 180° ones run.
    let dir = tempfile::tempdir().expect("temp dir");
    let reference = dir.path().join("reference.json");
    std::fs::write(&reference, &out.stdout).expect("write the reference");
    let reference = reference.to_str().expect("UTF-8 path");
    let mut with_reference = args[..args.len() - 1].to_vec();
    with_reference.extend(["--reference", reference]);
    let table = common::run(&with_reference);
    assert!(table.stdout.contains("random-1: "), "{}", table.stdout);
    assert!(
        table.stdout.contains("high-fidelity drops reused from")
            && table.stdout.contains(": 2 of 2"),
        "{}",
        table.stdout
    );
    let mut two_angles = with_reference.clone();
    two_angles.extend(["--json"]);
    let phases = two_angles
        .iter()
        .position(|a| *a == "--phases")
        .expect("--phases")
        + 1;
    two_angles[phases] = "2";
    let again = json(&common::run(&two_angles).stdout);
    assert_eq!(again["high_fidelity_drops_reused"], 2, "{again}");
    for (k, case) in again["cases"].as_array().expect("cases").iter().enumerate() {
        let drops = case["drops"].as_array().expect("drops");
        assert_eq!(drops[0]["high_fidelity_reused"], true);
        assert_eq!(drops[1]["high_fidelity_reused"], false);
        assert_eq!(
            drops[0]["high_fidelity"],
            cases[k]["drops"][0]["high_fidelity"]
        );
        assert_eq!(case["high_fidelity_key"], cases[k]["high_fidelity_key"]);
    }
    let garbage = dir.path().join("garbage.json");
    std::fs::write(&garbage, "[drop]\n").expect("write");
    let garbage = garbage.to_str().expect("UTF-8 path");
    let bad = common::run(&["validate-reduced", "--reference", garbage, "--phases", "1"]);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(
        bad.stderr.contains("--reference") && bad.stderr.contains("not JSON"),
        "{}",
        bad.stderr
    );
}

/// The reduced model against the high-fidelity drop on the paper's soft-support case (section 8:
/// outer race on the 1e8 N/m squirrel cage, 0.3 mm gap, 20,000 rpm, the default 1 s drop): the
/// peak contact force within 15%, the largest penetration within 10%, the life in drops within
/// a factor 1.6 and the same backward-whirl verdict (the agreement the real-time model is held
/// to).
#[test]
fn reduced_model_agrees_with_the_high_fidelity_drop_on_the_soft_support() {
    let out = common::run(&[
        "validate-reduced",
        "--cases",
        "soft",
        "--phases",
        "1",
        "--json",
    ]);
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    let r = json(&out.stdout);
    let case = &r["cases"][0];
    assert_eq!(case["label"], "soft");
    let force = case["contact_force_error"].as_f64().expect("force error");
    let penetration = case["penetration_error"]
        .as_f64()
        .expect("penetration error");
    assert!(force.abs() <= 0.15, "{case}");
    assert!(penetration.abs() <= 0.10, "{case}");
    assert_eq!(
        case["high_fidelity"]["backward_whirl"],
        case["reduced"]["backward_whirl"]
    );
    assert_lives_agree(case);
    assert_eq!(case["pass"], true);
    // Both models see the journal land after its free fall through the gap, √(2c/g) = 7.8 ms.
    for model in ["high_fidelity", "reduced"] {
        let t = case[model]["first_contact_s"]
            .as_f64()
            .expect("first contact");
        assert!((t - 7.8e-3).abs() < 0.5e-3, "{model}: {t}");
    }
}

/// A reduced drop that fails is a disagreement, not the end of the run: with a 0.3 mm runaway
/// limit (`[rt] max_penetration_m`, past which the step stops as a runaway) every reduced drop
/// of the soft case, which goes about 365 µm deep, fails. The case then disagrees (exit 1) and
/// says why at each angle, and the report keeps the high-fidelity drops (here the reference's:
/// `[rt]` is not in their key) for a later run to reuse.
#[test]
fn a_reduced_drop_that_runs_away_fails_its_case_and_keeps_the_high_fidelity_drops() {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("machine.toml");
    let paper = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml"))
        .expect("configs/paper.toml");
    std::fs::write(
        &config,
        format!("{paper}\n[rt]\nmax_penetration_m = 3e-4\n"),
    )
    .expect("write");
    let config = config.to_str().expect("UTF-8 path");
    let reference = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/validation/reference-default.json"
    );
    let args = [
        "validate-reduced",
        "--config",
        config,
        "--cases",
        "soft",
        "--phases",
        "2",
        "--reference",
        reference,
    ];
    let table = common::run(&args);
    assert_eq!(table.code, 1, "{}{}", table.stdout, table.stderr);
    assert!(
        table
            .stdout
            .contains("soft: the reduced drop failed at 2 of 2 angles, no figures")
            && table.stdout.contains("- at 0 deg: ")
            && table.stdout.contains("- at 180 deg: ")
            && table.stdout.contains("max_penetration_m"),
        "{}",
        table.stdout
    );
    let mut with_json = args.to_vec();
    with_json.push("--json");
    let out = common::run(&with_json);
    assert_eq!(out.code, 1, "{}", out.stderr);
    let case = &json(&out.stdout)["cases"][0];
    assert_eq!(case["pass"], false, "{case}");
    assert_eq!(case["reduced_failures"], 2, "{case}");
    for drop in case["drops"].as_array().expect("drops") {
        assert!(drop["reduced"].is_null(), "{drop}");
        assert_eq!(drop["high_fidelity_reused"], true, "{drop}");
        let force_n = drop["high_fidelity"]["max_contact_force_n"]
            .as_f64()
            .expect("the high-fidelity drop");
        assert!(force_n > 1e4, "{drop}");
    }
}
