//! The real-time step: the reduced model free-running at the paper machine's default `[rt]`
//! set-up (10 kHz), levitated and in the coast on the auxiliary bearings after power loss; and
//! the emulator's whole step (timeline, observers, state sample); every step of a whole 1 s run
//! timed on its own, for the worst case. Goal: ≥ 50× faster than real
//! time, i.e. ≤ 2 µs per 100 µs step. Also the inner-race fatigue count's work for 1000 steps
//! of the whirl (its own thread).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use touchdown::config::MachineConfig;
use touchdown::emulator::record::{Event, ThermalSample};
use touchdown::emulator::{Emulator, Outbox};
use touchdown::scenario::Scenario;
use touchdown::sim::reduced::{Inputs, Options, Outputs, ReducedModel};
use touchdown::sim::reduced_fatigue::{FatigueSample, ReducedFatigue};

struct Discard;

impl Outbox for Discard {
    fn event(&mut self, _: Event) {}
    fn thermal(&mut self, _: &ThermalSample) {}
}

/// The inputs of the levitated machine held at `speed_rad_s`, and of the same after the power
/// is lost (the drop).
fn levitating_and_unpowered(speed_rad_s: f64) -> (Inputs, Inputs) {
    let on = Inputs::levitating(speed_rad_s);
    let off = Inputs {
        powered: false,
        amplifiers_enabled: false,
        drive_enabled: false,
        ..on
    };
    (on, off)
}

fn bench(c: &mut Criterion) {
    let Ok(config) = MachineConfig::paper() else {
        eprintln!("the paper machine does not load");
        return;
    };
    let options = Options::from_config(&config);
    let Ok(mut model) = ReducedModel::new(&config, &options) else {
        eprintln!("cannot build the reduced model");
        return;
    };
    let speed = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let Ok(levitated) = model.levitated(speed) else {
        eprintln!("cannot levitate");
        return;
    };
    let (on, off) = levitating_and_unpowered(speed);
    let mut out = Outputs::default();
    let mut state = levitated.clone();
    c.bench_function("reduced_step_levitated", |b| {
        b.iter(|| model.step(black_box(&mut state), &on, &mut out))
    });
    // Power lost, 0.3 s on: the rotor whirls on its auxiliary bearings.
    let mut coasting = levitated;
    for _ in 0..3000 {
        if model.step(&mut coasting, &off, &mut out).is_err() {
            eprintln!("the drop failed");
            return;
        }
    }
    let start = coasting.clone();
    let mut state = start.clone();
    let mut k = 0u32;
    c.bench_function("reduced_step_in_contact", |b| {
        b.iter(|| {
            // Stay in the whirl: restart every 0.1 s of simulated time.
            k += 1;
            if k.is_multiple_of(1000) {
                state.clone_from(&start);
            }
            model.step(black_box(&mut state), &off, &mut out)
        })
    });
    let Ok(scenario) = Scenario::power_loss() else {
        return;
    };
    let Ok(mut emulator) = Emulator::new(&config, &scenario) else {
        return;
    };
    let mut sink = Discard;
    for _ in 0..3000 {
        let _ = emulator.step(&mut sink);
    }
    c.bench_function("emulator_step_in_contact", |b| {
        b.iter(|| emulator.step(black_box(&mut sink)))
    });
    // The fatigue count's work per step in the whirl (off the solver thread): 0.1 s of the
    // coast's steps, counted from a fresh race and compacted every 100 ms as the emulator does.
    let Ok(mut fatigue) = ReducedFatigue::new(&config) else {
        eprintln!("cannot set the fatigue count up");
        return;
    };
    let mut state = start.clone();
    let samples: Vec<FatigueSample> = (0..1000)
        .map_while(|_| {
            model.step(&mut state, &off, &mut out).ok()?;
            Some(FatigueSample::of(&state, &out))
        })
        .collect();
    c.bench_function("fatigue_count_step_in_contact", |b| {
        b.iter(|| {
            fatigue.reset();
            for s in &samples {
                let _ = fatigue.push(black_box(s));
            }
            fatigue.compact();
        })
    });
}

/// Every step of a whole 1 s run timed on its own: 0.2 s levitated, then power lost and 0.8 s on
/// the auxiliary bearings; the median, 99th percentile and maximum of each part, printed (the
/// worst case a fixed-rate solver must fit in its period).
fn whole_drop(_: &mut Criterion) {
    let Ok(config) = MachineConfig::paper() else {
        return;
    };
    let options = Options::from_config(&config);
    let Ok(mut model) = ReducedModel::new(&config, &options) else {
        return;
    };
    let speed = config.rotor.drop_speed_rpm * std::f64::consts::PI / 30.0;
    let Ok(mut state) = model.levitated(speed) else {
        return;
    };
    let (on, off) = levitating_and_unpowered(speed);
    let mut out = Outputs::default();
    let steps_per_s = (1.0 / model.step_s()).round() as usize;
    let mut times_us: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for k in 0..steps_per_s {
        let (inputs, part) = if k < steps_per_s / 5 {
            (&on, 0)
        } else {
            (&off, 1)
        };
        let start = std::time::Instant::now();
        if model.step(black_box(&mut state), inputs, &mut out).is_err() {
            eprintln!("the drop failed at step {k}");
            return;
        }
        times_us[part].push(start.elapsed().as_secs_f64() * 1e6);
    }
    for (name, t) in ["levitated (0.2 s)", "power lost (0.8 s)"]
        .iter()
        .zip(&mut times_us)
    {
        t.sort_by(f64::total_cmp);
        let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize];
        println!(
            "whole drop, {name}: {} steps, median {:.2} µs, p99 {:.2} µs, max {:.2} µs",
            t.len(),
            at(0.5),
            at(0.99),
            at(1.0)
        );
    }
}

criterion_group!(benches, bench, whole_drop);
criterion_main!(benches);
