//! The Timoshenko rotor and its modal analysis against published values.

use nalgebra::DMatrix;
use touchdown::config::{MachineConfig, Source};
use touchdown::model::rotor::{Dof, LinearSupports, Rotor, ShaftElement, dof};
use touchdown::model::rpm_to_rad_s;
use touchdown::sim::modal::{ModalModel, Whirl};

const E_PA: f64 = 211e9;
const G_PA: f64 = 81.2e9;
const RHO: f64 = 7810.0;

fn steel(length_m: f64, outer_diameter_m: f64) -> ShaftElement {
    ShaftElement {
        length_m,
        outer_diameter_m,
        inner_diameter_m: 0.0,
        young_modulus_pa: E_PA,
        shear_modulus_pa: G_PA,
        density_kg_m3: RHO,
    }
}

fn load(path: &str) -> MachineConfig {
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    MachineConfig::load(std::path::Path::new(&full)).expect("config loads")
}

/// ROSS `tests/test_shaft_element.py` (Friswell et al. 2010 element): L = 0.25 m, solid 50 mm
/// steel; φ = 0.08795566 and the Timoshenko stiffness entries K/1e7 = 4.56964, 0.57121, 0.09729,
/// 0.04551. The same element without shear (φ = 0) has 4.97157 = 4.56964·(1 + φ): checked here
/// as the slender-element limit.
#[test]
fn element_matches_ross_stiffness_entries() {
    let el = steel(0.25, 0.05);
    assert!(
        (el.shear_parameter() - 0.087_955_66).abs() < 1e-7,
        "phi = {}",
        el.shear_parameter()
    );
    let k = el.stiffness() / 1e7;
    // [x1, y1, α1, β1, x2, y2, α2, β2]
    let expect = [
        ((0, 0), 4.56964),
        ((0, 3), 0.57121),
        ((2, 2), 0.09729),
        ((2, 6), 0.04551),
    ];
    for ((i, j), v) in expect {
        assert!(
            (k[(i, j)] - v).abs() < 5e-6,
            "K[{i},{j}] = {} vs {v}",
            k[(i, j)]
        );
    }
    // The y-plane mirrors the x-plane with α = −∂y/∂z.
    assert!((k[(1, 2)] + 0.57121).abs() < 5e-6);
    assert!((k[(1, 1)] - k[(0, 0)]).abs() < 1e-9);

    // A slender element (φ → 0) tends to the Euler–Bernoulli element: 12, 6L, 4L², 2L² times EI/L³.
    let slender = steel(25.0, 0.05);
    assert!(slender.shear_parameter() < 1e-5);
    let ei = E_PA * slender.second_moment_m4();
    let k = slender.stiffness() * (25.0f64.powi(3) / ei);
    let expect = [
        ((0, 0), 12.0),
        ((0, 3), 6.0 * 25.0),
        ((2, 2), 4.0 * 625.0),
        ((2, 6), 2.0 * 625.0),
    ];
    for ((i, j), v) in expect {
        assert!(
            (k[(i, j)] / v - 1.0).abs() < 2e-5,
            "slender K[{i},{j}] = {} vs {v}",
            k[(i, j)]
        );
    }
}

/// Friswell et al., *Dynamics of Rotating Machines*, Example 5.9.1 (as re-checked by ROSS
/// `tests/test_examples.py`), 6 elements: damped natural frequencies in rad/s.
#[test]
fn friswell_example_5_9_1_frequencies() {
    let config = load("configs/examples/friswell-5.9.1.toml");
    let rotor = Rotor::from_config(&config.rotor);
    assert_eq!(rotor.elements.len(), 6);
    let model =
        ModalModel::new(&rotor, &LinearSupports::from_config(&rotor, &config.rotor)).unwrap();
    let cases = [
        (0.0, [86.66, 86.66, 274.31, 274.31, 716.79, 716.79]),
        (4000.0, [85.39, 87.80, 251.78, 294.71, 600.18, 827.08]),
    ];
    for (rpm, expected) in cases {
        let modes = model.modes(rpm_to_rad_s(rpm)).unwrap();
        for (m, want) in modes.iter().zip(expected) {
            assert!(
                (m.damped_frequency_rad_s - want).abs() <= 0.01 + 1e-9,
                "{rpm} rpm: {} rad/s vs {want}",
                m.damped_frequency_rad_s
            );
        }
    }
    // At speed each pair splits into a backward mode that falls and a forward one that rises.
    let at_speed = model.modes(rpm_to_rad_s(4000.0)).unwrap();
    for pair in at_speed[..6].chunks(2) {
        assert_eq!(
            (pair[0].whirl, pair[1].whirl),
            (Whirl::Backward, Whirl::Forward),
            "{pair:?}"
        );
    }
}

/// Lower root of the exact simply supported Timoshenko beam frequency equation for mode n
/// (validation.md: (ρ²I/κG)ω⁴ − [ρA + ρI k²(1 + E/κG)]ω² + EI k⁴ = 0, k = nπ/L).
fn exact_pinned_timoshenko(n: usize, el: &ShaftElement, length_m: f64) -> f64 {
    let (a, i) = (el.area_m2(), el.second_moment_m4());
    let kg = el.shear_coefficient() * G_PA;
    let k = n as f64 * std::f64::consts::PI / length_m;
    let qa = RHO * RHO * i / kg;
    let qb = -(RHO * a + RHO * i * k * k * (1.0 + E_PA / kg));
    let qc = E_PA * i * k.powi(4);
    let w2 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    w2.sqrt()
}

/// Planar natural frequencies of a pinned-pinned shaft of `n` elements (x-plane DOFs only,
/// translations fixed at both ends).
fn pinned_fe_frequencies(n: usize, length_m: f64, diameter_m: f64) -> Vec<f64> {
    let el = steel(length_m / n as f64, diameter_m);
    let z: Vec<f64> = (0..=n).map(|i| length_m * i as f64 / n as f64).collect();
    let rotor = Rotor::assemble(z, vec![el; n], vec![], vec![], 0.0);
    let keep: Vec<usize> = (0..=n)
        .flat_map(|node| {
            let mut v = vec![];
            if node != 0 && node != n {
                v.push(dof(node, Dof::X));
            }
            v.push(dof(node, Dof::Beta));
            v
        })
        .collect();
    let pick =
        |m: &DMatrix<f64>| DMatrix::from_fn(keep.len(), keep.len(), |i, j| m[(keep[i], keep[j])]);
    let (m, k) = (pick(&rotor.mass), pick(&rotor.stiffness));
    let l = m.cholesky().unwrap().l();
    let linv = l.clone().try_inverse().unwrap();
    let a = &linv * k * linv.transpose();
    let mut w: Vec<f64> = a
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .map(|v| v.sqrt())
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

/// FE frequencies converge to the exact pinned Timoshenko beam from above (validation.md:
/// 1 m, solid 50 mm steel, κ ≈ 0.886: 639.314, 2534.573, 5621.348 rad/s).
#[test]
fn pinned_beam_converges_from_above_to_exact_timoshenko() {
    let el = steel(1.0, 0.05);
    assert!((el.shear_coefficient() - 0.886).abs() < 5e-4);
    let exact: Vec<f64> = (1..=3)
        .map(|n| exact_pinned_timoshenko(n, &el, 1.0))
        .collect();
    for (got, printed) in exact.iter().zip([639.314, 2534.573, 5621.348]) {
        assert!(
            (got - printed).abs() < 2e-3 * printed,
            "exact {got} vs printed {printed}"
        );
    }
    let mut previous: Option<Vec<f64>> = None;
    for n in [4, 8, 16, 32] {
        let w = pinned_fe_frequencies(n, 1.0, 0.05);
        for mode in 0..3 {
            assert!(
                w[mode] >= exact[mode] * (1.0 - 1e-9),
                "n={n} mode {mode}: {} below exact {}",
                w[mode],
                exact[mode]
            );
            if let Some(p) = &previous {
                // Error falls at least ~h² (a factor 4 per halving; 3 allows pre-asymptotic meshes).
                let (e_new, e_old) = (w[mode] - exact[mode], p[mode] - exact[mode]);
                assert!(
                    e_new <= e_old / 3.0,
                    "n={n} mode {mode}: error {e_new} vs {e_old} at n/2"
                );
            }
        }
        previous = Some(w);
    }
    let fine = previous.unwrap();
    for mode in 0..3 {
        assert!(
            (fine[mode] - exact[mode]) / exact[mode] < 3e-4,
            "32 elements mode {mode}: {} vs {}",
            fine[mode],
            exact[mode]
        );
    }
}

#[test]
fn matrices_are_symmetric_definite_and_gyroscopic_is_skew() {
    let config = MachineConfig::paper().unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    let (m, k, g) = (&rotor.mass, &rotor.stiffness, &rotor.gyroscopic);
    let scale = |a: &DMatrix<f64>| a.abs().max();
    assert!((m - m.transpose()).abs().max() <= 1e-12 * scale(m));
    assert!((k - k.transpose()).abs().max() <= 1e-12 * scale(k));
    assert!((g + g.transpose()).abs().max() <= 1e-12 * scale(g));
    assert!(m.clone().cholesky().is_some(), "M not positive definite");
    // Free-free K: positive semi-definite with exactly the 4 rigid-body modes (2 translations,
    // 2 tilts) in its null space.
    let eig = k.clone().symmetric_eigen().eigenvalues;
    let kmax = eig.max();
    assert!(eig.iter().all(|&v| v > -1e-9 * kmax));
    assert_eq!(eig.iter().filter(|&&v| v.abs() < 1e-9 * kmax).count(), 4);
    // With the squirrel cages it is positive definite.
    let supported = k + LinearSupports::from_config(&rotor, &config.rotor).stiffness;
    assert!(supported.cholesky().is_some());
}

/// The consistent-mass gravity load carries exactly the rotor's weight, and the rigid disk
/// formulas give the validation.md values.
#[test]
fn gravity_load_equals_weight_and_disk_properties() {
    let config = load("configs/examples/friswell-5.9.1.toml");
    let rotor = Rotor::from_config(&config.rotor);
    let f = rotor.gravity_force_n();
    let fy: f64 = (0..rotor.node_count()).map(|n| f[dof(n, Dof::Y)]).sum();
    let fx: f64 = (0..rotor.node_count()).map(|n| f[dof(n, Dof::X)]).sum();
    assert!(
        (fy + rotor.mass_kg() * 9.81).abs() < 1e-9 * rotor.mass_kg() * 9.81,
        "{fy}"
    );
    assert_eq!(fx, 0.0);
    // Disk 1: w 70 mm, OD 280, ID 50: m = ρπw(do²−di²)/4.
    let d = &rotor.disks[0];
    let m = RHO * std::f64::consts::PI * 0.07 * (0.28f64.powi(2) - 0.05f64.powi(2)) / 4.0;
    assert!((d.mass_kg - m).abs() < 1e-12 * m);
    assert!((d.polar_inertia_kg_m2 - m * (0.28f64.powi(2) + 0.05f64.powi(2)) / 8.0).abs() < 1e-12);
    assert!(
        (d.diametral_inertia_kg_m2 - (d.polar_inertia_kg_m2 / 2.0 + m * 0.07f64.powi(2) / 12.0))
            .abs()
            < 1e-12
    );
}

/// A rotating unbalance produces |F| = m e Ω² in the direction of the heavy spot, and the
/// angular-acceleration part m e Ω̇ 90° ahead of it.
#[test]
fn unbalance_force_is_centrifugal() {
    let config = MachineConfig::paper().unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    let u = &rotor.unbalances[0];
    let omega = rpm_to_rad_s(20_000.0);
    let theta = 0.7;
    let mut f = nalgebra::DVector::zeros(rotor.dof_count());
    rotor.add_unbalance_force(theta, omega, 0.0, &mut f);
    let (fx, fy) = (f[dof(u.node, Dof::X)], f[dof(u.node, Dof::Y)]);
    let expect = u.magnitude_kg_m * omega * omega;
    assert!((fx.hypot(fy) - expect).abs() < 1e-9 * expect);
    assert!((fy.atan2(fx) - (theta + u.phase_rad)).abs() < 1e-12);
    let mut g = nalgebra::DVector::zeros(rotor.dof_count());
    rotor.add_unbalance_force(0.0, 0.0, 10.0, &mut g);
    assert!((g[dof(u.node, Dof::Y)] - u.magnitude_kg_m * 10.0).abs() < 1e-15);
}

/// The paper: "the critical speed of the rotor supported by the squirrel cage stiffness is
/// 11,690 rpm" (section 8). Our designed rotor must reproduce it within 2%.
#[test]
fn paper_rotor_first_critical_speed() {
    let config =
        MachineConfig::from_toml_str(touchdown::config::PAPER_TOML, Source::BuiltIn).unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    assert_eq!(rotor.elements.len(), 11, "the paper's 11 elements");
    let model =
        ModalModel::new(&rotor, &LinearSupports::from_config(&rotor, &config.rotor)).unwrap();
    let first = model
        .critical_speeds(rpm_to_rad_s(30_000.0), 120)
        .unwrap()
        .into_iter()
        .find(|c| c.whirl == Whirl::Forward)
        .unwrap();
    assert!(
        (first.speed_rpm - 11_690.0).abs() / 11_690.0 < 0.02,
        "{}",
        first.speed_rpm
    );
}
