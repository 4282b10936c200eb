//! `touchdown drop`: a drop in the high-fidelity or the reduced model, logged to MCAP.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::{CliError, print_stdout};
use crate::config::overrides::Override;
use crate::config::{BallDynamics, MachineConfig, SupportKind};
use crate::log::drop_log::DropLog;
use crate::sim::offline::{DropModel, run_drop};
use crate::sim::trace::DropSummary;

/// Outer-race support, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SupportArg {
    /// Outer race fixed to ground.
    Fixed,
    /// Outer race on the squirrel cage alone.
    Soft,
    /// Outer race on the squirrel cage in the squeeze film damper.
    Sfd,
}

impl From<SupportArg> for SupportKind {
    fn from(s: SupportArg) -> Self {
        match s {
            SupportArg::Fixed => SupportKind::Fixed,
            SupportArg::Soft => SupportKind::Soft,
            SupportArg::Sfd => SupportKind::Sfd,
        }
    }
}

/// Which model drops the rotor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelArg {
    /// The paper's model: every ball, RK4 at drop.time_step_s.
    HighFidelity,
    /// The reduced real-time model (`touchdown emulate`'s) at rt.rate_hz, from the same start.
    Reduced,
}

impl From<ModelArg> for DropModel {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::HighFidelity => DropModel::HighFidelity,
            ModelArg::Reduced => DropModel::Reduced,
        }
    }
}

/// How the high-fidelity drop moves its balls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BallsArg {
    /// Every ball a body (the paper's model).
    Dynamic,
    /// Every ball massless at the balance of its contacts and centrifugal force, its mass on
    /// the outer race, as the reduced model's ball set.
    QuasiStatic,
}

impl From<BallsArg> for BallDynamics {
    fn from(b: BallsArg) -> Self {
        match b {
            BallsArg::Dynamic => BallDynamics::Dynamic,
            BallsArg::QuasiStatic => BallDynamics::QuasiStatic,
        }
    }
}

/// Arguments of `touchdown drop`.
#[derive(Debug, Args)]
pub struct DropArgs {
    /// Machine configuration (TOML); default: the paper's machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Outer-race support; default: the config's drop.support.
    #[arg(long, value_enum)]
    pub support: Option<SupportArg>,
    /// Squeeze film damper land clearance in mm, overriding sfd.radial_clearance_m.
    #[arg(long, value_name = "C")]
    pub sfd_clearance_mm: Option<f64>,
    /// Leave the film's fluid inertia out.
    #[arg(long)]
    pub no_fluid_inertia: bool,
    /// The model.
    #[arg(long, value_enum, default_value = "high-fidelity")]
    pub model: ModelArg,
    /// The rotor's angle at power loss, in degrees: every unbalance turned by it (the drop
    /// phases of `validate-reduced --phases`).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub phase_deg: f64,
    /// Simulated time after power loss; default: drop.duration_s.
    #[arg(long, value_name = "T")]
    pub duration_s: Option<f64>,
    /// How the high-fidelity model moves its balls; default: drop.balls.
    #[arg(long, value_enum)]
    pub balls: Option<BallsArg>,
    /// RK4 step; default: drop.time_step_s.
    #[arg(long, value_name = "DT")]
    pub time_step_s: Option<f64>,
    /// MCAP log of the run; default: drop-<support>.mcap (drop-<support>-reduced.mcap for the
    /// reduced model) in the current directory.
    #[arg(long, value_name = "RUN.mcap")]
    pub out: Option<PathBuf>,
    /// One JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The JSON summary.
#[derive(Debug, Serialize)]
struct Report<'a> {
    machine: &'a str,
    model: ModelArg,
    phase_deg: f64,
    support: SupportKind,
    fluid_inertia: bool,
    sfd_clearance_mm: Option<f64>,
    balls: BallDynamics,
    log: String,
    #[serde(flatten)]
    summary: &'a DropSummary,
    wall_time_s: f64,
}

/// `--duration-s`, checked.
pub(crate) fn positive_duration(t: f64) -> Result<f64, CliError> {
    if t.is_finite() && t > 0.0 {
        Ok(t)
    } else {
        Err(CliError::Usage {
            option: "--duration-s",
            reason: format!("must be positive, got {t}"),
        })
    }
}

/// The machine of `--config` (default: the paper's) with `--duration-s` applied and validated,
/// and its drop set-up, for the commands that run many drops of it.
pub(crate) fn drops_of(
    path: Option<&std::path::Path>,
    duration_s: Option<f64>,
) -> Result<(MachineConfig, crate::config::DropConfig), CliError> {
    let no_drop = || CliError::Usage {
        option: "--config",
        reason: "the file has no [drop] section".into(),
    };
    let base = MachineConfig::load_or_paper(path)?;
    if base.drop.is_none() {
        return Err(no_drop());
    }
    let overrides = match duration_s {
        Some(t) => vec![Override::new("--duration-s", "drop.duration_s", &t)?],
        None => Vec::new(),
    };
    let config = base.overridden(&overrides)?;
    let drop = config.drop.clone().ok_or_else(no_drop)?;
    Ok((config, drop))
}

/// One drop in `model`, logged to `out`; `on_progress` gets the simulated time of each sample.
/// Returns the summary and the wall time.
pub(crate) fn run_logged(
    config: &MachineConfig,
    options: &crate::config::DropConfig,
    fluid_inertia: bool,
    model: DropModel,
    out: &std::path::Path,
    mut on_progress: impl FnMut(f64),
) -> Result<(DropSummary, f64), CliError> {
    let mut config = config.clone();
    if let Some(sfd) = config.sfd.as_mut() {
        sfd.fluid_inertia = fluid_inertia;
    }
    let mut log = DropLog::create(out, &config, options, fluid_inertia, model)?;
    let started = Instant::now();
    let summary = run_drop(&config, options, model, |sample, events| {
        on_progress(sample.time_s);
        log.record(sample, events)
    })?;
    let wall_time_s = started.elapsed().as_secs_f64();
    log.finish(&summary)?;
    Ok((summary, wall_time_s))
}

/// Runs `touchdown drop`.
pub fn run(args: &DropArgs) -> Result<(), CliError> {
    if let Some(path) = &args.out {
        super::check_output("--out", path)?;
    }
    let base = MachineConfig::load_or_paper(args.config.as_deref())?;
    let Some(drop) = &base.drop else {
        return Err(CliError::Usage {
            option: "--config",
            reason: "the file has no [drop] section".into(),
        });
    };
    let mut overrides = Vec::new();
    if let Some(s) = args.support {
        overrides.push(Override::new(
            "--support",
            "drop.support",
            &SupportKind::from(s),
        )?);
    }
    if let Some(t) = args.duration_s {
        overrides.push(Override::new("--duration-s", "drop.duration_s", &t)?);
    }
    if let Some(b) = args.balls {
        if args.model == ModelArg::Reduced {
            return Err(CliError::Usage {
                option: "--balls",
                reason: "the reduced model's ball set is always quasi-static; --balls sets the high-fidelity model's".into(),
            });
        }
        overrides.push(Override::new(
            "--balls",
            "drop.balls",
            &BallDynamics::from(b),
        )?);
    }
    if let Some(dt) = args.time_step_s {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1e-4) {
            return Err(CliError::Usage {
                option: "--time-step-s",
                reason: format!("must be in (0, 1e-4], got {dt}"),
            });
        }
        overrides.push(Override::new("--time-step-s", "drop.time_step_s", &dt)?);
        overrides.push(Override::new(
            "--time-step-s",
            "drop.output_interval_s",
            &drop.output_interval_s.max(dt),
        )?);
    }
    if let Some(c) = args.sfd_clearance_mm {
        if base.sfd.is_none() {
            return Err(CliError::Usage {
                option: "--sfd-clearance-mm",
                reason: "the configuration has no [sfd] section".into(),
            });
        }
        overrides.push(Override::new(
            "--sfd-clearance-mm",
            "sfd.radial_clearance_m",
            &(c * 1e-3),
        )?);
    }
    let mut config = base.overridden(&overrides)?;
    let options = config.drop.clone().ok_or(CliError::Usage {
        option: "--config",
        reason: "the file has no [drop] section".into(),
    })?;
    if !args.phase_deg.is_finite() {
        return Err(CliError::Usage {
            option: "--phase-deg",
            reason: format!("must be finite, got {}", args.phase_deg),
        });
    }
    config.rotor.turn_unbalances(args.phase_deg);
    if options.support == SupportKind::Sfd && config.sfd.is_none() {
        return Err(CliError::Usage {
            option: "--support",
            reason: "sfd needs an [sfd] section in the configuration".into(),
        });
    }
    let fluid_inertia =
        !args.no_fluid_inertia && config.sfd.as_ref().is_none_or(|s| s.fluid_inertia);
    let support_name = options.support.name();
    let model = DropModel::from(args.model);
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(match model {
            DropModel::HighFidelity => format!("drop-{support_name}.mcap"),
            DropModel::Reduced => format!("drop-{support_name}-reduced.mcap"),
        })
    });
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new((options.duration_s * 1e3).round() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} drop [{bar:40}] {pos}/{len} ms simulated, {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let on_progress = |t: f64| {
        if let Some(bar) = &progress {
            bar.set_position((t * 1e3) as u64);
        }
    };
    let (summary, wall_time_s) =
        run_logged(&config, &options, fluid_inertia, model, &out, on_progress)?;
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }

    let sfd_clearance_mm = (options.support == SupportKind::Sfd)
        .then(|| config.sfd.as_ref().map(|s| s.radial_clearance_m * 1e3))
        .flatten();
    if args.json {
        let report = Report {
            machine: &config.name,
            model: args.model,
            phase_deg: args.phase_deg,
            support: options.support,
            fluid_inertia,
            sfd_clearance_mm,
            balls: options.balls,
            log: out.display().to_string(),
            summary: &summary,
            wall_time_s,
        };
        let mut s =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        return print_stdout(&s);
    }
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {} drop at {:.0} rpm, support {support_name}, rotor angle at power loss {} deg",
        config.name,
        model.name(),
        config.rotor.drop_speed_rpm,
        args.phase_deg
    );
    if model == DropModel::HighFidelity && options.balls == BallDynamics::QuasiStatic {
        let _ = writeln!(t, "balls quasi-static, their mass on the outer race");
    }
    if let Some(c) = sfd_clearance_mm {
        let _ = writeln!(
            t,
            "damper clearance {c:.4} mm, fluid inertia {}",
            if fluid_inertia { "on" } else { "off" }
        );
    }
    let _ = writeln!(
        t,
        "simulated {:.3} s in {:.1} s ({} steps of {:.2e} s)",
        summary.sim_time_s,
        wall_time_s,
        summary.steps,
        model.step_s(&config, &options)
    );
    let _ = writeln!(
        t,
        "max penetration       {:>10.2} um",
        summary.max_penetration_um
    );
    let _ = writeln!(
        t,
        "max contact force     {:>10.1} N",
        summary.max_contact_force_n
    );
    let w = &summary.windows;
    let _ = writeln!(
        t,
        "  impact / spin-up / sustained {:.0} / {:.0} / {:.0} N (largest at {:.3} s)",
        w.impact_max_contact_force_n,
        w.spin_up_max_contact_force_n,
        w.sustained_max_contact_force_n,
        summary.max_contact_force_at_s
    );
    match summary.drops_to_failure {
        Some(life) => {
            let [impact, spin_up, sustained] = w
                .damage_per_drop
                .map(|d| 100.0 * d / w.damage_unsplit_per_drop);
            let _ = writeln!(t, "drops to failure      {life:>10.1}");
            let _ = writeln!(
                t,
                "  damage impact / spin-up / sustained {impact:.1} / {spin_up:.1} / {sustained:.1} %"
            );
        }
        None => {
            let _ = writeln!(t, "drops to failure            none (no damage)");
        }
    }
    let _ = writeln!(t, "backward whirl        {:>10}", summary.backward_whirl);
    let _ = writeln!(t, "whirl ratio           {:>10.4}", summary.whirl_ratio);
    let _ = writeln!(
        t,
        "final spin speed      {:>10.0} rpm",
        summary.final_spin_speed_rpm
    );
    let _ = writeln!(t, "log                   {}", out.display());
    print_stdout(&t)
}
