//! The sweep plan: a base machine, fixed settings, parameter axes, the model, what each case
//! keeps and the Slurm resources; validated and expanded into cases before anything runs.
//!
//! ```toml
//! name = "clearance"                 # optional; default: the file's stem
//! base = "../paper.toml"             # machine configuration, relative to this file; "paper": built in
//! model = "high_fidelity"            # or "reduced" (the real-time model)
//! keep_mcap = false                  # also keep each case's MCAP log (its first angle's drop)
//! angles = 8                         # drops per case at rotor angles over a turn (default 1)
//!
//! [set]                              # fixed settings of every case
//! "drop.support" = "sfd"
//!
//! [[axes]]                           # a list of values
//! path = "sfd.radial_clearance_m"
//! values = [0.127e-3, 0.254e-3]
//!
//! [[axes]]                           # evenly spaced, ends included; scale = "log" for geometric
//! path = "auxiliary_bearing.dynamic_friction"
//! range = { from = 0.2, to = 0.4, count = 3 }
//!
//! [[axes]]                           # Monte Carlo: one value per sample
//! path = "rotor.unbalances[0].magnitude_kg_m"
//! random = { min = 1e-5, max = 1e-4, distribution = "log_uniform" }
//!
//! [monte_carlo]
//! samples = 16
//! seed = 7
//!
//! [slurm]
//! cpus_per_task = 1
//! mem = "2G"
//! time = "00:30:00"
//! max_running = 8
//! ```
//!
//! Cases: the product of the list and range axes (the first axis varies slowest), each crossed
//! with every Monte-Carlo sample (innermost). Sample `s` draws its values from one SplitMix64
//! stream seeded with `seed`, `s` after `s − 1`, the random axes in plan order; `uniform` is
//! `min + (max − min) u`, `log_uniform` is `exp(ln min + (ln max − ln min) u)` with `u` in [0, 1).
//! Every path is checked by applying it to the base configuration and validating the result,
//! every value of every list or range axis alone, then every case whole.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::SweepError;
use crate::config::overrides::{self, Override, OverrideError};
use crate::config::path::ParamPath;
use crate::config::{ConfigError, MachineConfig, Source, parse_toml};
use crate::rng::SplitMix64;
use crate::sim::offline::DropModel;

/// Version tag of a case definition; part of its hash.
pub const CASE_DEFINITION: &str = "touchdown-sweep-case/2";

/// Most cases a plan may expand to.
pub const MAX_CASES: usize = 1_000_000;

/// How an axis gives its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisKind {
    /// A list.
    Values,
    /// Evenly (or geometrically) spaced between two ends.
    Range,
    /// Seeded random samples (Monte Carlo).
    Random,
}

/// Spacing of a range axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Scale {
    #[default]
    Linear,
    Log,
}

/// Distribution of a random axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Distribution {
    #[default]
    Uniform,
    LogUniform,
}

fn one_angle() -> usize {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    name: Option<String>,
    base: String,
    #[serde(default)]
    model: DropModel,
    #[serde(default)]
    keep_mcap: bool,
    #[serde(default = "one_angle")]
    angles: usize,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    axes: Vec<AxisFile>,
    monte_carlo: Option<MonteCarloFile>,
    #[serde(default)]
    slurm: SlurmOptions,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    path: String,
    values: Option<Vec<toml::Value>>,
    range: Option<RangeFile>,
    random: Option<RandomFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeFile {
    from: toml::Value,
    to: toml::Value,
    count: usize,
    #[serde(default)]
    scale: Scale,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RandomFile {
    min: f64,
    max: f64,
    #[serde(default)]
    distribution: Distribution,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MonteCarloFile {
    samples: usize,
    seed: u64,
}

/// The `[slurm]` table: the resources of each array task.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmOptions {
    /// `--cpus-per-task` (a case is one thread; more only helps a chunk's neighbours).
    pub cpus_per_task: u32,
    /// `--mem`, e.g. `"2G"`; the cluster's default when absent.
    pub mem: Option<String>,
    /// `--time` of one task, e.g. `"00:30:00"`; the partition's default when absent.
    pub time: Option<String>,
    /// `--partition`; the default partition when absent.
    pub partition: Option<String>,
    /// At most this many tasks at once (`--array=...%M`).
    pub max_running: Option<u32>,
    /// `--job-name`; default `touchdown-<sweep name>`.
    pub job_name: Option<String>,
    /// Further sbatch options, one per `#SBATCH` line, e.g. `"--account=rotordyn"`.
    pub extra: Vec<String>,
}

impl Default for SlurmOptions {
    fn default() -> Self {
        Self {
            cpus_per_task: 1,
            mem: None,
            time: None,
            partition: None,
            max_running: None,
            job_name: None,
            extra: Vec::new(),
        }
    }
}

/// One parameter axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The dotted parameter path.
    pub path: String,
    /// Where its values come from.
    pub kind: AxisKind,
    /// The values of a list or range axis in order; a random axis's value for each sample.
    pub values: Vec<toml::Value>,
}

/// One case of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Position in the case list, from 0.
    pub index: usize,
    /// The swept parameters' values, in the plan's axis order.
    pub parameters: Vec<(String, serde_json::Value)>,
    /// The machine configuration of this case, validated.
    pub config: MachineConfig,
    /// Identity of the case definition (model, parameters, resolved configuration): 16 hex
    /// digits of FNV-1a 64.
    pub hash: String,
}

impl Case {
    /// `path = value, ...` for messages.
    pub fn parameters_text(&self) -> String {
        parameters_text(&self.parameters)
    }
}

/// `path = value, ...`.
pub(crate) fn parameters_text(parameters: &[(String, serde_json::Value)]) -> String {
    let mut s = String::new();
    for (i, (path, value)) in parameters.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{path} = {value}");
    }
    s
}

/// A validated plan and its cases.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep's name (file names, the Slurm job name).
    pub name: String,
    /// The plan file.
    pub plan: PathBuf,
    /// The drop model.
    pub model: DropModel,
    /// Whether each case keeps its MCAP log.
    pub keep_mcap: bool,
    /// The rotor angles at power loss each case drops at (its summary is their ensemble:
    /// [`crate::sim::ensemble`]).
    pub angles_deg: Vec<f64>,
    /// The axes, in plan order.
    pub axes: Vec<Axis>,
    /// Monte-Carlo samples per grid point (0: no random axes).
    pub samples: usize,
    /// The Slurm resources.
    pub slurm: SlurmOptions,
    /// The cases, by index.
    pub cases: Vec<Case>,
}

/// The base configuration with `overrides` applied, deserialized and validated
/// ([`overrides::apply`]); on failure, the error naming the plan and the assignment to blame.
fn resolve(
    plan: &Path,
    base: &toml::Value,
    overrides: &[Override],
) -> Result<MachineConfig, SweepError> {
    overrides::apply(base, overrides).map_err(|e| match e {
        OverrideError::UnknownPath {
            origin,
            path,
            reason,
        } => SweepError::UnknownPath {
            plan: plan.to_path_buf(),
            axis: origin,
            path,
            reason,
        },
        OverrideError::BadValue {
            origin,
            path,
            value,
            reason,
        } => SweepError::BadValue {
            plan: plan.to_path_buf(),
            axis: origin,
            path,
            value,
            reason,
        },
        OverrideError::Base { reason } => SweepError::Invalid {
            plan: plan.to_path_buf(),
            key: "base".into(),
            reason,
        },
    })
}

/// A plan's invalid value at `key` of the plan file.
fn invalid(plan: &Path, key: &str, reason: String) -> SweepError {
    SweepError::Invalid {
        plan: plan.to_path_buf(),
        key: key.to_string(),
        reason,
    }
}

/// A random axis: its index and its distribution between `min` and `max`.
type RandomAxis = (usize, f64, f64, Distribution);

/// The plan's name: its `name`, else the file's stem; letters, digits, `-`, `_` or `.`.
fn plan_name(file: &PlanFile, plan: &Path) -> Result<String, SweepError> {
    let name = match &file.name {
        Some(n) => n.clone(),
        None => plan
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
    {
        return Err(invalid(
            plan,
            "name",
            format!("\"{name}\" must be letters, digits, `-`, `_` or `.`"),
        ));
    }
    Ok(name)
}

/// The base machine as a TOML tree, with the sections the plan's model needs.
fn base_tree(file: &PlanFile, plan: &Path) -> Result<toml::Value, SweepError> {
    let base_config = if file.base == "paper" {
        MachineConfig::paper()
    } else {
        let dir = plan.parent().unwrap_or(Path::new(""));
        MachineConfig::load(&dir.join(&file.base))
    }
    .map_err(|cause: ConfigError| SweepError::Base {
        plan: plan.to_path_buf(),
        cause,
    })?;
    for (section, present) in [
        ("drop", base_config.drop.is_some()),
        ("auxiliary_bearing", base_config.auxiliary_bearing.is_some()),
        (
            "amb",
            file.model == DropModel::HighFidelity || base_config.amb.is_some(),
        ),
    ] {
        if !present {
            return Err(invalid(
                plan,
                "base",
                format!("the base configuration has no [{section}] section, which the model needs"),
            ));
        }
    }
    toml::Value::try_from(&base_config)
        .map_err(|e| invalid(plan, "base", format!("cannot be written as TOML: {e}")))
}

/// The base with the plan's fixed settings (`[set]`) applied, each checked alone and all
/// together; and the paths they set, with their origin.
fn fixed_settings(
    file: &PlanFile,
    plan: &Path,
    base: &toml::Value,
) -> Result<(toml::Value, Vec<(String, String)>), SweepError> {
    let mut fixed = Vec::new();
    flatten("", &file.set, &mut fixed);
    let mut paths: Vec<(String, String)> = Vec::new(); // (path, origin)
    let mut fixed_paths = Vec::new();
    for (key, value) in &fixed {
        let p = ParamPath::parse(key).map_err(|r| invalid(plan, "set", r.to_string()))?;
        if has_datetime(value) {
            return Err(invalid(
                plan,
                "set",
                format!("{key}: dates are not parameters"),
            ));
        }
        paths.push((key.clone(), "set".into()));
        fixed_paths.push((p, value.clone()));
    }
    let fixed_assignments: Vec<Override> = fixed_paths
        .iter()
        .map(|(p, v)| Override {
            origin: "set".into(),
            path: p.clone(),
            value: v.clone(),
        })
        .collect();
    for a in &fixed_assignments {
        resolve(plan, base, std::slice::from_ref(a))?;
    }
    resolve(plan, base, &fixed_assignments)?;
    let mut with_fixed = base.clone();
    for a in &fixed_assignments {
        a.path
            .set(&mut with_fixed, a.value.clone())
            .map_err(|r| invalid(plan, "set", r.to_string()))?;
    }
    Ok((with_fixed, paths))
}

/// The plan's axes, each value checked on the base with the fixed settings; their paths with
/// their origins; the random axes.
#[allow(clippy::type_complexity)]
fn parse_axes(
    file: &PlanFile,
    plan: &Path,
    with_fixed: &toml::Value,
    paths: &mut Vec<(String, String)>,
) -> Result<(Vec<Axis>, Vec<(ParamPath, String)>, Vec<RandomAxis>), SweepError> {
    if file.axes.is_empty() {
        return Err(invalid(
            plan,
            "axes",
            "the plan has no [[axes]]: a sweep needs at least one".into(),
        ));
    }
    let mut axes = Vec::new();
    let mut axis_paths = Vec::new();
    let mut random: Vec<RandomAxis> = Vec::new();
    for (i, a) in file.axes.iter().enumerate() {
        let label = format!("axes[{i}]");
        let p = ParamPath::parse(&a.path)
            .map_err(|r| invalid(plan, &format!("{label}.path"), r.to_string()))?;
        if let Some((_, origin)) = paths.iter().find(|(q, _)| q == &a.path) {
            return Err(invalid(
                plan,
                &format!("{label}.path"),
                format!("{} is already set by {origin}", a.path),
            ));
        }
        paths.push((a.path.clone(), label.clone()));
        let empty = || SweepError::EmptyAxis {
            plan: plan.to_path_buf(),
            axis: label.clone(),
            path: a.path.clone(),
        };
        let (kind, values) = match (&a.values, &a.range, &a.random) {
            (Some(v), None, None) => {
                if v.is_empty() {
                    return Err(empty());
                }
                if v.iter().any(has_datetime) {
                    return Err(invalid(
                        plan,
                        &format!("{label}.values"),
                        "dates are not parameters".into(),
                    ));
                }
                (AxisKind::Values, v.clone())
            }
            (None, Some(r), None) => {
                if r.count == 0 {
                    return Err(empty());
                }
                (AxisKind::Range, range_values(plan, &label, r)?)
            }
            (None, None, Some(r)) => {
                let key = format!("{label}.random");
                if !(r.min.is_finite() && r.max.is_finite() && r.min <= r.max) {
                    return Err(invalid(
                        plan,
                        &key,
                        format!("needs finite min <= max, got {} and {}", r.min, r.max),
                    ));
                }
                if r.distribution == Distribution::LogUniform && r.min <= 0.0 {
                    return Err(invalid(
                        plan,
                        &key,
                        format!("log_uniform needs min > 0, got {}", r.min),
                    ));
                }
                random.push((i, r.min, r.max, r.distribution));
                // Checked with its lower end; the cases check every sample.
                (AxisKind::Random, vec![toml::Value::Float(r.min)])
            }
            _ => {
                return Err(invalid(
                    plan,
                    &label,
                    "give exactly one of values, range or random".into(),
                ));
            }
        };
        for v in &values {
            resolve(
                plan,
                with_fixed,
                &[Override {
                    origin: label.clone(),
                    path: p.clone(),
                    value: v.clone(),
                }],
            )?;
        }
        axes.push(Axis {
            path: a.path.clone(),
            kind,
            values,
        });
        axis_paths.push((p, label));
    }
    Ok((axes, axis_paths, random))
}

/// The Monte-Carlo samples of the random axes (`[monte_carlo]`), drawn into their values; the
/// sample count (0 without random axes).
fn sample_random_axes(
    file: &PlanFile,
    plan: &Path,
    axes: &mut [Axis],
    random: &[RandomAxis],
) -> Result<usize, SweepError> {
    let samples = match (&file.monte_carlo, random.is_empty()) {
        (None, true) => 0,
        (Some(_), true) => {
            return Err(invalid(
                plan,
                "monte_carlo",
                "there is no random axis to sample".into(),
            ));
        }
        (None, false) => {
            return Err(invalid(
                plan,
                "monte_carlo",
                format!(
                    "axes[{}] is random: the plan needs [monte_carlo] with samples and seed",
                    random[0].0
                ),
            ));
        }
        (Some(mc), false) => {
            if mc.samples == 0 {
                return Err(invalid(
                    plan,
                    "monte_carlo.samples",
                    "must be at least 1".into(),
                ));
            }
            for &(i, ..) in random {
                axes[i].values.clear();
            }
            let mut rng = SplitMix64::new(mc.seed);
            for _ in 0..mc.samples {
                for &(i, min, max, distribution) in random {
                    let u = rng.next_unit();
                    let x = match distribution {
                        Distribution::Uniform => min + (max - min) * u,
                        Distribution::LogUniform => (min.ln() + (max.ln() - min.ln()) * u).exp(),
                    };
                    axes[i].values.push(toml::Value::Float(x));
                }
            }
            mc.samples
        }
    };
    Ok(samples)
}

/// Every case: the grid of the value and range axes, each combination with every sample of
/// the random axes (the sample innermost), validated.
fn expand_cases(
    plan: &Path,
    drops: Drops,
    with_fixed: &toml::Value,
    axes: &[Axis],
    axis_paths: &[(ParamPath, String)],
    random: &[RandomAxis],
    samples: usize,
) -> Result<Vec<Case>, SweepError> {
    let grid: Vec<usize> = (0..axes.len())
        .filter(|&i| axes[i].kind != AxisKind::Random)
        .collect();
    let count = grid
        .iter()
        .try_fold(samples.max(1), |n, &i| n.checked_mul(axes[i].values.len()))
        .filter(|&n| n <= MAX_CASES)
        .ok_or_else(|| {
            invalid(
                plan,
                "axes",
                format!("the plan expands to more than {MAX_CASES} cases"),
            )
        })?;
    let mut cases = Vec::with_capacity(count);
    for index in 0..count {
        // Mixed radix: the sample innermost, then the last grid axis, ..., the first.
        let mut rest = index;
        let sample = if samples > 0 {
            let s = rest % samples;
            rest /= samples;
            s
        } else {
            0
        };
        let mut pick = vec![0usize; axes.len()];
        for &i in grid.iter().rev() {
            let n = axes[i].values.len();
            pick[i] = rest % n;
            rest /= n;
        }
        for &(i, ..) in random {
            pick[i] = sample;
        }
        let assignments: Vec<Override> = axis_paths
            .iter()
            .zip(axes)
            .zip(&pick)
            .map(|(((p, label), axis), &k)| Override {
                origin: label.clone(),
                path: p.clone(),
                value: axis.values[k].clone(),
            })
            .collect();
        let parameters: Vec<(String, serde_json::Value)> = assignments
            .iter()
            .map(|a| (a.path.to_string(), to_json(&a.value)))
            .collect();
        let config = resolve(plan, with_fixed, &assignments).map_err(|e| {
            let reason = match e {
                SweepError::BadValue { reason, .. } | SweepError::UnknownPath { reason, .. } => {
                    reason
                }
                other => other.to_string(),
            };
            SweepError::BadCase {
                plan: plan.to_path_buf(),
                index,
                parameters: parameters_text(&parameters),
                reason,
            }
        })?;
        let hash = case_hash(drops, &parameters, &config);
        cases.push(Case {
            index,
            parameters,
            config,
            hash,
        });
    }
    Ok(cases)
}

fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten(&key, t, out),
            _ => out.push((key, v.clone())),
        }
    }
}

fn to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

fn has_datetime(v: &toml::Value) -> bool {
    match v {
        toml::Value::Datetime(_) => true,
        toml::Value::Array(a) => a.iter().any(has_datetime),
        toml::Value::Table(t) => t.values().any(has_datetime),
        _ => false,
    }
}

/// A range axis's values. Integer ends whose step is a whole number give integers.
fn range_values(plan: &Path, key: &str, r: &RangeFile) -> Result<Vec<toml::Value>, SweepError> {
    let invalid = |reason: String| SweepError::Invalid {
        plan: plan.to_path_buf(),
        key: format!("{key}.range"),
        reason,
    };
    let number = |v: &toml::Value, end: &str| match v {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(f) if f.is_finite() => Ok(*f),
        other => Err(invalid(format!(
            "{end} must be a finite number, got {other}"
        ))),
    };
    let (from, to) = (number(&r.from, "from")?, number(&r.to, "to")?);
    if r.count == 1 && from != to {
        return Err(invalid(format!(
            "count = 1 needs from = to (got {from} and {to})"
        )));
    }
    if r.scale == Scale::Log && !(from > 0.0 && to > 0.0) {
        return Err(invalid(format!(
            "scale = \"log\" needs positive ends, got {from} and {to}"
        )));
    }
    if let (toml::Value::Integer(a), toml::Value::Integer(b), Scale::Linear) =
        (&r.from, &r.to, r.scale)
    {
        let steps = (r.count as i64 - 1).max(1);
        if (b - a) % steps == 0 {
            let step = (b - a) / steps;
            return Ok((0..r.count as i64)
                .map(|k| toml::Value::Integer(a + k * step))
                .collect());
        }
    }
    let last = (r.count.max(2) - 1) as f64;
    Ok((0..r.count)
        .map(|k| {
            let t = k as f64 / last;
            let x = match r.scale {
                Scale::Linear if k + 1 == r.count => to,
                Scale::Linear => from + (to - from) * t,
                Scale::Log if k + 1 == r.count => to,
                Scale::Log => (from.ln() + (to.ln() - from.ln()) * t).exp(),
            };
            toml::Value::Float(if r.count == 1 { from } else { x })
        })
        .collect())
}

fn check_slurm(plan: &Path, s: &SlurmOptions) -> Result<(), SweepError> {
    let invalid = |key: &str, reason: String| SweepError::Invalid {
        plan: plan.to_path_buf(),
        key: format!("slurm.{key}"),
        reason,
    };
    if s.cpus_per_task == 0 {
        return Err(invalid("cpus_per_task", "must be at least 1".into()));
    }
    if s.max_running == Some(0) {
        return Err(invalid("max_running", "must be at least 1".into()));
    }
    let plain = |key: &str, v: &str, allowed: &dyn Fn(char) -> bool| {
        if v.is_empty() || !v.chars().all(allowed) {
            Err(invalid(
                key,
                format!("\"{v}\" has characters sbatch would not take here"),
            ))
        } else {
            Ok(())
        }
    };
    if let Some(m) = &s.mem {
        plain("mem", m, &|c| c.is_ascii_alphanumeric())?;
    }
    if let Some(t) = &s.time {
        plain("time", t, &|c| c.is_ascii_digit() || c == ':' || c == '-')?;
    }
    let name_char = |c: char| c.is_ascii_alphanumeric() || "-_.,".contains(c);
    if let Some(p) = &s.partition {
        plain("partition", p, &name_char)?;
    }
    if let Some(j) = &s.job_name {
        plain("job_name", j, &name_char)?;
    }
    for (i, e) in s.extra.iter().enumerate() {
        if !e.starts_with("--") || e.chars().any(|c| c.is_control() || c.is_whitespace()) {
            return Err(invalid(
                &format!("extra[{i}]"),
                format!("\"{e}\" must be one sbatch option such as \"--account=name\""),
            ));
        }
    }
    Ok(())
}

impl Sweep {
    /// Reads, validates and expands a plan file.
    pub fn load(plan: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(plan).map_err(|cause| SweepError::Read {
            plan: plan.to_path_buf(),
            cause,
        })?;
        Self::from_toml_str(&text, plan)
    }

    /// Validates and expands plan text; `plan` names it in messages and anchors a relative
    /// `base`.
    pub fn from_toml_str(text: &str, plan: &Path) -> Result<Self, SweepError> {
        let file: PlanFile =
            parse_toml(text, &Source::File(plan.to_path_buf())).map_err(SweepError::Parse)?;
        let name = plan_name(&file, plan)?;
        check_slurm(plan, &file.slurm)?;
        let angles_deg = crate::sim::ensemble::angles_deg(file.angles)
            .map_err(|e| invalid(plan, "angles", e.to_string()))?;
        let base = base_tree(&file, plan)?;
        let (with_fixed, mut paths) = fixed_settings(&file, plan, &base)?;
        let (mut axes, axis_paths, random) = parse_axes(&file, plan, &with_fixed, &mut paths)?;
        let samples = sample_random_axes(&file, plan, &mut axes, &random)?;
        let drops = Drops {
            model: file.model,
            angles_deg: &angles_deg,
        };
        let cases = expand_cases(
            plan,
            drops,
            &with_fixed,
            &axes,
            &axis_paths,
            &random,
            samples,
        )?;
        Ok(Self {
            name,
            plan: plan.to_path_buf(),
            model: file.model,
            keep_mcap: file.keep_mcap,
            angles_deg,
            axes,
            samples,
            slurm: file.slurm,
            cases,
        })
    }

    /// The case at `index`.
    pub fn case(&self, index: usize) -> Result<&Case, SweepError> {
        self.cases.get(index).ok_or(SweepError::NoSuchCase {
            plan: self.plan.clone(),
            index,
            cases: self.cases.len(),
        })
    }
}

/// What every case of a plan drops: the model and the rotor angles.
#[derive(Debug, Clone, Copy)]
struct Drops<'a> {
    model: DropModel,
    angles_deg: &'a [f64],
}

/// The hash of a case definition: FNV-1a 64 of the JSON of the definition tag, the model, the
/// angles, the parameters and the resolved configuration.
fn case_hash(
    drops: Drops,
    parameters: &[(String, serde_json::Value)],
    config: &MachineConfig,
) -> String {
    #[derive(Serialize)]
    struct Definition<'a> {
        definition: &'a str,
        model: DropModel,
        angles_deg: &'a [f64],
        parameters: &'a [(String, serde_json::Value)],
        config: &'a MachineConfig,
    }
    let json = serde_json::to_string(&Definition {
        definition: CASE_DEFINITION,
        model: drops.model,
        angles_deg: drops.angles_deg,
        parameters,
        config,
    })
    .unwrap_or_default();
    format!("{:016x}", super::fnv1a_64(json.as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's machine survives the TOML round trip the parameter paths go through.
    #[test]
    fn machine_config_round_trips_through_a_toml_tree() {
        let paper = MachineConfig::paper().unwrap();
        let tree = toml::Value::try_from(&paper).unwrap();
        let back: MachineConfig = tree.try_into().unwrap();
        assert_eq!(back, paper);
    }

    #[test]
    fn ranges_include_their_ends() {
        let r = RangeFile {
            from: toml::Value::Float(0.1),
            to: toml::Value::Float(0.3),
            count: 3,
            scale: Scale::Linear,
        };
        let v = range_values(Path::new("p.toml"), "axes[0]", &r).unwrap();
        assert_eq!(
            v,
            [
                toml::Value::Float(0.1),
                toml::Value::Float(0.2),
                toml::Value::Float(0.3)
            ]
        );
        let r = RangeFile {
            from: toml::Value::Integer(8),
            to: toml::Value::Integer(12),
            count: 3,
            scale: Scale::Linear,
        };
        let v = range_values(Path::new("p.toml"), "axes[0]", &r).unwrap();
        assert_eq!(
            v,
            [
                toml::Value::Integer(8),
                toml::Value::Integer(10),
                toml::Value::Integer(12)
            ]
        );
        let r = RangeFile {
            from: toml::Value::Float(1e-4),
            to: toml::Value::Float(1e-2),
            count: 3,
            scale: Scale::Log,
        };
        let v = range_values(Path::new("p.toml"), "axes[0]", &r).unwrap();
        let mid = v[1].as_float().unwrap();
        assert!((mid - 1e-3).abs() < 1e-15, "{mid}");
        assert_eq!(v[2], toml::Value::Float(1e-2));
    }
}
