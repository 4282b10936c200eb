//! The reference supervisor's logic, alone and closed around the emulator in virtual time
//! (feedback every millisecond, as EMU_POWER and EMU_TOUCHDOWN arrive at the protocol's 1 kHz):
//! the scenario passes with it and fails, for the stated reason, with each fault.

use crate::common;

use touchdown::can::ShutdownReason;
use touchdown::config::MachineConfig;
use touchdown::emulator::record::{Event, ThermalSample, flags};
use touchdown::emulator::verdict::Verdict;
use touchdown::emulator::{Command, Emulator, Outbox};
use touchdown::rig::controller::{
    DropCause, Fault, Feedback, Periods, Supervisor, SupervisorState,
};
use touchdown::scenario::Scenario;

struct Discard;

impl Outbox for Discard {
    fn event(&mut self, _: Event) {}
    fn thermal(&mut self, _: &ThermalSample) {}
}

fn feedback(t: f64, power_good: bool, contact: bool) -> Feedback {
    Feedback {
        time_s: t,
        power_good,
        contact,
        speed_rpm: 20_000.0,
        drop_damage: None,
    }
}

#[test]
fn power_loss_reaction_goes_out_with_the_feedback_that_shows_it() {
    let _one = common::serial();
    let mut s = Supervisor::new(20_000.0, Periods::default(), Fault::None);
    let (mut commands, mut heartbeats) = (0, 0);
    for k in 0..200 {
        let out = s.on_feedback(&feedback(k as f64 * 1e-3, true, false));
        commands += usize::from(out.command.is_some());
        heartbeats += usize::from(out.heartbeat.is_some());
        assert_eq!(out.shutdown, None);
    }
    // 0.2 s at 100 Hz and 10 Hz (the first of each at t = 0).
    assert_eq!((commands, heartbeats), (20, 2));
    assert_eq!(s.state(), SupervisorState::Levitating);
    let out = s.on_feedback(&feedback(0.2, false, false));
    assert_eq!(
        out.shutdown,
        Some(ShutdownReason::PowerLoss),
        "shutdown in the reply to the first feedback without power-good"
    );
    let c = out.command.expect("a command at once");
    assert!(!c.amplifier_enable && !c.levitation_enable && c.brake);
    assert_eq!(s.state(), SupervisorState::ShuttingDown);
    s.on_feedback(&feedback(0.21, false, false));
    s.on_feedback(&Feedback {
        drop_damage: Some(2e-6),
        ..feedback(0.22, false, true)
    });
    let d = s.drops();
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].cause, DropCause::PowerLoss);
    assert_eq!(d[0].detected_s, 0.2);
    assert_eq!(d[0].shutdown_s, Some(0.2));
    assert_eq!(d[0].touchdown_s, Some(0.22));
    assert_eq!(d[0].damage, Some(2e-6));
}

#[test]
fn faults_misbehave_as_named() {
    let _one = common::serial();
    let mut none = Supervisor::new(20_000.0, Periods::default(), Fault::NoShutdown);
    let mut late = Supervisor::new(
        20_000.0,
        Periods::default(),
        Fault::LateShutdown { delay_ms: 20.0 },
    );
    let mut mute = Supervisor::new(
        20_000.0,
        Periods::default(),
        Fault::StoppedHeartbeat { after_s: 0.5 },
    );
    let mut late_at = None;
    let mut last_heartbeat = 0.0;
    for k in 0..1000 {
        let t = k as f64 * 1e-3;
        let pg = t < 0.2;
        assert_eq!(none.on_feedback(&feedback(t, pg, false)).shutdown, None);
        if late.on_feedback(&feedback(t, pg, false)).shutdown.is_some() {
            late_at.get_or_insert(t);
        }
        if mute
            .on_feedback(&feedback(t, true, false))
            .heartbeat
            .is_some()
        {
            last_heartbeat = t;
        }
    }
    let late_at = late_at.expect("the late shutdown comes");
    assert!((late_at - 0.22).abs() < 1.5e-3, "{late_at}");
    assert!((0.4..0.5).contains(&last_heartbeat), "{last_heartbeat}");
}

/// The supervisor closed around the emulator: each millisecond it gets the state the EMU
/// messages carry and its replies become emulator commands at the next step.
fn closed_loop(fault: Fault) -> Verdict {
    let config = MachineConfig::paper().expect("paper machine");
    let scenario = Scenario::from_toml_str(
        "name = \"power loss with the reference supervisor\"\nduration_s = 0.4\n[[events]]\nat_s = 0.1\nkind = \"power_loss\"\n[expect]\nshutdown_within_ms = 5.0\ndrop_detected = true\n",
        touchdown::config::Source::BuiltIn,
    )
    .expect("scenario");
    let mut emulator = Emulator::new(&config, &scenario).expect("emulator");
    let mut supervisor = Supervisor::new(config.rotor.drop_speed_rpm, Periods::default(), fault);
    let mut sink = Discard;
    let every = (1e-3 / emulator.step_s()).round() as u64;
    for k in 0..emulator.steps() {
        emulator.step(&mut sink).expect("step");
        if (k + 1) % every != 0 {
            continue;
        }
        let s = emulator.sample();
        let fb = Feedback {
            time_s: s.sim_time_s,
            power_good: s.flags & flags::POWER_GOOD != 0,
            contact: s.flags & (flags::CONTACT_A | flags::CONTACT_B) != 0,
            speed_rpm: s.spin_speed_rad_s * 30.0 / std::f64::consts::PI,
            drop_damage: None,
        };
        let out = supervisor.on_feedback(&fb);
        if let Some(c) = out.command {
            emulator.command(Command::Amplifiers(c.amplifier_enable), &mut sink);
            emulator.command(Command::Levitation(c.levitation_enable), &mut sink);
            emulator.command(Command::Brake(c.brake), &mut sink);
        }
        if let Some(reason) = out.shutdown {
            emulator.command(Command::Shutdown(reason), &mut sink);
        }
    }
    Verdict::evaluate(&scenario, &emulator.report(), scenario.duration_s, true)
}

#[test]
fn scenario_passes_with_the_supervisor_and_fails_with_its_faults() {
    let _one = common::serial();
    let good = closed_loop(Fault::None);
    assert!(good.pass, "{good:#?}");
    let none = closed_loop(Fault::NoShutdown);
    let failed: Vec<_> = none
        .checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect();
    assert_eq!(failed, ["shutdown_within_ms", "drop_detected"], "{none:#?}");
    let late = closed_loop(Fault::LateShutdown { delay_ms: 20.0 });
    let failed: Vec<_> = late
        .checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| c.name)
        .collect();
    assert_eq!(failed, ["shutdown_within_ms"], "{late:#?}");
}

#[test]
fn feedback_silence_trips_the_watchdog_but_a_stall_of_the_whole_process_does_not() {
    let _one = common::serial();
    let periods = Periods::default();
    let mut s = Supervisor::new(20_000.0, periods, Fault::None);
    s.on_feedback(&feedback(0.0, true, false));
    // Stalled: no tick ran for 50 ms, then one; the feedback arrives with it.
    assert_eq!(s.poll(0.05).shutdown, None);
    s.on_feedback(&feedback(0.05, true, false));
    // Silent: ticks every millisecond, no feedback; after the 20 ms timeout, a shutdown for a
    // fault.
    let mut at = None;
    for k in 1..=40 {
        let t = 0.05 + f64::from(k) * periods.poll_s;
        if let Some(reason) = s.poll(t).shutdown {
            at = Some((t, reason));
            break;
        }
    }
    let (t, reason) = at.expect("the watchdog trips");
    assert_eq!(reason, ShutdownReason::Fault);
    // 20 ms after the last feedback, to the millisecond tick.
    assert!((0.0695..0.0715).contains(&t), "{t}");
    assert_eq!(s.drops()[0].cause, DropCause::FeedbackLost);
}
