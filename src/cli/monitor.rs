//! `touchdown monitor`: a running emulator's state, live, from another process over shared
//! memory.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Args;
use serde::Serialize;

use super::{CliError, print_stdout};
use crate::emulator::record::{StateSample, flags};
use crate::runtime::shm::{ShmError, StateSubscriber};
use crate::sim::reduced::BEARINGS;

/// Sleep between polls. At 1 kHz a poll drains a couple of samples; the subscriber buffer holds
/// a second's worth, so a late wake-up loses nothing, and 500 wake-ups/s cost little CPU.
const POLL_PERIOD: Duration = Duration::from_millis(2);

/// Redraw period of the live view (5 Hz).
const DISPLAY_PERIOD: Duration = Duration::from_millis(200);

/// Arguments of `touchdown monitor`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Emulator instance to watch (its service is touchdown/<NAME>/state).
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub instance: String,
    /// Stop after this many samples.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Stop when nothing arrives for this long (an error if nothing arrived at all).
    #[arg(long, value_name = "T")]
    pub timeout_s: Option<f64>,
    /// No live view; one JSON object on stdout at the end.
    #[arg(long)]
    pub json: bool,
}

/// What was received, for the final report.
#[derive(Debug, Default)]
struct Tally {
    received: u64,
    first_step: Option<u64>,
    last: Option<StateSample>,
    /// How often each step stride (this step minus the previous one) occurred.
    strides: BTreeMap<i128, u64>,
    /// Every step received (kept only for `--json`).
    steps: Option<Vec<u64>>,
}

impl Tally {
    fn push(&mut self, s: StateSample) {
        self.received += 1;
        self.first_step.get_or_insert(s.step);
        if let Some(prev) = self.last {
            *self
                .strides
                .entry(i128::from(s.step) - i128::from(prev.step))
                .or_default() += 1;
        }
        if let Some(steps) = &mut self.steps {
            steps.push(s.step);
        }
        self.last = Some(s);
    }

    /// The step stride seen most often (the publisher's decimation); 0 before two samples.
    fn decimation(&self) -> i128 {
        self.strides
            .iter()
            .max_by_key(|&(stride, n)| (*n, std::cmp::Reverse(*stride)))
            .map_or(0, |(stride, _)| *stride)
    }

    /// Strides other than the decimation, and the samples missing in them: a jump of k
    /// decimations misses k - 1; a repeat or a step backwards (a restart) misses none.
    fn gaps(&self) -> (u64, u64) {
        let d = self.decimation();
        let mut gaps = 0;
        let mut missing = 0;
        for (&stride, &n) in &self.strides {
            if stride != d {
                gaps += n;
                if d > 0 && stride > d {
                    missing += n * u64::try_from((stride - 1) / d).unwrap_or(u64::MAX);
                }
            }
        }
        (gaps, missing)
    }
}

/// The JSON report.
#[derive(Debug, Serialize)]
struct Report<'a> {
    instance: &'a str,
    service: &'a str,
    received: u64,
    first_step: Option<u64>,
    last_step: Option<u64>,
    gaps: u64,
    missing_steps: u64,
    decimation: i128,
    steps: &'a [u64],
    last_sample: Option<&'a StateSample>,
}

/// `--count` and `--timeout-s`, checked.
fn limits(args: &MonitorArgs) -> Result<(Option<u64>, Option<Duration>), CliError> {
    if args.count == Some(0) {
        return Err(CliError::Usage {
            option: "--count",
            reason: "must be at least 1".into(),
        });
    }
    let timeout = args
        .timeout_s
        .map(|t| {
            Duration::try_from_secs_f64(t)
                .ok()
                .filter(|d| !d.is_zero())
                .ok_or_else(|| CliError::Usage {
                    option: "--timeout-s",
                    reason: format!("must be positive, got {t}"),
                })
        })
        .transpose()?;
    Ok((args.count, timeout))
}

/// The live view of the latest sample.
fn render(service: &str, tally: &Tally, rate_hz: f64, publishers: usize) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{service}: {publishers} publisher(s), {} samples, {rate_hz:.0} samples/s",
        tally.received
    );
    let Some(s) = &tally.last else {
        let _ = writeln!(t, "waiting for samples...");
        return t;
    };
    let (gaps, missing) = tally.gaps();
    let _ = writeln!(
        t,
        "step {}  (stride {}, {gaps} gaps, {missing} missing)",
        s.step,
        tally.decimation()
    );
    let _ = writeln!(t, "sim time     {:>12.4} s", s.sim_time_s);
    let _ = writeln!(
        t,
        "spin speed   {:>12.0} rpm",
        s.spin_speed_rad_s * 60.0 / std::f64::consts::TAU
    );
    let _ = writeln!(
        t,
        "bus voltage  {:>12.1} V  power-good {}",
        s.bus_voltage_v,
        yes_no(s.flags & flags::POWER_GOOD != 0)
    );
    let _ = writeln!(
        t,
        "backward whirl {}",
        yes_no(s.flags & flags::BACKWARD_WHIRL != 0)
    );
    let _ = writeln!(
        t,
        "bearing  orbit um  penetration um  contact force N  contact"
    );
    let contact_bits = [flags::CONTACT_A, flags::CONTACT_B];
    for b in 0..BEARINGS {
        let _ = writeln!(
            t,
            "{:<7} {:>9.2} {:>15.2} {:>16.1}  {}",
            ["A", "B"][b],
            s.orbit_radius_m[b] * 1e6,
            s.penetration_m[b] * 1e6,
            s.contact_force_n[b],
            yes_no(s.flags & contact_bits[b] != 0)
        );
    }
    t
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// Runs `touchdown monitor`.
pub fn run(args: &MonitorArgs) -> Result<(), CliError> {
    let (count, timeout) = limits(args)?;
    let subscriber = StateSubscriber::new(&args.instance)?;
    let service = subscriber.service_name().to_owned();
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Without the handler the signal still ends the process, only without the report.
        let _ = signal_hook::flag::register(signal, Arc::clone(&stop));
    }
    let live = !args.json;
    let terminal = std::io::stdout().is_terminal();
    let mut tally = Tally {
        steps: args.json.then(Vec::new),
        ..Tally::default()
    };
    let started = Instant::now();
    let mut last_arrival = started;
    let mut publisher_seen = false;
    let mut window_start = started;
    let mut window_received = 0_u64;
    'poll: loop {
        while let Some(sample) = subscriber.receive()? {
            tally.push(sample);
            last_arrival = Instant::now();
            if count.is_some_and(|n| tally.received >= n) {
                break 'poll;
            }
        }
        let publishers = subscriber.publisher_count();
        publisher_seen |= publishers > 0;
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if let Some(t) = timeout
            && last_arrival.elapsed() >= t
        {
            if tally.received == 0 {
                return Err(ShmError::NoData {
                    service,
                    waited_s: t.as_secs_f64(),
                    publisher_seen,
                }
                .into());
            }
            break;
        }
        let window = window_start.elapsed();
        if live && window >= DISPLAY_PERIOD {
            let rate_hz = (tally.received - window_received) as f64 / window.as_secs_f64();
            let view = render(&service, &tally, rate_hz, publishers);
            print_stdout(&if terminal {
                format!("\x1b[H\x1b[J{view}")
            } else {
                format!("{view}\n")
            })?;
            window_start = Instant::now();
            window_received = tally.received;
        }
        std::thread::sleep(POLL_PERIOD);
    }
    if !args.json {
        let (gaps, missing) = tally.gaps();
        return print_stdout(&format!(
            "{service}: received {} samples, steps {}..{}, stride {}, {gaps} gaps, {missing} missing\n",
            tally.received,
            tally.first_step.map_or("-".into(), |s| s.to_string()),
            tally.last.map_or("-".into(), |s| s.step.to_string()),
            tally.decimation(),
        ));
    }
    let (gaps, missing_steps) = tally.gaps();
    let report = Report {
        instance: &args.instance,
        service: &service,
        received: tally.received,
        first_step: tally.first_step,
        last_step: tally.last.map(|s| s.step),
        gaps,
        missing_steps,
        decimation: tally.decimation(),
        steps: tally.steps.as_deref().unwrap_or(&[]),
        last_sample: tally.last.as_ref(),
    };
    let mut s = serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
    s.push('\n');
    print_stdout(&s)
}
