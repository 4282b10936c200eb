//! The CAN bridge alone on the in-process loopback bus, fed by a synthetic solver: a bus that
//! goes down is reopened with backoff while the samples keep coming, and a million random
//! frames from a hostile peer crash nothing and are all accounted for by the counters.

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Duration;

use touchdown::can::transport::{Link, Loopback, Transport};
use touchdown::can::wire::Wire;
use touchdown::can::{Frame, MessageKind, Protocol};
use touchdown::emulator::record::{StateSample, flags};
use touchdown::rng::SplitMix64;
use touchdown::runtime::bridge::{BridgeChannels, BridgeReport, BridgeSettings, run_bridge};

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// Samples at 1 kHz of simulated time, paced at `per_ms` per wall millisecond, `total` of them.
fn synthetic_solver(
    tx: crossbeam_channel::Sender<StateSample>,
    total: u64,
    per_ms: u64,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        for k in 1..=total {
            let sample = StateSample {
                step: k,
                sim_time_s: k as f64 * 1e-3,
                flags: flags::POWERED
                    | flags::POWER_GOOD
                    | flags::AMPLIFIERS_ENABLED
                    | flags::LEVITATION_ENABLED,
                ..StateSample::default()
            };
            tx.send(sample).expect("bridge alive");
            if k % per_ms == 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    })
}

#[test]
fn a_bus_that_goes_down_is_reopened_while_samples_keep_coming() {
    let wire = Wire::builtin().expect("wire");
    let bus = Loopback::new();
    let (feedback_tx, feedback_rx) = crossbeam_channel::bounded(1 << 16);
    let (commands_tx, _commands_rx) = crossbeam_channel::bounded(64);
    let channels = BridgeChannels {
        feedback: feedback_rx,
        commands: commands_tx,
        log: None,
        overruns: Arc::new(AtomicU64::new(0)),
        fatigue: None,
    };
    let settings = BridgeSettings {
        backoff_initial: Duration::from_millis(10),
        ..BridgeSettings::default()
    };
    let solver = synthetic_solver(feedback_tx, 1500, 1);
    let (report, heard) = runtime().block_on(async {
        let listener = bus.open().expect("listener");
        let hand = async {
            tokio::time::sleep(Duration::from_millis(300)).await;
            bus.set_up(false);
            tokio::time::sleep(Duration::from_millis(200)).await;
            bus.set_up(true);
        };
        let count = async {
            let mut n = 0u64;
            // The listener's own link fails while the bus is down; it reopens like the bridge.
            let mut link = Some(listener);
            loop {
                let Some(l) = &link else {
                    tokio::time::sleep(Duration::from_millis(5)).await;
                    link = bus.open().ok();
                    continue;
                };
                match tokio::time::timeout(Duration::from_millis(500), l.recv()).await {
                    Ok(Ok(_)) => n += 1,
                    Ok(Err(_)) => link = None,
                    Err(_) => return n,
                }
            }
        };
        let (report, (), heard) =
            tokio::join!(run_bridge(&bus, &wire, &settings, &channels), hand, count);
        (report, heard)
    });
    solver.join().expect("solver");
    assert_eq!(report.feedback_samples, 1500, "{report:#?}");
    assert!(report.link.failures >= 1, "{:?}", report.link);
    assert!(report.link.opened >= 2, "{:?}", report.link);
    assert!(report.link.up_at_end);
    assert!(
        report.feedback_samples_unsent > 0,
        "samples came while down"
    );
    // Feedback resumed after the bus came back, and the listener heard what was sent.
    assert!(heard > 0 && heard <= report.frames.tx_frames, "{heard}");
    let fast = report.frames.tx_by_message["EMU_POS_A"];
    assert_eq!(fast, 1500 - report.feedback_samples_unsent);
}

fn random_frame(rng: &mut SplitMix64) -> Frame {
    let r = rng.next_u64();
    let extended = r & 0xF == 0;
    let id = if extended {
        ((r >> 8) & 0x1FFF_FFFF) as u32
    } else if (r >> 4) & 1 == 0 {
        // Half the standard ids near the protocol's, so many frames hit a known id.
        [0x200, 0x210, 0x2F0, 0x100, 0x120, 0x1F0][((r >> 8) % 6) as usize]
    } else {
        ((r >> 8) & 0x7FF) as u32
    };
    // One frame in 16 is CAN FD, of any length up to 64.
    let fd = (r >> 56) & 0xF == 0;
    let len = if fd {
        ((r >> 42) % 65) as u8
    } else if (r >> 40) & 3 == 0 {
        ((r >> 42) % 9) as u8
    } else {
        8
    };
    let mut data = [0u8; 64];
    for chunk in data.chunks_exact_mut(8) {
        chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    Frame {
        id,
        extended,
        remote: !fd && (r >> 50) & 0x1F == 0,
        fd,
        len,
        data,
    }
}

#[test]
fn a_million_random_frames_crash_nothing_and_the_counters_add_up() {
    const FRAMES: u64 = 1_000_000;
    let protocol = Protocol::embedded().expect("protocol");
    let wire = Wire::builtin().expect("wire");
    let bus = Loopback::new();
    let (feedback_tx, feedback_rx) = crossbeam_channel::bounded(1 << 16);
    let (commands_tx, commands_rx) = crossbeam_channel::bounded(1 << 20);
    let channels = BridgeChannels {
        feedback: feedback_rx,
        commands: commands_tx,
        log: None,
        overruns: Arc::new(AtomicU64::new(0)),
        fatigue: None,
    };
    let settings = BridgeSettings::default();
    // What the frames are, by the typed codec's own decoder (independent of the bridge's wire):
    // the oracle for the bridge's counts. An FD frame on an id no message has is an unknown id.
    let mut expected_bad = 0u64;
    let mut expected_unknown = 0u64;
    let mut expected_fd = 0u64;
    let mut rng = SplitMix64::new(42);
    for _ in 0..FRAMES {
        let f = random_frame(&mut rng);
        match protocol.decode(&f) {
            Err(touchdown::can::DecodeError::UnknownId { .. }) => {
                expected_unknown += 1;
                expected_bad += 1
            }
            Err(touchdown::can::DecodeError::Fd { id, .. })
                if f.extended || protocol.kind_of(id).is_none() =>
            {
                expected_unknown += 1;
                expected_bad += 1
            }
            Err(touchdown::can::DecodeError::Fd { .. }) => {
                expected_fd += 1;
                expected_bad += 1
            }
            Err(_) => expected_bad += 1,
            Ok(d)
                if !matches!(
                    d.message.kind(),
                    MessageKind::CtrlCmd | MessageKind::CtrlShutdown | MessageKind::CtrlHeartbeat
                ) =>
            {
                expected_bad += 1
            }
            Ok(_) => {}
        }
    }
    let report: BridgeReport = runtime().block_on(async {
        let peer = bus.open().expect("peer");
        let send = async {
            let mut rng = SplitMix64::new(42);
            for k in 0..FRAMES {
                peer.send(&random_frame(&mut rng)).await.expect("send");
                if k % 1024 == 1023 {
                    // Let the bridge drain its queue: the loopback bus drops from full queues.
                    tokio::time::sleep(Duration::from_millis(1)).await;
                }
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
            drop(feedback_tx);
        };
        let (report, ()) = tokio::join!(run_bridge(&bus, &wire, &settings, &channels), send);
        report
    });
    assert_eq!(bus.lost_frames(), 0);
    let f = &report.frames;
    assert_eq!(f.rx_frames, FRAMES);
    assert_eq!(f.rx_by_message.values().sum::<u64>(), FRAMES);
    assert_eq!(f.bad.total(), expected_bad, "{:?}", f.bad);
    assert_eq!(f.bad.unknown_id, expected_unknown);
    // About one frame in 16 is FD, half of those on a protocol id.
    assert!(expected_fd > 20_000, "{expected_fd}");
    assert_eq!(
        f.bad.fd, expected_fd,
        "every FD frame on a protocol id counted (issue 22, 5)"
    );
    assert_eq!(report.commands_dropped, 0);
    assert_eq!(report.commands, commands_rx.len() as u64);
    eprintln!(
        "1M random frames: {} bad ({:?}), {} counter jumps, {} commands",
        f.bad.total(),
        f.bad,
        f.counter_jumps,
        report.commands
    );
}

/// A received message of the map that falls silent past its `timeout_ms` (CTRL_REQUEST of
/// configs/protocols/amb-vendor, 100 ms) is one timeout and one event, and its arrival again
/// another event; the longest silence is measured.
#[test]
fn a_silent_message_times_out_once_and_is_restored() {
    let root = env!("CARGO_MANIFEST_DIR");
    let read = |p: &str| std::fs::read_to_string(format!("{root}/{p}")).expect(p);
    let map = touchdown::can::map::SignalMap::from_toml(
        &read("configs/protocols/amb-vendor.map.toml"),
        "amb-vendor.map.toml",
    )
    .expect("map");
    let wire = Wire::new(&read("configs/protocols/amb-vendor.dbc"), &map).expect("wire");
    let request = wire.message_named("CTRL_REQUEST").expect("CTRL_REQUEST");
    let bus = Loopback::new();
    let (feedback_tx, feedback_rx) = crossbeam_channel::bounded(1 << 16);
    let (commands_tx, _commands_rx) = crossbeam_channel::bounded(1 << 12);
    let (log_tx, log_rx) = crossbeam_channel::bounded(1 << 20);
    let channels = BridgeChannels {
        feedback: feedback_rx,
        commands: commands_tx,
        log: Some(log_tx),
        overruns: Arc::new(AtomicU64::new(0)),
        fatigue: None,
    };
    let settings = BridgeSettings::default();
    let solver = synthetic_solver(feedback_tx, 1000, 1);
    let report = runtime().block_on(async {
        let peer = bus.open().expect("peer");
        let send = async {
            let mut values = [None; touchdown::can::wire::SLOTS];
            let mut k = 0u64;
            for (frames, pause_ms) in [(250u64, 300u64), (250, 0)] {
                for _ in 0..frames {
                    values[touchdown::can::wire::slot::CONTROLLER_ALIVE] = Some((k % 256) as f64);
                    peer.send(&wire.encode(request, &values, k))
                        .await
                        .expect("send");
                    k += 1;
                    tokio::time::sleep(Duration::from_millis(1)).await;
                }
                tokio::time::sleep(Duration::from_millis(pause_ms)).await;
            }
        };
        let (report, ()) = tokio::join!(run_bridge(&bus, &wire, &settings, &channels), send);
        report
    });
    solver.join().expect("solver");
    let t = &report.rx_timeouts["CTRL_REQUEST"];
    assert_eq!(t.timeout_ms, 100.0);
    assert_eq!(t.timeouts, 1, "{report:?}");
    let gap = t.max_gap_ms.expect("a gap");
    assert!((200.0..=500.0).contains(&gap), "{gap} ms");
    let events: Vec<_> = log_rx
        .try_iter()
        .filter_map(|r| match r {
            touchdown::emulator::record::LogRecord::Event(e) => Some(e.kind),
            _ => None,
        })
        .filter(|k| {
            matches!(
                k,
                touchdown::emulator::record::EventKind::CanRxTimeout
                    | touchdown::emulator::record::EventKind::CanRxRestored
            )
        })
        .collect();
    assert_eq!(
        events,
        [
            touchdown::emulator::record::EventKind::CanRxTimeout,
            touchdown::emulator::record::EventKind::CanRxRestored
        ]
    );
    assert_eq!(report.frames.bad.total(), 0, "{:?}", report.frames.bad);
}
