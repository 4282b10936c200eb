//! The shared-memory state channel: what the solver publishes reaches another process whole and
//! in order, publishing allocates nothing beyond iceoryx2's per-sample handle, a slow reader
//! loses the oldest samples without blocking the publisher, and a publisher killed with SIGKILL
//! is cleaned up by the next one.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common;
use touchdown::emulator::record::{StateSample, flags};
use touchdown::runtime::shm::{
    PREFIX_ENV, SUBSCRIBER_BUFFER_SAMPLES, StatePublisher, StateSubscriber,
};

/// The iceoryx2 prefix of one test: unique per test and checkout, so parallel tests never share
/// a service, and stable across runs, so reruns reuse iceoryx2's small persistent per-prefix
/// counter in /dev/shm instead of leaving a new one each time.
fn prefix(test: &str) -> String {
    let mut h: u32 = 0x811c_9dc5;
    for b in env!("CARGO_MANIFEST_DIR").bytes() {
        h = (h ^ u32::from(b)).wrapping_mul(0x0100_0193);
    }
    format!("td{h:08x}_{test}_")
}

/// A sample whose float fields are not round numbers, so a lossy copy would show.
fn sample(step: u64) -> StateSample {
    let k = step as f64;
    StateSample {
        step,
        sim_time_s: k * 1e-4,
        spin_speed_rad_s: 2_094.395_102_393_195_5 - k / 3.0,
        orbit_radius_m: [1e-7 / 3.0 + k * 1.1e-9, 2e-7 / 7.0 + k * 0.9e-9],
        penetration_m: [k * 1e-9 - 3e-4, -3e-4 / 11.0],
        contact_force_n: [
            k.sqrt() * std::f64::consts::PI,
            k.ln_1p() * std::f64::consts::E,
        ],
        bus_voltage_v: 300.0 - k / 7.0,
        flags: flags::POWERED
            | if step.is_multiple_of(20) {
                flags::CONTACT_A
            } else {
                0
            },
        substeps: (step % 5) as u32,
        ..StateSample::default()
    }
}

/// Starts `touchdown monitor ARGS` on `instance` under `prefix`, stdout piped.
fn spawn_monitor(prefix: &str, instance: &str, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["monitor", "--instance", instance])
        .args(args)
        .env(PREFIX_ENV, prefix)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the touchdown binary starts")
}

/// Polls `condition` until it holds; panics with `what` after `limit` (a watchdog, not a timing
/// assertion).
fn wait_until(what: &str, limit: Duration, mut condition: impl FnMut() -> bool) {
    let start = Instant::now();
    while !condition() {
        assert!(start.elapsed() < limit, "timed out waiting until {what}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn monitor_in_another_process_receives_a_decimated_stream_gapless() {
    const SAMPLES: u64 = 2000;
    const DECIMATION: u64 = 10;
    const PERIOD: Duration = Duration::from_millis(1);
    let prefix = prefix("gapless");
    let publisher = StatePublisher::with_prefix("gapless", Some(&prefix)).expect("publisher");
    assert_eq!(publisher.service_name(), "touchdown/gapless/state");
    let monitor = spawn_monitor(
        &prefix,
        "gapless",
        &[
            "--count",
            &SAMPLES.to_string(),
            "--timeout-s",
            "20",
            "--json",
        ],
    );
    wait_until("the monitor subscribes", Duration::from_secs(30), || {
        publisher.subscriber_count() >= 1
    });

    // 1 kHz on absolute deadlines, as the solver would publish a decimated 10 kHz loop.
    let start = Instant::now();
    for i in 0..SAMPLES {
        let deadline = start + PERIOD * i as u32;
        if let Some(wait) = deadline.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        publisher.publish(&sample(i * DECIMATION)).expect("publish");
    }

    let out = monitor.wait_with_output().expect("the monitor ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "monitor failed: {stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["received"].as_u64(), Some(SAMPLES), "{stderr}");
    assert_eq!(v["gaps"].as_u64(), Some(0));
    assert_eq!(v["missing_steps"].as_u64(), Some(0));
    assert_eq!(v["decimation"].as_u64(), Some(DECIMATION));
    assert_eq!(v["first_step"].as_u64(), Some(0));
    assert_eq!(v["last_step"].as_u64(), Some((SAMPLES - 1) * DECIMATION));
    let steps: Vec<u64> = v["steps"]
        .as_array()
        .expect("steps")
        .iter()
        .map(|s| s.as_u64().expect("integer step"))
        .collect();
    let sent: Vec<u64> = (0..SAMPLES).map(|i| i * DECIMATION).collect();
    assert_eq!(steps, sent);
    // Floats cross the process boundary (and the JSON) bit for bit.
    let last = sample((SAMPLES - 1) * DECIMATION);
    let got = &v["last_sample"];
    assert_eq!(got["sim_time_s"].as_f64(), Some(last.sim_time_s));
    assert_eq!(
        got["spin_speed_rad_s"].as_f64(),
        Some(last.spin_speed_rad_s)
    );
    assert_eq!(
        got["orbit_radius_m"][1].as_f64(),
        Some(last.orbit_radius_m[1])
    );
    assert_eq!(
        got["contact_force_n"][0].as_f64(),
        Some(last.contact_force_n[0])
    );
    assert_eq!(got["flags"].as_u64(), Some(u64::from(last.flags)));
}

/// iceoryx2 0.10.0 wraps every loaned sample in a reference-counted handle: `loan_uninit` calls
/// `Rc::new` (48 bytes, `ChunkMutSharedState::new`), dropped again by `send`. No public API
/// avoids it, so the bound here is that one allocation per sample and nothing more; make it
/// zero when an iceoryx2 release drops the handle.
#[test]
fn publish_allocates_only_iceoryx2s_sample_handle_and_samples_round_trip_exactly() {
    let prefix = prefix("inproc");
    let publisher = StatePublisher::with_prefix("inproc", Some(&prefix)).expect("publisher");
    let subscriber = StateSubscriber::with_prefix("inproc", Some(&prefix)).expect("subscriber");
    assert_eq!(subscriber.publisher_count(), 1);
    // The first send after a subscriber appears sets up the connection.
    publisher.publish(&sample(0)).expect("publish");
    assert_eq!(subscriber.receive().expect("receive"), Some(sample(0)));

    let n = SUBSCRIBER_BUFFER_SAMPLES as u64 / 2;
    let before = common::allocations();
    for step in 1..=n {
        publisher.publish(&sample(step)).expect("publish");
    }
    let allocated = common::allocations() - before;
    assert!(allocated <= n, "{allocated} allocations in {n} publishes");
    for step in 1..=n {
        assert_eq!(subscriber.receive().expect("receive"), Some(sample(step)));
    }
    assert_eq!(subscriber.receive().expect("receive"), None);
}

#[test]
fn a_reader_that_falls_behind_loses_the_oldest_samples_and_never_blocks_the_publisher() {
    let prefix = prefix("overflow");
    let publisher = StatePublisher::with_prefix("overflow", Some(&prefix)).expect("publisher");
    let subscriber = StateSubscriber::with_prefix("overflow", Some(&prefix)).expect("subscriber");
    let sent = 3 * SUBSCRIBER_BUFFER_SAMPLES as u64;
    for step in 0..sent {
        publisher
            .publish(&sample(step))
            .expect("publish into a full buffer");
    }
    let mut received = Vec::new();
    while let Some(s) = subscriber.receive().expect("receive") {
        received.push(s.step);
    }
    let kept: Vec<u64> = (sent - SUBSCRIBER_BUFFER_SAMPLES as u64..sent).collect();
    assert_eq!(received, kept, "the newest buffer-full, in order");
}

/// Helper process of [`a_publisher_killed_with_sigkill_is_cleaned_up_by_the_next`]: creates a
/// publisher, says READY, and waits to be killed. Does nothing when run by hand.
#[test]
#[ignore = "helper process, started by a_publisher_killed_with_sigkill_is_cleaned_up_by_the_next"]
fn publisher_to_be_killed() {
    let Ok(prefix) = std::env::var(KILLED_PREFIX_ENV) else {
        return;
    };
    let publisher = StatePublisher::with_prefix("killed", Some(&prefix)).expect("publisher");
    publisher.publish(&sample(0)).expect("publish");
    println!("READY");
    std::thread::sleep(Duration::from_secs(60));
}

/// Tells [`publisher_to_be_killed`] its prefix.
const KILLED_PREFIX_ENV: &str = "TOUCHDOWN_SHM_TEST_KILLED_PREFIX";

#[test]
fn a_publisher_killed_with_sigkill_is_cleaned_up_by_the_next() {
    let prefix = prefix("killed");
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "shm::publisher_to_be_killed",
            "--exact",
            "--ignored",
            "--nocapture",
        ])
        .env(KILLED_PREFIX_ENV, &prefix)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("helper starts");
    let stdout = child.stdout.take().expect("piped stdout");
    let ready = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .any(|line| line.trim() == "READY");
    assert!(ready, "the helper exited before creating its publisher");
    // `Child::kill` is SIGKILL on Unix: the helper gets no chance to clean up.
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");

    let publisher = StatePublisher::with_prefix("killed", Some(&prefix))
        .expect("a new publisher despite the dead one's slot");
    assert!(
        publisher.stale_nodes_cleaned() >= 1,
        "cleaned {}",
        publisher.stale_nodes_cleaned()
    );
    let subscriber = StateSubscriber::with_prefix("killed", Some(&prefix)).expect("subscriber");
    assert_eq!(subscriber.publisher_count(), 1, "only the new publisher");
    publisher.publish(&sample(7)).expect("publish");
    assert_eq!(subscriber.receive().expect("receive"), Some(sample(7)));
}

#[test]
fn monitor_without_a_publisher_fails_after_its_timeout() {
    let prefix = prefix("nopub");
    let out = spawn_monitor(&prefix, "nopub", &["--timeout-s", "0.3", "--json"])
        .wait_with_output()
        .expect("the monitor ends");
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("touchdown/nopub/state") && stderr.contains("no publisher appeared"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty(), "no report without samples");
}
