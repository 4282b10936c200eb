//! `touchdown sfd`: force coefficients of the grooved squeeze film damper over a sweep of
//! effective groove clearance ratios (the paper's Fig. 4), and the real-time table's error.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use super::{CliError, print_stdout};
use crate::config::{MachineConfig, SfdConfig, load_sfd_file};
use crate::model::sfd::closed_form::{self, ClosedForm};
use crate::model::sfd::{FilmSolver, OrbitCoefficients, SfdTable, TableCheck};
use crate::plot::{Chart, Mark, Series};

/// Default sweep of effective groove clearance ratios.
const DEFAULT_RATIOS: &[f64] = &[1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0];

/// Arguments of `touchdown sfd`.
#[derive(Debug, Args)]
pub struct SfdArgs {
    /// Machine configuration with an [sfd] section, or a damper-only file holding an optional
    /// `name` and an [sfd] table (e.g. configs/sfd/delgado.toml); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Effective groove clearance ratios to sweep, comma-separated; default
    /// 1,2,3,5,7.5,10,15,20,30,50,100. End grooves follow the sweep unless the config sets
    /// end_groove_clearance_ratio.
    #[arg(long, value_name = "LIST")]
    pub ratios: Option<String>,
    /// One JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw the sweep: damping to FILE.png and added mass to FILE-added-mass.png.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Random states on which the real-time table is compared with direct FE solves (0: skip).
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub table_check: usize,
}

#[derive(Debug, Serialize)]
struct Case {
    groove_clearance_ratio: f64,
    end_groove_clearance_ratio: f64,
    /// Centred direct damping (unit-velocity solves), N·s/m.
    damping_n_s_m: f64,
    /// Centred direct added mass (unit-acceleration solves), kg.
    added_mass_kg: f64,
    damping_matrix_n_s_m: [[f64; 2]; 2],
    added_mass_matrix_kg: [[f64; 2]; 2],
    /// From the configured circular orbit, with the configured cavitation model.
    #[serde(skip_serializing_if = "Option::is_none")]
    orbit: Option<OrbitCoefficients>,
}

#[derive(Debug, Serialize)]
struct Limits {
    /// Closed form for a uniform damper over the whole length (ratio 1, no end grooves):
    /// finite-length formula for open ends, long-damper formula for sealed ends.
    uniform_damper: ClosedForm,
    /// Two isolated open-ended lands (ratio → ∞), finite-length formula.
    lands_alone: ClosedForm,
}

#[derive(Debug, Serialize)]
struct MeshReport {
    nodes: usize,
    unknowns: usize,
    factor_nonzeros: usize,
}

#[derive(Debug, Serialize)]
struct TableReport {
    groove_clearance_ratio: f64,
    max_eccentricity_ratio: f64,
    points: usize,
    /// Nodes of the table's FE mesh ([sfd.table.mesh]).
    mesh_nodes: usize,
    #[serde(flatten)]
    check: TableCheck,
}

#[derive(Debug, Serialize)]
struct Report<'a> {
    damper: &'a str,
    config: String,
    cavitation: crate::config::SfdCavitation,
    fluid_inertia: bool,
    mesh: MeshReport,
    /// Mean wall time of one FE force evaluation (assembly, factorization, solves) at the
    /// configured ratio, µs.
    fe_force_evaluation_us: f64,
    cases: Vec<Case>,
    limits: Limits,
    #[serde(skip_serializing_if = "Option::is_none")]
    table_check: Option<TableReport>,
}

fn parse_ratios(spec: &str) -> Result<Vec<f64>, CliError> {
    let bad = |reason: String| CliError::Usage {
        option: "--ratios",
        reason,
    };
    let mut out = Vec::new();
    for part in spec.split(',') {
        let v: f64 = part
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{}' is not a number", part.trim())))?;
        if !(v.is_finite() && v > 0.0 && v <= 1.0e4) {
            return Err(bad(format!("ratios must be in (0, 1e4], got {v}")));
        }
        out.push(v);
    }
    if out.is_empty() || out.len() > 1000 {
        return Err(bad("give between 1 and 1000 ratios".into()));
    }
    Ok(out)
}

/// Runs `touchdown sfd`.
pub fn run(args: &SfdArgs) -> Result<(), CliError> {
    if let Some(path) = &args.plot {
        super::check_output("--plot", path)?;
    }
    let (name, source, cfg) = match &args.config {
        Some(path) => {
            let (name, cfg) = load_sfd_file(path)?;
            (name, path.display().to_string(), cfg)
        }
        None => {
            let machine = MachineConfig::paper()?;
            let cfg = machine.sfd.ok_or_else(|| CliError::Usage {
                option: "--config",
                reason: "the built-in machine has no [sfd] section".into(),
            })?;
            (machine.name, crate::config::PAPER_SOURCE.to_string(), cfg)
        }
    };
    let ratios = match &args.ratios {
        Some(s) => parse_ratios(s)?,
        None => DEFAULT_RATIOS.to_vec(),
    };
    let mut solver = FilmSolver::new(&cfg)?;
    let mut cases = Vec::with_capacity(ratios.len());
    for &ratio in &ratios {
        let end_ratio = cfg.end_groove_clearance_ratio.unwrap_or(ratio);
        solver.set_clearance_ratios(ratio, end_ratio)?;
        let co = solver.coefficients([0.0, 0.0])?;
        let orbit = match (cfg.orbit_radius_m, cfg.whirl_frequency_hz) {
            (Some(r), Some(f)) => Some(solver.orbit_coefficients(r, f)?),
            _ => None,
        };
        cases.push(Case {
            groove_clearance_ratio: ratio,
            end_groove_clearance_ratio: end_ratio,
            damping_n_s_m: 0.5 * (co.damping_n_s_m[0][0] + co.damping_n_s_m[1][1]),
            added_mass_kg: 0.5 * (co.added_mass_kg[0][0] + co.added_mass_kg[1][1]),
            damping_matrix_n_s_m: co.damping_n_s_m,
            added_mass_matrix_kg: co.added_mass_kg,
            orbit,
        });
    }

    // The configured ratio: timing and the table check.
    solver.set_clearance_ratios(cfg.groove_clearance_ratio, cfg.end_groove_ratio())?;
    let c = cfg.radial_clearance_m;
    let evaluations = 200;
    for _ in 0..20 {
        solver.force([0.1 * c, 0.0], [0.0, c])?;
    }
    let start = Instant::now();
    for k in 0..evaluations {
        let t = 2.0 * PI * k as f64 / evaluations as f64;
        let e = 0.5 * c * (k % 10) as f64 / 10.0;
        solver.force([e * t.cos(), e * t.sin()], [-c * t.sin(), c * t.cos()])?;
    }
    let fe_us = start.elapsed().as_secs_f64() * 1e6 / evaluations as f64;
    let table_check = if args.table_check > 0 {
        let (table, mut table_solver) = SfdTable::from_config(&cfg)?;
        let check = table.check(&mut table_solver, args.table_check, 1)?;
        Some(TableReport {
            groove_clearance_ratio: cfg.groove_clearance_ratio,
            max_eccentricity_ratio: cfg.table.max_eccentricity_ratio,
            points: cfg.table.points,
            mesh_nodes: table_solver.mesh().node_count(),
            check,
        })
    } else {
        None
    };
    let limits = Limits {
        uniform_damper: closed_form::uniform_damper(&cfg),
        lands_alone: closed_form::lands_alone(&cfg),
    };
    let report = Report {
        damper: &name,
        config: source,
        cavitation: cfg.cavitation,
        fluid_inertia: cfg.fluid_inertia,
        mesh: MeshReport {
            nodes: solver.mesh().node_count(),
            unknowns: solver.unknowns(),
            factor_nonzeros: solver.factor_nonzeros(),
        },
        fe_force_evaluation_us: fe_us,
        cases,
        limits,
        table_check,
    };

    if let Some(path) = &args.plot {
        let (damping, mass) = sweep_charts(&report);
        damping.draw_png(path, 1000, 700)?;
        let mass_path = added_mass_path(path);
        mass.draw_png(&mass_path, 1000, 700)?;
        eprintln!(
            "touchdown: wrote {} and {}",
            path.display(),
            mass_path.display()
        );
    }

    if args.json {
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        return print_stdout(&s);
    }
    print_stdout(&text_report(&report, &cfg))
}

fn added_mass_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sfd".into());
    path.with_file_name(format!("{stem}-added-mass.png"))
}

fn text_report(r: &Report<'_>, cfg: &SfdConfig) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{} ({})", r.damper, r.config);
    let _ = writeln!(
        t,
        "damper: D {:.1} mm, L {:.2} mm (lands 2 x {:.2}, groove {:.2}, end grooves 2 x {:.2}), c {:.3} mm, mu {} Pa s, rho {} kg/m^3, ends {}, cavitation {}, fluid inertia {}",
        cfg.diameter_m * 1e3,
        cfg.length_m * 1e3,
        cfg.land_length_m() * 1e3,
        cfg.groove_length_m * 1e3,
        cfg.end_groove_length_m * 1e3,
        cfg.radial_clearance_m * 1e3,
        cfg.viscosity_pa_s,
        cfg.density_kg_m3,
        config_name(&cfg.end_condition),
        config_name(&r.cavitation),
        r.fluid_inertia
    );
    let _ = writeln!(
        t,
        "mesh: {} nodes, {} unknowns, {} factor nonzeros; one FE force evaluation {:.1} us",
        r.mesh.nodes, r.mesh.unknowns, r.mesh.factor_nonzeros, r.fe_force_evaluation_us
    );
    let _ = writeln!(
        t,
        "\n{:>8} {:>8} {:>14} {:>14} {:>16} {:>16}",
        "ratio", "end", "C_N_s_m", "M_kg", "orbit_C_N_s_m", "orbit_M_kg"
    );
    for c in &r.cases {
        let (oc, om) = c.orbit.map_or((String::from("-"), String::from("-")), |o| {
            (
                format!("{:.5e}", o.damping_n_s_m),
                format!("{:.5e}", o.added_mass_kg),
            )
        });
        let _ = writeln!(
            t,
            "{:>8} {:>8} {:>14.5e} {:>14.5e} {:>16} {:>16}",
            c.groove_clearance_ratio,
            c.end_groove_clearance_ratio,
            c.damping_n_s_m,
            c.added_mass_kg,
            oc,
            om
        );
    }
    let _ = writeln!(
        t,
        "\nclosed forms: uniform damper C {:.5e} N s/m, M {:.5e} kg; lands alone C {:.5e} N s/m, M {:.5e} kg",
        r.limits.uniform_damper.damping_n_s_m,
        r.limits.uniform_damper.added_mass_kg,
        r.limits.lands_alone.damping_n_s_m,
        r.limits.lands_alone.added_mass_kg
    );
    if let Some(tc) = &r.table_check {
        let _ = writeln!(
            t,
            "table check (ratio {}, eps 0..{}, {} points, {}-node table mesh, {} random states): max error damping {:.3}%, inertia {:.3}%, rms damping {:.4}%",
            tc.groove_clearance_ratio,
            tc.max_eccentricity_ratio,
            tc.points,
            tc.mesh_nodes,
            tc.check.samples,
            100.0 * tc.check.max_damping_relative_error,
            100.0 * tc.check.max_inertia_relative_error,
            100.0 * tc.check.rms_damping_relative_error
        );
    }
    t
}

fn sweep_charts(r: &Report<'_>) -> (Chart, Chart) {
    let chart = |title: &str,
                 y_label: &str,
                 pick: &dyn Fn(&Case) -> f64,
                 orbit: &dyn Fn(&OrbitCoefficients) -> f64,
                 limit: &dyn Fn(&ClosedForm) -> f64| {
        let mut series = vec![Series {
            label: "centred (unit velocity / acceleration)".into(),
            points: r
                .cases
                .iter()
                .map(|c| (c.groove_clearance_ratio, pick(c)))
                .collect(),
            mark: Mark::Line,
            color: 1,
        }];
        series.push(Series {
            label: String::new(),
            points: series[0].points.clone(),
            mark: Mark::Dots,
            color: 1,
        });
        let orbit_points: Vec<(f64, f64)> = r
            .cases
            .iter()
            .filter_map(|c| {
                c.orbit
                    .as_ref()
                    .map(|o| (c.groove_clearance_ratio, orbit(o)))
            })
            .collect();
        if let Some(o) = r.cases.iter().find_map(|c| c.orbit) {
            series.push(Series {
                label: format!(
                    "circular orbit {:.1} um at {} Hz",
                    o.orbit_radius_m * 1e6,
                    o.whirl_frequency_hz
                ),
                points: orbit_points,
                mark: Mark::Circles,
                color: 3,
            });
        }
        let x_max = r
            .cases
            .iter()
            .map(|c| c.groove_clearance_ratio)
            .fold(0.0_f64, f64::max);
        let x_min = r
            .cases
            .iter()
            .map(|c| c.groove_clearance_ratio)
            .fold(f64::INFINITY, f64::min)
            .min(1.0);
        series.push(Series {
            label: "closed forms: uniform damper (ratio 1), lands alone (ratio -> inf)".into(),
            points: vec![
                (x_min, limit(&r.limits.uniform_damper)),
                (x_max, limit(&r.limits.uniform_damper)),
            ],
            mark: Mark::Reference,
            color: 0,
        });
        series.push(Series {
            label: String::new(),
            points: vec![
                (x_min, limit(&r.limits.lands_alone)),
                (x_max, limit(&r.limits.lands_alone)),
            ],
            mark: Mark::Reference,
            color: 0,
        });
        let y_max = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .fold(0.0_f64, f64::max)
            * 1.08;
        Chart {
            title: title.into(),
            x_label: "effective groove clearance / land clearance".into(),
            y_label: y_label.into(),
            series,
            x_range: Some((0.0, x_max * 1.03)),
            y_range: Some((0.0, if y_max > 0.0 { y_max } else { 1.0 })),
        }
    };
    (
        chart(
            "Fig. 4a: SFD damping vs effective groove clearance ratio",
            "damping coefficient (N s/m)",
            &|c| c.damping_n_s_m,
            &|o| o.damping_n_s_m,
            &|l| l.damping_n_s_m,
        ),
        chart(
            "Fig. 4b: SFD added mass vs effective groove clearance ratio",
            "added mass (kg)",
            &|c| c.added_mass_kg,
            &|o| o.added_mass_kg,
            &|l| l.added_mass_kg,
        ),
    )
}

/// A config enum as it is spelled in the TOML file (`open`, `full_film`).
fn config_name<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}
