//! Building the reduced model from a validated configuration: the Craig–Bampton rotor, the
//! ball-set tables, the damper table, the substeps that keep the step stable.

use super::*;

fn two<T: Copy>(v: &[T], key: &'static str) -> Result<[T; BEARINGS], ReducedError> {
    v.try_into().map_err(|_| ReducedError::BearingCount {
        key,
        found: v.len(),
    })
}

impl ReducedModel {
    /// Builds the model of a validated configuration (the damper table is computed here, which
    /// takes a moment: do it before the real-time loop starts).
    pub fn new(config: &MachineConfig, options: &Options) -> Result<Self, ReducedError> {
        let ab = config
            .auxiliary_bearing
            .as_ref()
            .ok_or(ReducedError::MissingSection("auxiliary_bearing"))?;
        let amb = config
            .amb
            .as_ref()
            .ok_or(ReducedError::MissingSection("amb"))?;
        let rotor = Rotor::from_config(&config.rotor);
        let ab_nodes =
            two(&ab.positions_m, "auxiliary_bearing.positions_m")?.map(|z| rotor.nearest_node(z));
        let amb_nodes = two(&amb.positions_m, "amb.positions_m")?.map(|z| rotor.nearest_node(z));
        let boundary = [ab_nodes[0], ab_nodes[1], amb_nodes[0], amb_nodes[1]];
        let red = ReducedRotor::craig_bampton(&rotor, &boundary, options.kept_modes)?;
        let n = red.dof_count();
        let minv = red
            .mass
            .clone()
            .cholesky()
            .ok_or(ReducedError::Singular("mass"))?
            .inverse();
        let minv_k = &minv * &red.stiffness;
        let minv_g = &minv * &red.gyroscopic;
        let mut system =
            Vec::with_capacity((2 * n + JOURNAL_FORCES + 2 * rotor.unbalances.len()) * n);
        for j in 0..n {
            system.extend((0..n).map(|i| -minv_k[(i, j)]));
        }
        for j in 0..n {
            system.extend((0..n).map(|i| -minv_g[(i, j)]));
        }
        let station = |k: usize| {
            let (ix, iy) = (red.boundary_dof(k, Dof::X), red.boundary_dof(k, Dof::Y));
            Station {
                ix,
                iy,
                minv_block: [
                    [minv[(ix, ix)], minv[(ix, iy)]],
                    [minv[(iy, ix)], minv[(iy, iy)]],
                ],
            }
        };
        let amb_dofs = [2, 3].map(|k| [red.boundary_dof(k, Dof::X), red.boundary_dof(k, Dof::Y)]);
        // M⁻¹'s columns of the coordinates that forces act on: the journals' in the system, the
        // magnetic bearings' apart (their forces are held over a step).
        let minv_columns = |stations: std::ops::Range<usize>| -> Vec<f64> {
            stations
                .flat_map(|k| [Dof::X, Dof::Y].map(|d| red.boundary_dof(k, d)))
                .flat_map(|j| (0..n).map(move |i| (i, j)))
                .map(|(i, j)| minv[(i, j)])
                .collect()
        };
        system.extend(minv_columns(0..BEARINGS));
        let amb_columns = minv_columns(BEARINGS..2 * BEARINGS);
        // Each unbalance's acceleration per newton along x and y, M⁻¹ Tᵀ e.
        let tt = red.transform.transpose();
        for u in &rotor.unbalances {
            for d in [Dof::X, Dof::Y] {
                system.extend((&minv * tt.column(dof(u.node, d))).iter().copied());
            }
        }
        let columns = system.len() / n;
        let unbalances = rotor
            .unbalances
            .iter()
            .map(|u| Unbalance {
                magnitude_kg_m: u.magnitude_kg_m,
                cos_phase: u.phase_rad.cos(),
                sin_phase: u.phase_rad.sin(),
            })
            .collect();
        let bearing = BallBearing::from_config(ab);
        let b = &ab.bearing;
        let line_stiffness = line_contact_stiffness(b.width_m, b.young_modulus_pa, b.poisson_ratio);
        let top_speed_rad_s = top_inner_speed_rad_s(config, ab, &bearing);
        let balls = BallSetRows::new(&bearing, top_speed_rad_s, 9);
        let film = match (options.support, &config.sfd) {
            (SupportKind::Sfd, Some(cfg)) => Some(SfdTable::from_config(cfg)?.0),
            (SupportKind::Sfd, None) => return Err(ReducedError::MissingSection("sfd")),
            _ => None,
        };
        let thermal = thermal_network(config, ab, &bearing, options.support);
        // The free rotor's fastest mode sets the substep out of contact.
        let omega_max = highest_frequency_rad_s(&red.mass, &red.stiffness)?;
        let free_substeps =
            ((options.step_s * omega_max / FREE_STABILITY_PRODUCT).ceil() as u32).max(1);
        // In contact, the inner race's mode on its two contacts, at the bearing's static load
        // rating, sets it (or the configured longest substep, if shorter).
        let inner_rad_s = inner_race_frequency_rad_s(
            &balls,
            line_stiffness,
            ab.static_load_rating_n,
            bearing.inner_race_mass_kg,
        );
        let contact_substeps = ((options.step_s / options.contact_substep_s).ceil() as u32)
            .max((options.step_s * inner_rad_s / INNER_STABILITY_PRODUCT).ceil() as u32)
            .max(free_substeps);
        let stations = [station(0), station(1)];
        Ok(Self {
            n,
            gravity_accel: &minv * &red.gravity_force_n,
            system,
            reduced_stiffness: red.stiffness.clone(),
            gravity_m_s2: rotor.gravity_m_s2,
            amb_dofs,
            amb: amb.params,
            unbalances,
            polar_inertia_kg_m2: rotor.polar_inertia_kg_m2(),
            stations,
            clearance_m: ab.radial_clearance_m,
            journal_radius_m: b.bore_diameter_m / 2.0 - ab.radial_clearance_m,
            bore_radius_m: bearing.bore_radius_m,
            inner_inertia_kg_m2: bearing.inner_race_inertia_kg_m2,
            cage_ratio: bearing.cage_ratio,
            drag: bearing.drag,
            balls,
            line_stiffness,
            inner_mass_kg: bearing.inner_race_mass_kg,
            damping_s_m: ab.contact_damping_s_m,
            friction: Stribeck {
                static_friction: ab.static_friction,
                dynamic_friction: ab.dynamic_friction,
                steepness_s_m: ab.stribeck_steepness_s_m,
                decay_s_m: ab.stribeck_decay_s_m,
            },
            support: options.support,
            cage_stiffness_n_m: ab.support_stiffness_n_m,
            outer_mass_kg: bearing.outer_race_mass_kg
                + bearing.ball_mass_kg * bearing.ball_count as f64,
            fluid_inertia: config.sfd.as_ref().is_some_and(|s| s.fluid_inertia),
            film,
            sfd_clearance_m: config
                .sfd
                .as_ref()
                .map_or(f64::INFINITY, |f| f.radial_clearance_m),
            housing_stiffness: config.sfd.as_ref().map_or(0.0, |f| {
                line_contact_stiffness(f.length_m, b.young_modulus_pa, b.poisson_ratio)
            }),
            thermal,
            max_penetration_m: options.max_penetration_m,
            thermal_every_steps: ((options.thermal_interval_s / options.step_s).round() as u32)
                .max(1),
            step_s: options.step_s,
            free_substeps,
            contact_substeps,
            drive_torque_n_m: config.rt.drive_torque_n_m,
            drive_gain_n_m_s: config.rt.drive_gain_n_m_s,
            brake_torque_n_m: config.rt.brake_torque_n_m,
            transform: red.transform.clone(),
            boundary_full_dofs: boundary
                .iter()
                .flat_map(|&node| [dof(node, Dof::X), dof(node, Dof::Y)])
                .collect(),
            reduced_mass: red.mass.clone(),
            amb_columns,
            amb_accel: vec![0.0; n],
            w: vec![0.0; columns],
            acc: vec![0.0; n],
            spin_phase: [0.0, 1.0],
        })
    }
}

/// The inner race's mode on the line contact and the ball set, both carrying
/// `load_n` (static ball set): √((k_line + k_balls)/m).
fn inner_race_frequency_rad_s(
    balls: &BallSetRows,
    line_stiffness: f64,
    load_n: f64,
    mass_kg: f64,
) -> f64 {
    // Line contact: F = K δ^(10/9), so dF/dδ = (10/9) F/δ.
    let line_m = (load_n / line_stiffness).powf(1.0 / LINE_EXPONENT);
    let k_line = LINE_EXPONENT * load_n / line_m;
    let (mut lo, mut hi) = (0.0, 1e-6);
    while balls.at(hi, 0.0).force_n < load_n && hi < 1.0 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if balls.at(mid, 0.0).force_n < load_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    ((k_line + balls.at(hi, 0.0).stiffness_n_m) / mass_kg).sqrt()
}

/// Largest natural frequency of (M, K), through the Cholesky factor of M.
fn highest_frequency_rad_s(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Result<f64, ReducedError> {
    let l = m
        .clone()
        .cholesky()
        .ok_or(ReducedError::Singular("mass"))?
        .l();
    let l_inv = l.try_inverse().ok_or(ReducedError::Singular("mass"))?;
    let a = &l_inv * k * l_inv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let top = a
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(0.0, f64::max);
    Ok(top.sqrt())
}

/// The fastest the inner race turns in a drop: rolling without slip on the journal at the drop
/// speed (the range of the speed-dependent tables).
pub fn top_inner_speed_rad_s(
    config: &MachineConfig,
    ab: &crate::config::AuxiliaryBearingConfig,
    bearing: &BallBearing,
) -> f64 {
    crate::model::rpm_to_rad_s(config.rotor.drop_speed_rpm)
        * (ab.bearing.bore_diameter_m / 2.0 - ab.radial_clearance_m)
        / bearing.bore_radius_m
}
