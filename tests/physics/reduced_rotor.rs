//! The Craig–Bampton reduced rotor against the full FE rotor.

use nalgebra::{DMatrix, DVector};
use touchdown::config::MachineConfig;
use touchdown::model::rotor::reduced::ReducedRotor;
use touchdown::model::rotor::{Dof, LinearSupports, Rotor, dof};
use touchdown::model::rpm_to_rad_s;
use touchdown::sim::modal::ModalModel;

/// The paper rotor reduced to x, y at the two auxiliary-bearing and two magnetic-bearing
/// nodes plus `modes` fixed-interface modes, and the squirrel cages added on the boundary.
fn setup(modes: usize) -> (Rotor, LinearSupports, ReducedRotor, DMatrix<f64>) {
    let config = MachineConfig::paper().unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    let supports = LinearSupports::from_config(&rotor, &config.rotor);
    let ab = config.auxiliary_bearing.as_ref().unwrap();
    let drop = config.drop.as_ref().unwrap();
    let nodes: Vec<usize> = ab
        .positions_m
        .iter()
        .chain(&drop.levitation_positions_m)
        .map(|&z| rotor.nearest_node(z))
        .collect();
    let reduced = ReducedRotor::craig_bampton(&rotor, &nodes, modes).unwrap();
    // The supports act on boundary DOFs only, so they carry over unchanged.
    let t = &reduced.transform;
    let k_supports = t.transpose() * &supports.stiffness * t;
    (rotor, supports, reduced, k_supports)
}

/// With 8 kept modes the lowest six damped natural frequencies at 0 and 20,000 rpm are within
/// 0.5% of the full 48-DOF model's (the reduction only stiffens, so from above).
#[test]
fn reduced_frequencies_match_the_full_model() {
    let (rotor, supports, reduced, k_supports) = setup(8);
    assert_eq!(reduced.dof_count(), 8 + 8);
    let full = ModalModel::new(&rotor, &supports).unwrap();
    let orbit = (0..reduced.boundary_nodes.len())
        .map(|k| {
            (
                reduced.boundary_dof(k, Dof::X),
                reduced.boundary_dof(k, Dof::Y),
            )
        })
        .collect();
    let zero = DMatrix::zeros(reduced.dof_count(), reduced.dof_count());
    let small = ModalModel::from_matrices(
        &reduced.mass,
        &(&reduced.stiffness + k_supports),
        &zero,
        &reduced.gyroscopic,
        orbit,
    )
    .unwrap();
    for rpm in [0.0, 20_000.0] {
        let (a, b) = (
            full.modes(rpm_to_rad_s(rpm)).unwrap(),
            small.modes(rpm_to_rad_s(rpm)).unwrap(),
        );
        for k in 0..6 {
            let (f, r) = (a[k].damped_frequency_rad_s, b[k].damped_frequency_rad_s);
            assert!(
                r >= f * (1.0 - 1e-9) && (r / f - 1.0) < 5e-3,
                "{rpm} rpm mode {k}: reduced {r} vs full {f}"
            );
            if rpm > 0.0 {
                assert_eq!(a[k].whirl, b[k].whirl, "{rpm} rpm mode {k}");
            }
        }
    }
}

/// Constraint modes make the static response to boundary forces exact: gravity carried by the
/// squirrel cages deflects the boundary DOFs exactly as in the full model.
#[test]
fn static_boundary_response_is_exact() {
    let (rotor, supports, reduced, k_supports) = setup(4);
    let full = (&rotor.stiffness + &supports.stiffness)
        .lu()
        .solve(&rotor.gravity_force_n())
        .unwrap();
    let p = (&reduced.stiffness + k_supports)
        .lu()
        .solve(&reduced.gravity_force_n)
        .unwrap();
    let q: DVector<f64> = &reduced.transform * p;
    for &node in &reduced.boundary_nodes {
        for d in [dof(node, Dof::X), dof(node, Dof::Y)] {
            assert!(
                (q[d] - full[d]).abs() <= 1e-9 * full.abs().max(),
                "node {node} DOF {d}: {} vs {}",
                q[d],
                full[d]
            );
        }
    }
}

/// Holding a single node leaves the rotor free to tilt: an error, not a singular reduction.
#[test]
fn one_node_is_not_enough() {
    let config = MachineConfig::paper().unwrap();
    let rotor = Rotor::from_config(&config.rotor);
    assert!(ReducedRotor::craig_bampton(&rotor, &[5], 4).is_err());
    assert!(
        ReducedRotor::craig_bampton(&rotor, &[1, 10], 4).is_ok(),
        "two held nodes suffice"
    );
    assert!(ReducedRotor::craig_bampton(&rotor, &[1, 10], 1000).is_err());
    assert!(ReducedRotor::craig_bampton(&rotor, &[1, 99], 4).is_err());
}
