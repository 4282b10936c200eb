//! The far end of `touchdown bench-can`: a second socket on the interface that floods
//! controller heartbeats at a set rate and counts the bridge's feedback, for the bridge's
//! throughput and losses.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::CtrlState;
use super::counters::FrameCounters;
use super::map::Direction;
use super::transport::{Link, SocketCan, Transport, drain};
use super::wire::{SLOTS, Sequences, Wire, slot};

/// How long `bench-can` gives its two sockets to open before traffic starts.
pub const OPEN_WAIT: Duration = Duration::from_millis(500);

/// What the peer of `bench-can` saw.
pub struct PeerFigures {
    /// Its frame counts.
    pub counters: FrameCounters,
    /// From its first frame received to its last.
    pub rx_window_s: f64,
    /// From its first frame sent to its last.
    pub tx_window_s: f64,
}

/// The peer of `bench-can`, on its own thread: floods `CTRL_HEARTBEAT` at `rate` for
/// `seconds` and counts what the bridge sends, until `done` (then a last 50 ms).
pub fn flood(
    iface: &str,
    wire: &Wire,
    rate: f64,
    seconds: f64,
    done: &AtomicBool,
    all_sent: &AtomicBool,
) -> io::Result<PeerFigures> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let link = SocketCan::new(iface).open()?;
        let mut counters = FrameCounters::default();
        let mut sequences = Sequences::new(wire);
        let mut values = [None; SLOTS];
        let name = "CTRL_HEARTBEAT";
        let message = wire.message_named(name).ok_or_else(|| {
            io::Error::new(io::ErrorKind::InvalidInput, format!("the protocol has no {name}"))
        })?;
        let mut heartbeat = [None; SLOTS];
        heartbeat[slot::CONTROLLER_STATE] = Some(f64::from(CtrlState::Levitating as u8));
        let total = (rate * seconds).round() as u64;
        tokio::time::sleep(OPEN_WAIT).await;
        let t0 = Instant::now();
        let (mut first_rx, mut last_rx) = (None, t0);
        let mut last_tx = t0;
        let mut sent = 0u64;
        let mut tick = tokio::time::interval(Duration::from_millis(1));
        let mut drain_until: Option<Instant> = None;
        loop {
            tokio::select! {
                r = link.recv() => if let Ok(f) = r {
                    first_rx.get_or_insert_with(Instant::now);
                    let _ = counters.received(wire, Direction::Receive, &f, &mut values, &mut sequences);
                    let _ = drain(&link, |f| {
                        let _ = counters.received(wire, Direction::Receive, f, &mut values, &mut sequences);
                    });
                    last_rx = Instant::now();
                },
                _ = tick.tick() => {
                    let due = ((t0.elapsed().as_secs_f64() * rate) as u64).min(total);
                    while sent < due {
                        heartbeat[slot::CONTROLLER_ALIVE] = Some((sent % 256) as f64);
                        let frame = wire.encode(message, &heartbeat, sent);
                        if link.send(&frame).await.is_ok() {
                            counters.sent(name);
                        } else {
                            counters.tx_errors += 1;
                        }
                        sent += 1;
                        last_tx = Instant::now();
                    }
                    if sent == total {
                        all_sent.store(true, Ordering::Relaxed);
                    }
                    match drain_until {
                        Some(t) if Instant::now() >= t => break,
                        None if done.load(Ordering::Relaxed) => {
                            drain_until = Some(Instant::now() + Duration::from_millis(50));
                        }
                        _ => {}
                    }
                }
            }
        }
        let rx_window_s = first_rx.map_or(0.0, |f| (last_rx - f).as_secs_f64());
        Ok(PeerFigures {
            counters,
            rx_window_s: rx_window_s.max(1e-9),
            tx_window_s: (last_tx - t0).as_secs_f64().max(1e-9),
        })
    })
}
