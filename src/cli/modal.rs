//! `touchdown modal`.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use super::{CliError, print_stdout};
use crate::config::{MachineConfig, Source};
use crate::model::rotor::{LinearSupports, Rotor};
use crate::model::rpm_to_rad_s;
use crate::plot::{Chart, Mark, Series};
use crate::sim::modal::{Campbell, CriticalSpeed, ModalModel, Mode, Whirl};

/// Arguments of `touchdown modal`.
#[derive(Debug, Args)]
pub struct ModalArgs {
    /// Machine configuration (TOML); default: the paper's machine, configs/paper.toml.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Spin speed of the modal solve; default: the config's rotor.drop_speed_rpm.
    #[arg(long, value_name = "S")]
    pub speed_rpm: Option<f64>,
    /// Number of modes to report.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub modes: usize,
    /// Search critical speeds up to this speed; default: 3 x drop speed (or the Campbell end).
    #[arg(long, value_name = "S")]
    pub max_speed_rpm: Option<f64>,
    /// Print a Campbell table over FROM:TO:STEP rpm instead of the modes at one speed.
    #[arg(long, value_name = "FROM:TO:STEP")]
    pub campbell: Option<String>,
    /// Draw the Campbell diagram to a PNG (over --campbell, or 0 to 1.5 x drop speed).
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// One JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The JSON report of one speed.
#[derive(Debug, Serialize)]
struct ModalReport<'a> {
    machine: &'a str,
    config: String,
    speed_rpm: f64,
    natural_frequencies_hz: Vec<f64>,
    modes: &'a [Mode],
    /// Forward synchronous critical speeds, ascending.
    critical_speeds_rpm: Vec<f64>,
    /// Every synchronous crossing, forward and backward, ascending.
    critical_speeds: &'a [CriticalSpeed],
    critical_speed_search_max_rpm: f64,
}

fn parse_sweep(spec: &str) -> Result<Vec<f64>, CliError> {
    let bad = |reason: String| CliError::Usage {
        option: "--campbell",
        reason,
    };
    let parts: Vec<&str> = spec.split(':').collect();
    let [from, to, step] = parts.as_slice() else {
        return Err(bad(format!("expected FROM:TO:STEP in rpm, got '{spec}'")));
    };
    let num = |name: &str, s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| bad(format!("{name} '{s}' is not a number")))
    };
    let (from, to, step) = (num("FROM", from)?, num("TO", to)?, num("STEP", step)?);
    if !(from.is_finite() && to.is_finite() && from >= 0.0 && to > from) {
        return Err(bad(format!("need 0 <= FROM < TO, got {from}:{to}")));
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(bad(format!("STEP must be positive, got {step}")));
    }
    let count = ((to - from) / step + 1e-9).floor() as usize + 1;
    if count > 100_000 {
        return Err(bad(format!("{count} speeds is too many (at most 100000)")));
    }
    Ok((0..count).map(|i| from + step * i as f64).collect())
}

/// Runs `touchdown modal`.
pub fn run(args: &ModalArgs) -> Result<(), CliError> {
    if let Some(path) = &args.plot {
        super::check_output("--plot", path)?;
    }
    let config = MachineConfig::load_or_paper(args.config.as_deref())?;
    let source = args.config.clone().map_or(Source::BuiltIn, Source::File);
    let rotor = Rotor::from_config(&config.rotor);
    let supports = LinearSupports::from_config(&rotor, &config.rotor);
    let model = ModalModel::new(&rotor, &supports)?;
    let drop_rpm = config.rotor.drop_speed_rpm;

    if let Some(s) = args.speed_rpm
        && !(s.is_finite() && s >= 0.0)
    {
        return Err(CliError::Usage {
            option: "--speed-rpm",
            reason: format!("must be zero or positive, got {s}"),
        });
    }
    if args.modes == 0 {
        return Err(CliError::Usage {
            option: "--modes",
            reason: "must be at least 1".into(),
        });
    }
    let sweep = args.campbell.as_deref().map(parse_sweep).transpose()?;
    let campbell_end = sweep
        .as_ref()
        .and_then(|s| s.last().copied())
        .unwrap_or(0.0);
    let max_rpm = args
        .max_speed_rpm
        .unwrap_or((3.0 * drop_rpm).max(campbell_end));
    if !(max_rpm.is_finite() && max_rpm > 0.0) {
        return Err(CliError::Usage {
            option: "--max-speed-rpm",
            reason: format!("must be positive, got {max_rpm}"),
        });
    }
    // The critical-speed search solves the modes at 241 speeds: only the outputs that show
    // critical speeds (the single-speed report and the diagram) pay for it.
    let criticals = || model.critical_speeds(rpm_to_rad_s(max_rpm), 240);

    if let Some(path) = &args.plot {
        let speeds = match &sweep {
            Some(s) => s.clone(),
            None => (0..=60).map(|i| 1.5 * drop_rpm * i as f64 / 60.0).collect(),
        };
        let campbell = model.campbell(&speeds, args.modes)?;
        campbell_chart(&config.name, &campbell, &criticals()?).draw_png(path, 1100, 750)?;
        eprintln!("touchdown: wrote Campbell diagram {}", path.display());
    }

    if let Some(speeds) = &sweep {
        let campbell = model.campbell(speeds, args.modes)?;
        let text = if args.json {
            json_line(&campbell)
        } else {
            campbell_csv(&campbell, args.modes)
        };
        return print_stdout(&text);
    }

    let criticals = criticals()?;
    let speed_rpm = args.speed_rpm.unwrap_or(drop_rpm);
    let modes: Vec<Mode> = model
        .modes(rpm_to_rad_s(speed_rpm))?
        .into_iter()
        .take(args.modes)
        .collect();
    let forward: Vec<f64> = criticals
        .iter()
        .filter(|c| c.whirl == Whirl::Forward)
        .map(|c| c.speed_rpm)
        .collect();
    if args.json {
        let report = ModalReport {
            machine: &config.name,
            config: source.to_string(),
            speed_rpm,
            natural_frequencies_hz: modes.iter().map(|m| m.frequency_hz).collect(),
            modes: &modes,
            critical_speeds_rpm: forward,
            critical_speeds: &criticals,
            critical_speed_search_max_rpm: max_rpm,
        };
        return print_stdout(&json_line(&report));
    }
    let mut t = String::new();
    let _ = writeln!(t, "{} ({source})", config.name);
    let _ = writeln!(
        t,
        "rotor: {} nodes, {} elements, {:.3} m, {:.2} kg, polar inertia {:.4} kg m^2; {} linear supports",
        rotor.node_count(),
        rotor.elements.len(),
        config.rotor.length_m(),
        rotor.mass_kg(),
        rotor.polar_inertia_kg_m2(),
        config.rotor.supports.len()
    );
    let _ = writeln!(t, "\nmodes at {speed_rpm:.0} rpm:");
    let _ = writeln!(
        t,
        "{:>4} {:>12} {:>12} {:>10} {:>9}",
        "mode", "freq_hz", "freq_rad_s", "damping", "whirl"
    );
    for (i, m) in modes.iter().enumerate() {
        let _ = writeln!(
            t,
            "{:>4} {:>12.3} {:>12.3} {:>10.5} {:>9}",
            i + 1,
            m.frequency_hz,
            m.damped_frequency_rad_s,
            // Solver round-off gives |ζ| ~ 1e-7 for undamped systems; print it as zero.
            if m.damping_ratio.abs() < 5e-6 {
                0.0
            } else {
                m.damping_ratio
            },
            m.whirl.label()
        );
    }
    let _ = writeln!(t, "\nsynchronous critical speeds up to {max_rpm:.0} rpm:");
    if criticals.is_empty() {
        let _ = writeln!(t, "  none");
    }
    for c in &criticals {
        let _ = writeln!(
            t,
            "  {:>10.1} rpm  {:>8.2} Hz  {}",
            c.speed_rpm,
            c.speed_rpm / 60.0,
            c.whirl.label()
        );
    }
    print_stdout(&t)
}

fn json_line<T: Serialize>(value: &T) -> String {
    // Serializing plain structs of numbers and strings cannot fail.
    let mut s = serde_json::to_string(value).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
    s.push('\n');
    s
}

fn campbell_csv(c: &Campbell, mode_count: usize) -> String {
    let mut t = String::from("speed_rpm");
    for k in 1..=mode_count {
        let _ = write!(t, ",mode_{k}_hz,mode_{k}_whirl");
    }
    t.push('\n');
    for (speed, modes) in c.speeds_rpm.iter().zip(&c.modes) {
        let _ = write!(t, "{speed}");
        for k in 0..mode_count {
            match modes.get(k) {
                Some(m) => {
                    let _ = write!(t, ",{:.6},{}", m.frequency_hz, m.whirl.label());
                }
                None => t.push_str(",,"),
            }
        }
        t.push('\n');
    }
    t
}

fn campbell_chart(name: &str, c: &Campbell, criticals: &[CriticalSpeed]) -> Chart {
    let mode_count = c.modes.iter().map(Vec::len).max().unwrap_or(0);
    let mut series = Vec::new();
    for k in 0..mode_count {
        let line: Vec<(f64, f64)> = c
            .speeds_rpm
            .iter()
            .zip(&c.modes)
            .filter_map(|(s, m)| m.get(k).map(|m| (*s, m.frequency_hz)))
            .collect();
        series.push(Series {
            label: String::new(),
            points: line,
            mark: Mark::Line,
            color: 8,
        });
    }
    for (whirl, color) in [
        (Whirl::Forward, 1),
        (Whirl::Backward, 0),
        (Whirl::Planar, 2),
    ] {
        let pts: Vec<(f64, f64)> = c
            .speeds_rpm
            .iter()
            .zip(&c.modes)
            .flat_map(|(s, m)| {
                m.iter()
                    .filter(|m| m.whirl == whirl)
                    .map(|m| (*s, m.frequency_hz))
            })
            .collect();
        if !pts.is_empty() {
            series.push(Series {
                label: format!("{} whirl", whirl.label()),
                points: pts,
                mark: Mark::Dots,
                color,
            });
        }
    }
    let (lo, hi) = (
        c.speeds_rpm.first().copied().unwrap_or(0.0),
        c.speeds_rpm.last().copied().unwrap_or(1.0),
    );
    series.push(Series {
        label: "1x spin".into(),
        points: vec![(lo, lo / 60.0), (hi, hi / 60.0)],
        mark: Mark::Reference,
        color: 0,
    });
    let shown: Vec<(f64, f64)> = criticals
        .iter()
        .filter(|k| k.speed_rpm <= hi)
        .map(|k| (k.speed_rpm, k.speed_rpm / 60.0))
        .collect();
    if !shown.is_empty() {
        series.push(Series {
            label: "critical speeds".into(),
            points: shown,
            mark: Mark::Circles,
            color: 3,
        });
    }
    let y_max = c
        .modes
        .iter()
        .flatten()
        .map(|m| m.frequency_hz)
        .fold(hi / 60.0, f64::max)
        * 1.05;
    Chart {
        title: format!("Campbell diagram: {name}"),
        x_label: "spin speed (rpm)".into(),
        y_label: "damped natural frequency (Hz)".into(),
        series,
        x_range: Some((lo, hi)),
        y_range: Some((0.0, y_max)),
    }
}
