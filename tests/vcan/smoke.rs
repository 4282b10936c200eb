//! Smoke test of real SocketCAN on `vcan0` through the `socketcan` crate: frames sent on one
//! socket arrive complete and in order on another, with the blocking and the tokio sockets.
//!
//! Needs `vcan0`; where the kernel has no CAN, `scripts/test-vcan.sh` runs it in a QEMU guest.
//! Timing is printed, not asserted: under software emulation
//! the guest is 10-50x slower than the host.

use crate::common;

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, SocketOptions, StandardId};

/// The interface both tests use.
const IFACE: &str = "vcan0";
/// Frames the sender may be ahead of the receiver: well below what the receiver's socket
/// buffer and the kernel's backlog hold, so a slow receiver delays the sender instead of
/// losing frames.
const WINDOW: u32 = 64;
/// How long a receiver waits for the next frame before calling it lost.
const RECV_TIMEOUT: Duration = Duration::from_secs(10);

/// Classic frame `seq` of a stream on `id`: the sequence number, then its complement as a check.
fn frame(id: u16, seq: u32) -> CanFrame {
    let mut data = [0u8; 8];
    data[..4].copy_from_slice(&seq.to_le_bytes());
    data[4..].copy_from_slice(&(!seq).to_le_bytes());
    let id = StandardId::new(id).expect("standard id");
    CanFrame::new(id, &data).expect("8-byte classic frame")
}

/// The sequence number carried by `f` if it belongs to the stream on `id`.
fn seq_of(f: &CanFrame, id: u16) -> Option<u32> {
    let ours = matches!(f.id(), socketcan::Id::Standard(s) if s.as_raw() == id);
    let d = f.data();
    if !ours || d.len() != 8 {
        return None;
    }
    let seq = u32::from_le_bytes(d[..4].try_into().ok()?);
    let check = u32::from_le_bytes(d[4..].try_into().ok()?);
    assert_eq!(check, !seq, "corrupt payload {d:02x?}");
    Some(seq)
}

/// A receiving socket that sees only the stream on `id` (both tests share the interface).
fn filter(sock: &impl SocketOptions, id: u16) -> io::Result<()> {
    sock.set_filters(&[(u32::from(id), 0x7ff)])
}

/// Prints what a run achieved.
fn report(test: &str, frames: u32, t: Duration) {
    let rate = f64::from(frames) / t.as_secs_f64();
    eprintln!("{test}: {frames} frames in order, no loss, in {t:.2?} ({rate:.0} frames/s)");
}

#[test]
fn blocking_sockets_deliver_10000_frames_in_order() {
    const FRAMES: u32 = 10_000;
    const ID: u16 = 0x101;
    let _one = common::serial();
    common::require_vcan(IFACE);
    let tx = CanSocket::open(IFACE).expect("open tx socket");
    let rx = CanSocket::open(IFACE).expect("open rx socket");
    filter(&rx, ID).expect("rx filter");
    rx.set_read_timeout(RECV_TIMEOUT).expect("rx timeout");
    let received = Arc::new(AtomicU32::new(0));

    let start = Instant::now();
    let counter = Arc::clone(&received);
    let reader = thread::spawn(move || {
        for want in 0..FRAMES {
            let got = loop {
                let f = rx
                    .read_frame()
                    .unwrap_or_else(|e| panic!("frame {want} lost: {e}"));
                if let Some(seq) = seq_of(&f, ID) {
                    break seq;
                }
            };
            assert_eq!(got, want, "out of order");
            counter.store(want + 1, Ordering::Release);
        }
    });
    for seq in 0..FRAMES {
        while seq - received.load(Ordering::Acquire) >= WINDOW {
            assert!(!reader.is_finished(), "receiver died");
            thread::yield_now();
        }
        tx.write_frame_insist(&frame(ID, seq)).expect("send");
    }
    reader.join().expect("receiver");
    report("blocking", FRAMES, start.elapsed());
}

#[tokio::test]
// The guard keeps the other tests off vcan0; no task of this test's runtime takes it.
#[allow(clippy::await_holding_lock)]
async fn tokio_sockets_deliver_1000_frames_in_order() {
    const FRAMES: u32 = 1000;
    const ID: u16 = 0x202;
    let _one = common::serial();
    common::require_vcan(IFACE);
    let tx = socketcan::tokio::CanSocket::open(IFACE).expect("open tx socket");
    let rx = socketcan::tokio::CanSocket::open(IFACE).expect("open rx socket");
    filter(&rx, ID).expect("rx filter");
    let received = Arc::new(AtomicU32::new(0));

    let start = Instant::now();
    let counter = Arc::clone(&received);
    let reader = tokio::spawn(async move {
        for want in 0..FRAMES {
            let got = loop {
                let f = tokio::time::timeout(RECV_TIMEOUT, rx.read_frame())
                    .await
                    .unwrap_or_else(|_| panic!("frame {want} lost: timeout"))
                    .unwrap_or_else(|e| panic!("frame {want} lost: {e}"));
                if let Some(seq) = seq_of(&f, ID) {
                    break seq;
                }
            };
            assert_eq!(got, want, "out of order");
            counter.store(want + 1, Ordering::Release);
        }
    });
    for seq in 0..FRAMES {
        // A single-threaded runtime: yielding is what lets the receiver catch up.
        while seq - received.load(Ordering::Acquire) >= WINDOW {
            assert!(!reader.is_finished(), "receiver died");
            tokio::task::yield_now().await;
        }
        tx.write_frame(frame(ID, seq)).await.expect("send");
    }
    reader.await.expect("receiver");
    report("tokio", FRAMES, start.elapsed());
}
