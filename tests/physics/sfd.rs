//! Squeeze film damper FE model against the classical closed forms.
//!
//! Sources: J. M. Vance, *Rotordynamics of Turbomachinery* (Wiley 1988), ch. 6 (short and
//! long damper coefficients); L. San Andrés, *Squeeze Film Dampers: Operation, Models and
//! Technical Issues*, Texas A&M lecture notes (2010), notes 12-13 (finite-length damper,
//! fluid inertia coefficients, 2π and π film coefficients at finite eccentricity). The
//! finite-length row integrates the same Reynolds equation exactly: p = P(z) cos θ with
//! P'' − P/R² = −S, P(±L/2) = 0.

use std::f64::consts::PI;

use touchdown::config::{
    SfdCavitation, SfdConfig, SfdEndCondition, SfdMeshConfig, SfdTableConfig, load_sfd_file,
};
use touchdown::model::sfd::{FilmSolver, SfdError, SfdTable};

const MU: f64 = 0.003;
const RHO: f64 = 785.0;
const C: f64 = 0.127e-3;
const D: f64 = 0.127;

fn uniform(length_m: f64, end: SfdEndCondition, nx: usize, nz: usize) -> SfdConfig {
    SfdConfig {
        radial_clearance_m: C,
        viscosity_pa_s: MU,
        density_kg_m3: RHO,
        diameter_m: D,
        length_m,
        groove_length_m: 0.0,
        groove_clearance_ratio: 1.0,
        end_condition: end,
        end_groove_length_m: 0.0,
        end_groove_clearance_ratio: None,
        end_pressure_pa: 0.0,
        supply_pressure_pa: 0.0,
        feed_holes: 0,
        cavitation: SfdCavitation::FullFilm,
        cavitation_pressure_pa: 0.0,
        fluid_inertia: true,
        orbit_radius_m: None,
        whirl_frequency_hz: None,
        mesh: SfdMeshConfig {
            circumferential_elements: nx,
            land_elements: nz,
            groove_elements: 2,
            end_groove_elements: 2,
            half_symmetry: true,
        },
        table: SfdTableConfig::default(),
    }
}

/// Centred coefficients (C, M) as the mean of the xx and yy entries.
fn centred(cfg: &SfdConfig) -> (f64, f64) {
    let mut s = FilmSolver::new(cfg).expect("solver");
    let co = s.coefficients([0.0, 0.0]).expect("coefficients");
    (
        0.5 * (co.damping_n_s_m[0][0] + co.damping_n_s_m[1][1]),
        0.5 * (co.added_mass_kg[0][0] + co.added_mass_kg[1][1]),
    )
}

/// Finite-length open-ended damper, exact (San Andrés, notes 12): bracket 1 − (2R/L)tanh(L/2R).
fn finite_length(length_m: f64) -> (f64, f64) {
    let r = D / 2.0;
    let bracket = 1.0 - (2.0 * r / length_m) * (length_m / (2.0 * r)).tanh();
    (
        12.0 * PI * MU * r.powi(3) * length_m / C.powi(3) * bracket,
        PI * RHO * r.powi(3) * length_m / C * bracket,
    )
}

/// Short open-ended damper (Vance ch. 6): C = πμRL³/c³, M = πρRL³/(12c).
fn short(length_m: f64) -> (f64, f64) {
    let r = D / 2.0;
    (
        PI * MU * r * length_m.powi(3) / C.powi(3),
        PI * RHO * r * length_m.powi(3) / (12.0 * C),
    )
}

/// Long (or sealed-ends) damper (Vance ch. 6): C = 12πμR³L/c³, M = πρR³L/c.
fn long(length_m: f64) -> (f64, f64) {
    let r = D / 2.0;
    (
        12.0 * PI * MU * r.powi(3) * length_m / C.powi(3),
        PI * RHO * r.powi(3) * length_m / C,
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn finite_length_open_ends_within_one_percent_of_exact_formula() {
    for l_over_d in [0.2, 0.5, 1.0] {
        let l = l_over_d * D;
        let (c_fe, m_fe) = centred(&uniform(l, SfdEndCondition::Open, 48, 8));
        let (c_ex, m_ex) = finite_length(l);
        eprintln!(
            "L/D {l_over_d}: C {c_fe:.4e} vs {c_ex:.4e} ({:.3}%), M {m_fe:.4e} vs {m_ex:.4e} ({:.3}%)",
            100.0 * rel(c_fe, c_ex),
            100.0 * rel(m_fe, m_ex)
        );
        assert!(rel(c_fe, c_ex) < 0.01, "damping at L/D = {l_over_d}");
        assert!(rel(m_fe, m_ex) < 0.01, "added mass at L/D = {l_over_d}");
    }
}

#[test]
fn approaches_short_and_long_limits() {
    // Short: L/D = 0.05 is within 0.1% of the short formula analytically.
    let l = 0.05 * D;
    let (c_fe, m_fe) = centred(&uniform(l, SfdEndCondition::Open, 48, 8));
    let (c_s, m_s) = short(l);
    assert!(rel(c_fe, c_s) < 0.01, "short damping {c_fe} vs {c_s}");
    assert!(rel(m_fe, m_s) < 0.01, "short added mass {m_fe} vs {m_s}");
    // Long: the ratio to the long formula rises toward 1 with L/D (open ends) ...
    let mut last = 0.0;
    for l_over_d in [0.5, 2.0, 8.0] {
        let l = l_over_d * D;
        let (c_fe, _) = centred(&uniform(l, SfdEndCondition::Open, 48, 16));
        let ratio = c_fe / long(l).0;
        assert!(ratio > last && ratio < 1.0, "L/D {l_over_d}: ratio {ratio}");
        last = ratio;
    }
    assert!(
        last > 0.85,
        "L/D = 8 should be near the long limit, ratio {last}"
    );
    // ... and sealed ends are the long damper exactly.
    let l = 0.2 * D;
    let (c_fe, m_fe) = centred(&uniform(l, SfdEndCondition::Sealed, 48, 4));
    let (c_l, m_l) = long(l);
    assert!(rel(c_fe, c_l) < 0.01, "sealed damping {c_fe} vs {c_l}");
    assert!(rel(m_fe, m_l) < 0.01, "sealed added mass {m_fe} vs {m_l}");
}

#[test]
fn error_falls_as_mesh_size_squared() {
    let l = 0.5 * D;
    let (c_ex, m_ex) = finite_length(l);
    let err = |nx, nz| {
        let (c, m) = centred(&uniform(l, SfdEndCondition::Open, nx, nz));
        (rel(c, c_ex), rel(m, m_ex))
    };
    let (c1, m1) = err(16, 3);
    let (c2, m2) = err(32, 6);
    let (c3, m3) = err(64, 12);
    eprintln!("errors C {c1:.3e} {c2:.3e} {c3:.3e}, M {m1:.3e} {m2:.3e} {m3:.3e}");
    for (a, b) in [(c1, c2), (c2, c3), (m1, m2), (m2, m3)] {
        let order = (a / b).log2();
        assert!((1.7..2.3).contains(&order), "observed order {order}");
    }
}

fn grooved(ratio: f64, groove_m: f64, land_m: f64) -> SfdConfig {
    let mut cfg = uniform(2.0 * land_m + groove_m, SfdEndCondition::Open, 48, 8);
    cfg.groove_length_m = groove_m;
    cfg.groove_clearance_ratio = ratio;
    cfg.mesh.groove_elements = 2;
    cfg
}

#[test]
fn clearance_ratio_one_is_a_uniform_damper_over_the_whole_length() {
    let cfg = grooved(1.0, 0.0127, 0.0254);
    let (c_fe, m_fe) = centred(&cfg);
    let (c_ex, m_ex) = finite_length(cfg.length_m);
    assert!(rel(c_fe, c_ex) < 0.01, "{c_fe} vs {c_ex}");
    assert!(rel(m_fe, m_ex) < 0.01, "{m_fe} vs {m_ex}");
}

#[test]
fn very_large_clearance_ratio_leaves_the_lands_alone() {
    // A deep groove isolates two open-ended lands of length l: twice the finite-length
    // formula, and for short lands 2 (L/2)³ = L³/4 of the ungrooved short damper of the lands'
    // total length L = 2l. The groove's own added mass decays only as 1/ratio (its pressure
    // also loads the lands), hence ratio 1e5 and lands of L/D = 0.1 each.
    let land = 0.1 * D;
    let mut cfg = grooved(1.0e5, 0.002, land);
    cfg.mesh.circumferential_elements = 64;
    cfg.mesh.land_elements = 24;
    let (c_fe, m_fe) = centred(&cfg);
    let (c_l, m_l) = finite_length(land);
    assert!(rel(c_fe, 2.0 * c_l) < 0.01, "{c_fe} vs {}", 2.0 * c_l);
    assert!(rel(m_fe, 2.0 * m_l) < 0.01, "{m_fe} vs {}", 2.0 * m_l);
    let (c_s, m_s) = short(2.0 * land);
    eprintln!(
        "grooved/ungrooved short: C {:.4}, M {:.4}",
        c_fe / c_s,
        m_fe / m_s
    );
    assert!(rel(c_fe, c_s / 4.0) < 0.01, "{c_fe} vs {}", c_s / 4.0);
    assert!(rel(m_fe, m_s / 4.0) < 0.01, "{m_fe} vs {}", m_s / 4.0);
}

#[test]
fn centred_damper_is_isotropic() {
    let mut cfg = grooved(20.0, 0.0127, 0.0254);
    cfg.end_groove_length_m = 0.004;
    cfg.length_m += 0.008;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let co = s.coefficients([0.0, 0.0]).expect("coefficients");
    let (cd, md) = (co.damping_n_s_m, co.added_mass_kg);
    assert!(rel(cd[1][1], cd[0][0]) < 1e-9, "{cd:?}");
    assert!(rel(md[1][1], md[0][0]) < 1e-9, "{md:?}");
    assert!(cd[0][1].abs() < 1e-9 * cd[0][0] && cd[1][0].abs() < 1e-9 * cd[0][0]);
    assert!(md[0][1].abs() < 1e-9 * md[0][0] && md[1][0].abs() < 1e-9 * md[0][0]);
    // The same from any direction of a small displacement's squeeze velocity.
    let f1 = s.force([0.0, 0.0], [1e-3, 0.0]).expect("force");
    let f2 = s.force([0.0, 0.0], [0.0, 1e-3]).expect("force");
    assert!(rel(f1.damping_force_n[0], f2.damping_force_n[1]) < 1e-9);
}

#[test]
fn short_damper_damping_grows_as_one_minus_eps_squared_to_minus_one_and_half() {
    // San Andrés, notes 13 (2π film, short damper): C_tt = πμRL³/(c³(1 − ε²)^1.5),
    // C_rr = πμRL³(1 + 2ε²)/(c³(1 − ε²)^2.5); no radial stiffness.
    // L/D = 0.01 keeps the short-damper assumption (circumferential flow neglected) within
    // about 0.5% up to ε = 0.8.
    let l = 0.01 * D;
    let cfg = uniform(l, SfdEndCondition::Open, 128, 12);
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let (c0, _) = short(l);
    let centre = s
        .coefficients([0.0, 0.0])
        .expect("coefficients")
        .damping_n_s_m[1][1];
    for eps in [0.2, 0.4, 0.6, 0.8] {
        let co = s.coefficients([eps * C, 0.0]).expect("coefficients");
        let c_tt = c0 / (1.0 - eps * eps).powf(1.5);
        let c_rr = c0 * (1.0 + 2.0 * eps * eps) / (1.0 - eps * eps).powf(2.5);
        eprintln!(
            "eps {eps}: C_tt {:.4e} vs {c_tt:.4e}, C_rr {:.4e} vs {c_rr:.4e}",
            co.damping_n_s_m[1][1], co.damping_n_s_m[0][0]
        );
        assert!(rel(co.damping_n_s_m[1][1], c_tt) < 0.015, "C_tt at {eps}");
        assert!(rel(co.damping_n_s_m[0][0], c_rr) < 0.015, "C_rr at {eps}");
        // The growth law itself, relative to the centred value.
        let growth = co.damping_n_s_m[1][1] / centre;
        let expected = (1.0 - eps * eps).powf(-1.5);
        assert!(
            rel(growth, expected) < 0.01,
            "growth {growth} vs {expected} at {eps}"
        );
        assert!(co.static_force_n[0].hypot(co.static_force_n[1]) < 1e-9);
    }
}

#[test]
#[allow(clippy::needless_range_loop)]
fn force_is_linear_in_velocity_at_a_fixed_film() {
    let mut cfg = grooved(8.0, 0.0127, 0.0254);
    cfg.supply_pressure_pa = 2.0e5;
    cfg.feed_holes = 4;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let pos = [0.3 * C, -0.4 * C];
    let (v1, v2) = ([0.01, -0.02], [-0.03, 0.005]);
    let f0 = s.force(pos, [0.0, 0.0]).expect("force").damping_force_n;
    let f1 = s.force(pos, v1).expect("force").damping_force_n;
    let f2 = s.force(pos, v2).expect("force").damping_force_n;
    let f12 = s
        .force(pos, [2.0 * v1[0] + v2[0], 2.0 * v1[1] + v2[1]])
        .expect("force")
        .damping_force_n;
    let scale = f1[0].hypot(f1[1]);
    for k in 0..2 {
        let superposed = f0[k] + 2.0 * (f1[k] - f0[k]) + (f2[k] - f0[k]);
        assert!((f12[k] - superposed).abs() < 1e-9 * scale, "component {k}");
    }
    // And the velocity solve agrees with the coefficient matrices.
    let co = s.coefficients(pos).expect("coefficients");
    for k in 0..2 {
        let lin =
            co.static_force_n[k] - co.damping_n_s_m[k][0] * v1[0] - co.damping_n_s_m[k][1] * v1[1];
        assert!((f1[k] - lin).abs() < 1e-9 * scale);
    }
}

#[test]
fn half_symmetry_mesh_equals_the_full_mesh() {
    let mut cfg = grooved(5.0, 0.0127, 0.0254);
    cfg.end_groove_length_m = 0.004;
    cfg.length_m += 0.008;
    cfg.end_condition = SfdEndCondition::Sealed;
    let mut half = FilmSolver::new(&cfg).expect("solver");
    cfg.mesh.half_symmetry = false;
    let mut full = FilmSolver::new(&cfg).expect("solver");
    let pos = [0.5 * C, 0.2 * C];
    let (h, f) = (
        half.force(pos, [0.02, 0.01]).expect("force"),
        full.force(pos, [0.02, 0.01]).expect("force"),
    );
    for k in 0..2 {
        assert!(rel(h.damping_force_n[k], f.damping_force_n[k]) < 1e-9);
        assert!(rel(h.inertia_matrix_kg[k][k], f.inertia_matrix_kg[k][k]) < 1e-9);
    }
}

#[test]
fn sealed_film_without_feed_holes_does_not_depend_on_the_gauge_node() {
    // Sealed ends and no feed hole leave the pressure level floating; the force at an eccentric
    // position must not depend on the direction of the eccentricity relative to the gauge.
    let mut cfg = grooved(10.0, 0.00636, 0.0254);
    cfg.end_groove_length_m = 0.0041;
    cfg.length_m += 0.0082;
    cfg.end_condition = SfdEndCondition::Sealed;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let e = 0.6 * C;
    let a = s.coefficients([e, 0.0]).expect("coefficients");
    let b = s.coefficients([0.0, e]).expect("coefficients");
    let c = s.coefficients([-e, 0.0]).expect("coefficients");
    for (x, y) in [
        (a.added_mass_kg[0][0], b.added_mass_kg[1][1]),
        (a.added_mass_kg[1][1], b.added_mass_kg[0][0]),
        (a.added_mass_kg[0][0], c.added_mass_kg[0][0]),
        (a.damping_n_s_m[0][0], b.damping_n_s_m[1][1]),
    ] {
        assert!(rel(x, y) < 1e-6, "{x} vs {y}");
    }
}

#[test]
fn table_within_one_percent_of_direct_fe() {
    let cfg = grooved(20.0, 0.0127, 0.0254);
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let table = SfdTable::build(&mut s, 0.9, 61).expect("table");
    let check = table.check(&mut s, 300, 7).expect("check");
    eprintln!("{check:?}");
    assert!(check.max_damping_relative_error < 0.01, "{check:?}");
    assert!(check.max_inertia_relative_error < 0.01, "{check:?}");
}

#[test]
fn gumbel_pi_film_halves_the_short_damper_damping() {
    // San Andrés, notes 13 (π film, short damper, circular centred orbit):
    // C_tt = πμRL³/(2c³(1 − ε²)^1.5) and a radial force 2μRL³ε ω e/(c³(1 − ε²)²).
    let l = 0.05 * D;
    let mut cfg = uniform(l, SfdEndCondition::Open, 192, 4);
    cfg.cavitation = SfdCavitation::Gumbel;
    cfg.fluid_inertia = false;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let (c0, _) = short(l);
    for eps in [0.1, 0.5] {
        let oc = s.orbit_coefficients(eps * C, 50.0).expect("orbit");
        let c_tt = c0 / (2.0 * (1.0 - eps * eps).powf(1.5));
        eprintln!(
            "pi film eps {eps}: C {:.4e} vs {c_tt:.4e}",
            oc.damping_n_s_m
        );
        assert!(rel(oc.damping_n_s_m, c_tt) < 0.02, "eps {eps}");
        let omega = 2.0 * PI * 50.0;
        let f_r = -2.0 * MU * (D / 2.0) * l.powi(3) * eps * omega * eps * C
            / (C.powi(3) * (1.0 - eps * eps).powi(2));
        let f_r_fe = oc.added_mass_kg * omega * omega * eps * C;
        eprintln!("pi film eps {eps}: F_r {f_r_fe:.4e} vs {f_r:.4e}");
        assert!(rel(f_r_fe, f_r) < 0.03, "radial force at {eps}");
    }
}

#[test]
fn active_set_floor_is_consistent() {
    let l = 0.2 * D;
    let mut cfg = uniform(l, SfdEndCondition::Open, 64, 8);
    cfg.cavitation = SfdCavitation::ActiveSet;
    cfg.cavitation_pressure_pa = -0.5e5;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let pos = [0.4 * C, 0.0];
    let vel = [0.0, 0.5];
    let f = s.force(pos, vel).expect("force");
    assert!(s.pressure_pa().iter().all(|&p| p >= -0.5e5 - 1e-6));
    assert!(f.cavitated_area_fraction > 0.05 && f.cavitated_area_fraction < 0.95);
    // Compared with the full film, the floor removes suction: less tangential damping force.
    let mut full_cfg = cfg.clone();
    full_cfg.cavitation = SfdCavitation::FullFilm;
    let mut full = FilmSolver::new(&full_cfg).expect("solver");
    let ff = full.force(pos, vel).expect("force");
    assert!(f.damping_force_n[1].abs() < ff.damping_force_n[1].abs());
    // A state whose pressures all stay above the floor reproduces the full film.
    let small = s.force(pos, [0.0, 1e-4]).expect("force");
    let small_full = full.force(pos, [0.0, 1e-4]).expect("force");
    assert_eq!(small.cavitated_area_fraction, 0.0);
    assert!(rel(small.damping_force_n[1], small_full.damping_force_n[1]) < 1e-9);
}

#[test]
fn fluid_inertia_switch_removes_the_added_mass() {
    let mut cfg = grooved(20.0, 0.0127, 0.0254);
    cfg.fluid_inertia = false;
    let mut s = FilmSolver::new(&cfg).expect("solver");
    let f = s.force([0.2 * C, 0.0], [0.0, 0.1]).expect("force");
    assert_eq!(f.inertia_matrix_kg, [[0.0; 2]; 2]);
    let co = s.coefficients([0.0, 0.0]).expect("coefficients");
    assert_eq!(co.added_mass_kg, [[0.0; 2]; 2]);
    assert!(co.damping_n_s_m[0][0] > 0.0);
}

#[test]
fn bad_states_are_errors_not_panics() {
    let cfg = grooved(20.0, 0.0127, 0.0254);
    let mut s = FilmSolver::new(&cfg).expect("solver");
    assert!(matches!(
        s.force([C, 0.0], [0.0, 0.0]),
        Err(SfdError::FilmCollapse { .. })
    ));
    assert!(matches!(
        s.force([f64::NAN, 0.0], [0.0, 0.0]),
        Err(SfdError::NonFinite { .. })
    ));
    assert!(matches!(
        s.force([0.0, 0.0], [f64::INFINITY, 0.0]),
        Err(SfdError::NonFinite { .. })
    ));
    let table = SfdTable::build(&mut s, 0.8, 20).expect("table");
    assert!(matches!(
        table.force([0.0, 1.5 * C], [0.0, 0.0]),
        Err(SfdError::FilmCollapse { .. })
    ));
    let mut bad = cfg.clone();
    bad.end_groove_length_m = 0.03;
    match FilmSolver::new(&bad) {
        Err(SfdError::Config(e)) => assert_eq!(e.key, "sfd.length_m"),
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn shipped_damper_files_load() {
    let root = env!("CARGO_MANIFEST_DIR");
    let (name, cfg) = load_sfd_file(std::path::Path::new(&format!(
        "{root}/configs/sfd/delgado.toml"
    )))
    .expect("delgado.toml");
    assert!(name.contains("Delgado"));
    assert_eq!(cfg.end_condition, SfdEndCondition::Sealed);
    let (_, paper) = load_sfd_file(std::path::Path::new(&format!("{root}/configs/paper.toml")))
        .expect("paper.toml");
    assert_eq!(paper.groove_clearance_ratio, 20.0);
}

#[test]
fn config_errors_name_the_key_path() {
    use touchdown::config::{ConfigError, Source, sfd_from_toml_str};
    let base = r#"
name = "t"
[sfd]
radial_clearance_m = 0.127e-3
viscosity_pa_s = 0.003
density_kg_m3 = 785.0
diameter_m = 0.127
length_m = 0.0635
groove_length_m = 0.0127
groove_clearance_ratio = 20.0
end_condition = "open"
"#;
    let (_, ok) = sfd_from_toml_str(base, Source::BuiltIn).expect("valid");
    assert_eq!(ok.mesh.circumferential_elements, 32);
    let key_of = |extra: &str| match sfd_from_toml_str(&format!("{base}{extra}"), Source::BuiltIn) {
        Err(ConfigError::Invalid { key, .. }) | Err(ConfigError::Parse { key, .. }) => key,
        other => panic!("expected an error for {extra:?}, got {other:?}"),
    };
    assert_eq!(
        key_of("[sfd.mesh]\ncircumferential_elements = 31\n"),
        "sfd.mesh.circumferential_elements"
    );
    assert_eq!(
        key_of("[sfd.mesh]\nland_elements = 0\n"),
        "sfd.mesh.land_elements"
    );
    assert_eq!(
        key_of("[sfd.table]\nmax_eccentricity_ratio = 1.0\n"),
        "sfd.table.max_eccentricity_ratio"
    );
    assert_eq!(key_of("feed_holes = 40\n"), "sfd.feed_holes");
    assert_eq!(key_of("orbit_radius_m = 1.0\n"), "sfd.orbit_radius_m");
    assert_eq!(key_of("cavitation = \"vapour\"\n"), "sfd.cavitation");
    assert_eq!(key_of("unknown_key = 1\n"), "sfd.unknown_key");
}

#[test]
fn cli_sweep_json_has_the_cases() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args([
            "sfd",
            "--config",
            &format!("{root}/configs/sfd/delgado.toml"),
            "--ratios",
            "1,20,1000",
            "--json",
            "--table-check",
            "50",
        ])
        .output()
        .expect("run touchdown");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let cases = v["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 3);
    let c: Vec<f64> = cases
        .iter()
        .map(|c| c["damping_n_s_m"].as_f64().expect("damping"))
        .collect();
    let m: Vec<f64> = cases
        .iter()
        .map(|c| c["added_mass_kg"].as_f64().expect("mass"))
        .collect();
    // Ratio 1 of an end-sealed damper is the long damper over the whole length (Vance ch. 6).
    let r = D / 2.0;
    let length = 0.06536;
    assert!(rel(c[0], 12.0 * PI * MU * r.powi(3) * length / C.powi(3)) < 0.01);
    assert!(rel(m[0], PI * RHO * r.powi(3) * length / C) < 0.01);
    // Both fall monotonically with the groove's effective clearance.
    assert!(c[0] > c[1] && c[1] > c[2] && m[0] > m[1] && m[1] > m[2]);
    assert!(
        v["table_check"]["max_damping_relative_error"]
            .as_f64()
            .expect("check")
            < 0.01
    );
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["sfd", "--ratios", "1,x"])
        .output()
        .expect("run touchdown");
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn linearized_form_is_exact_at_the_state() {
    let mut cfg = grooved(20.0, 0.0127, 0.0254);
    let pos = [0.5 * C, -0.2 * C];
    let vel = [0.03, 0.04];
    for model in [
        SfdCavitation::FullFilm,
        SfdCavitation::Gumbel,
        SfdCavitation::ActiveSet,
    ] {
        cfg.cavitation = model;
        let mut s = FilmSolver::new(&cfg).expect("solver");
        let f = s.force(pos, vel).expect("force");
        let lin = s.linearized(pos, vel).expect("linearized");
        let scale = f.damping_force_n[0].hypot(f.damping_force_n[1]);
        for k in 0..2 {
            let from_lin = lin.static_force_n[k]
                - lin.damping_n_s_m[k][0] * vel[0]
                - lin.damping_n_s_m[k][1] * vel[1];
            assert!(
                (from_lin - f.damping_force_n[k]).abs() < 1e-9 * scale,
                "{model:?}"
            );
            // Equal supply, end and cavitation pressures (all 0): no offset force.
            assert!(lin.static_force_n[k].abs() < 1e-9 * scale, "{model:?}");
        }
        if model == SfdCavitation::FullFilm {
            let co = s.coefficients(pos).expect("coefficients");
            assert!(rel(co.damping_n_s_m[0][0], lin.damping_n_s_m[0][0]) < 1e-12);
            assert!(rel(co.added_mass_kg[1][1], lin.added_mass_kg[1][1]) < 1e-12);
        } else {
            // Cavitation removes part of the film: less damping than the full film.
            assert!(f.cavitated_area_fraction > 0.1, "{model:?}");
        }
    }
}
