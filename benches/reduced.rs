//! The real-time step: the reduced model free-running at the paper machine's default `[rt]`
//! set-up (10 kHz), levitated and in the coast on the auxiliary bearings after power loss; and
//! the emulator's whole step (timeline, observers, state sample). Goal: ≥ 50× faster than real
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
    let on = Inputs {
        powered: true,
        amplifiers_enabled: true,
        levitation_enabled: true,
        drive_enabled: true,
        speed_setpoint_rad_s: speed,
        brake: false,
    };
    let mut out = Outputs::default();
    let mut state = levitated.clone();
    c.bench_function("reduced_step_levitated", |b| {
        b.iter(|| model.step(black_box(&mut state), &on, &mut out))
    });
    // Power lost, 0.3 s on: the rotor whirls on its auxiliary bearings.
    let off = Inputs {
        powered: false,
        amplifiers_enabled: false,
        drive_enabled: false,
        ..on
    };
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

criterion_group!(benches, bench);
criterion_main!(benches);
