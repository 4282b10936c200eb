//! The buses a CAN endpoint (the bridge, the reference controller, a traffic generator) runs
//! on, behind one pair of traits so the same code drives all of them:
//!
//! - [`SocketCan`]: a named SocketCAN interface (`vcan0`, `can0`) through the tokio sockets of
//!   the `socketcan` crate;
//! - [`Loopback`]: an in-process bus of any number of endpoints, for the built-in default run
//!   and for tests. Like a CAN bus, an endpoint hears every frame but its own; like a socket,
//!   an endpoint that does not keep up loses frames from its full receive queue (counted).
//!
//! A [`Transport`] opens [`Link`]s; a link that fails (interface down, removed) is dropped and the
//! transport opened again by the caller, with backoff.

use std::future::Future;
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use socketcan::id::FdFlags;
use socketcan::{CanAnyFrame, CanFdFrame, EmbeddedFrame, ExtendedId, Id, StandardId};
use tokio::sync::{mpsc, watch};

use super::Frame;
use super::codec::MAX_DATA_BYTES;

/// An open connection to a bus. Both directions work at once through `&self`.
pub trait Link: Send + Sync + 'static {
    /// Sends one frame.
    fn send(&self, frame: &Frame) -> impl Future<Output = io::Result<()>> + Send;
    /// The next frame from the bus. Cancel-safe: a dropped call loses no frame.
    fn recv(&self) -> impl Future<Output = io::Result<Frame>> + Send;
    /// A frame already waiting, without waiting for one (`None` when there is none): lets a
    /// reader drain a burst without a trip through the runtime per frame.
    fn try_recv(&self) -> io::Result<Option<Frame>>;
}

/// Most frames a reader takes with [`Link::try_recv`] after one `recv`, so a flood cannot
/// starve its other work.
pub const DRAIN_MAX_FRAMES: usize = 256;

/// A bus that links can be opened on.
pub trait Transport: Send + Sync + 'static {
    /// The links it opens.
    type Link: Link;
    /// The bus's name as logs and reports give it (`vcan0`, `loopback`).
    fn name(&self) -> &str;
    /// Opens a link. Must be called inside a tokio runtime.
    fn open(&self) -> io::Result<Self::Link>;
}

/// A SocketCAN interface by name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SocketCan {
    interface: String,
}

/// Why a SocketCAN interface cannot be used: bad input, found before a run starts.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InterfaceError {
    /// No network interface has the name.
    #[error("no network interface named {name:?} (none in /sys/class/net; `ip link` lists them)")]
    NotFound {
        /// The name given.
        name: String,
    },
    /// The interface is not a CAN interface.
    #[error(
        "{name:?} is not a CAN interface (its link type is {link_type}, CAN's is {ARPHRD_CAN})"
    )]
    NotCan {
        /// The name given.
        name: String,
        /// Its `ARPHRD_*` link type.
        link_type: u32,
    },
}

/// The link type of CAN interfaces (`ARPHRD_CAN`, linux/if_arp.h).
const ARPHRD_CAN: u32 = 280;

impl SocketCan {
    /// The interface `interface` (opened later, by [`Transport::open`]).
    pub fn new(interface: &str) -> SocketCan {
        SocketCan {
            interface: interface.to_string(),
        }
    }

    /// The interface `interface` if a CAN interface of that name exists now (its link type in
    /// `/sys/class/net/NAME/type`). A link that fails later is reopened with backoff; a name
    /// that never was an interface is a user's mistake, said at once.
    pub fn checked(interface: &str) -> Result<SocketCan, InterfaceError> {
        let not_found = || InterfaceError::NotFound {
            name: interface.to_string(),
        };
        // An interface name is at most 15 bytes, with no '/' (IFNAMSIZ, net/core/dev.c).
        if interface.is_empty()
            || interface.len() > 15
            || interface.contains('/')
            || interface.starts_with('.')
        {
            return Err(not_found());
        }
        let link_type = std::fs::read_to_string(format!("/sys/class/net/{interface}/type"))
            .map_err(|_| not_found())?;
        match link_type.trim().parse::<u32>() {
            Ok(ARPHRD_CAN) => Ok(SocketCan::new(interface)),
            Ok(link_type) => Err(InterfaceError::NotCan {
                name: interface.to_string(),
                link_type,
            }),
            Err(_) => Err(not_found()),
        }
    }
}

/// An open SocketCAN raw socket that takes CAN FD frames too (`CAN_RAW_FD_FRAMES`), so that an
/// FD frame on the bus reaches the reader and is counted, not dropped unseen by the kernel.
pub struct SocketCanLink {
    socket: socketcan::tokio::CanFdSocket,
}

impl Transport for SocketCan {
    type Link = SocketCanLink;

    fn name(&self) -> &str {
        &self.interface
    }

    fn open(&self) -> io::Result<SocketCanLink> {
        let socket = socketcan::tokio::CanFdSocket::open(&self.interface).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("opening CAN interface {}: {e}", self.interface),
            )
        })?;
        enlarge_receive_buffer(&socket);
        Ok(SocketCanLink { socket })
    }
}

/// Receive buffer asked of the kernel: about 10,000 classic frames (a frame's buffer costs
/// the kernel about 800 bytes), so a burst or a stalled reader loses nothing. The default
/// (`net.core.rmem_default`, ~200 KiB) holds a quarter of a second of 1 kHz feedback.
const RECEIVE_BUFFER_BYTES: libc::c_int = 8 << 20;

/// Asks for [`RECEIVE_BUFFER_BYTES`]: past `net.core.rmem_max` with `SO_RCVBUFFORCE` (root),
/// else up to that limit. Best effort: a refusal leaves the default.
fn enlarge_receive_buffer(socket: &impl std::os::fd::AsRawFd) {
    let fd = socket.as_raw_fd();
    let size = RECEIVE_BUFFER_BYTES;
    let set = |option| {
        // SAFETY: `fd` is an open socket; the option value is a c_int of the given length.
        unsafe {
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                option,
                (&raw const size).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        }
    };
    if set(libc::SO_RCVBUFFORCE) != 0 {
        set(libc::SO_RCVBUF);
    }
}

/// The id of `frame` as `socketcan` has it.
fn socketcan_id(frame: &Frame) -> io::Result<Id> {
    let bad = |what: String| io::Error::new(io::ErrorKind::InvalidInput, what);
    Ok(if frame.extended {
        ExtendedId::new(frame.id)
            .ok_or_else(|| bad(format!("0x{:X} is not a 29-bit id", frame.id)))?
            .into()
    } else {
        u16::try_from(frame.id)
            .ok()
            .and_then(StandardId::new)
            .ok_or_else(|| bad(format!("0x{:X} is not an 11-bit id", frame.id)))?
            .into()
    })
}

/// The `socketcan` frame of `frame`: a classic frame, or an FD frame (its length rounded up
/// to the next length FD has, zero-padded).
pub fn to_socketcan(frame: &Frame) -> io::Result<CanAnyFrame> {
    let bad = |what: String| io::Error::new(io::ErrorKind::InvalidInput, what);
    let id = socketcan_id(frame)?;
    let len = usize::from(frame.len);
    if frame.fd {
        return frame
            .data
            .get(..len)
            .and_then(|data| CanFdFrame::with_flags(id, data, FdFlags::empty()))
            .map(CanAnyFrame::Fd)
            .ok_or_else(|| bad(format!("an FD frame has at most 64 bytes, not {len}")));
    }
    let built = if frame.remote {
        socketcan::CanFrame::new_remote(id, len)
    } else {
        frame
            .data
            .get(..len)
            .and_then(|data| socketcan::CanFrame::new(id, data))
    };
    built
        .map(CanAnyFrame::from)
        .ok_or_else(|| bad(format!("a classic frame has at most 8 bytes, not {len}")))
}

/// The frame of a `socketcan` frame, classic or FD (error frames keep their error class as
/// the id).
pub fn from_socketcan(frame: &CanAnyFrame) -> Frame {
    let (id, extended) = match frame.id() {
        Id::Standard(s) => (u32::from(s.as_raw()), false),
        Id::Extended(e) => (e.as_raw(), true),
    };
    let mut data = [0u8; MAX_DATA_BYTES];
    let payload = frame.data();
    let n = payload.len().min(MAX_DATA_BYTES);
    data[..n].copy_from_slice(&payload[..n]);
    let fd = matches!(frame, CanAnyFrame::Fd(_));
    let len = if fd { n } else { frame.dlc().min(8) };
    Frame {
        id,
        extended,
        remote: frame.is_remote_frame(),
        fd,
        len: u8::try_from(len).unwrap_or(8),
        data,
    }
}

impl Link for SocketCanLink {
    async fn send(&self, frame: &Frame) -> io::Result<()> {
        let f = to_socketcan(frame)?;
        self.socket.write_frame(&f).await
    }

    async fn recv(&self) -> io::Result<Frame> {
        let f = self.socket.read_frame().await?;
        Ok(from_socketcan(&f))
    }

    fn try_recv(&self) -> io::Result<Option<Frame>> {
        match self.socket.try_read_frame() {
            Ok(f) => Ok(Some(from_socketcan(&f))),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e),
        }
    }
}

/// Frames an endpoint of a [`Loopback`] bus holds before it loses them.
pub const LOOPBACK_QUEUE_FRAMES: usize = 8192;

struct Endpoint {
    id: u64,
    tx: mpsc::Sender<Frame>,
}

struct Bus {
    endpoints: Mutex<Vec<Endpoint>>,
    next_id: AtomicU64,
    lost: AtomicU64,
    up: watch::Sender<bool>,
}

/// An in-process CAN bus. Clones are the same bus.
#[derive(Clone)]
pub struct Loopback {
    bus: Arc<Bus>,
}

impl Default for Loopback {
    fn default() -> Self {
        Self::new()
    }
}

impl Loopback {
    /// A bus with no endpoints, up.
    pub fn new() -> Loopback {
        Loopback {
            bus: Arc::new(Bus {
                endpoints: Mutex::new(Vec::new()),
                next_id: AtomicU64::new(0),
                lost: AtomicU64::new(0),
                up: watch::Sender::new(true),
            }),
        }
    }

    /// Takes the bus down (open links fail, opening fails) or brings it up: a test's hand on
    /// the interface.
    pub fn set_up(&self, up: bool) {
        self.bus.up.send_replace(up);
    }

    /// Frames lost so far because a receiving endpoint's queue was full.
    pub fn lost_frames(&self) -> u64 {
        self.bus.lost.load(Ordering::Relaxed)
    }
}

/// One endpoint of a [`Loopback`] bus.
pub struct LoopbackLink {
    bus: Arc<Bus>,
    id: u64,
    rx: tokio::sync::Mutex<mpsc::Receiver<Frame>>,
    up: watch::Receiver<bool>,
}

fn down_error() -> io::Error {
    io::Error::new(io::ErrorKind::NotConnected, "the loopback bus is down")
}

impl Transport for Loopback {
    type Link = LoopbackLink;

    fn name(&self) -> &str {
        "loopback"
    }

    fn open(&self) -> io::Result<LoopbackLink> {
        if !*self.bus.up.borrow() {
            return Err(down_error());
        }
        let (tx, rx) = mpsc::channel(LOOPBACK_QUEUE_FRAMES);
        let id = self.bus.next_id.fetch_add(1, Ordering::Relaxed);
        self.bus
            .endpoints
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(Endpoint { id, tx });
        Ok(LoopbackLink {
            bus: Arc::clone(&self.bus),
            id,
            rx: tokio::sync::Mutex::new(rx),
            up: self.bus.up.subscribe(),
        })
    }
}

impl Drop for LoopbackLink {
    fn drop(&mut self) {
        self.bus
            .endpoints
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .retain(|e| e.id != self.id);
    }
}

impl Link for LoopbackLink {
    async fn send(&self, frame: &Frame) -> io::Result<()> {
        if !*self.up.borrow() {
            return Err(down_error());
        }
        let endpoints = self
            .bus
            .endpoints
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        for e in endpoints.iter().filter(|e| e.id != self.id) {
            if e.tx.try_send(*frame).is_err() {
                self.bus.lost.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }

    async fn recv(&self) -> io::Result<Frame> {
        let mut up = self.up.clone();
        let mut rx = self.rx.lock().await;
        tokio::select! {
            frame = rx.recv() => frame.ok_or_else(down_error),
            _ = up.wait_for(|up| !*up) => Err(down_error()),
        }
    }

    fn try_recv(&self) -> io::Result<Option<Frame>> {
        if !*self.up.borrow() {
            return Err(down_error());
        }
        // Only `recv` holds the lock, and not across a `try_recv` of the same reader.
        let Ok(mut rx) = self.rx.try_lock() else {
            return Ok(None);
        };
        match rx.try_recv() {
            Ok(f) => Ok(Some(f)),
            Err(mpsc::error::TryRecvError::Empty) => Ok(None),
            Err(mpsc::error::TryRecvError::Disconnected) => Err(down_error()),
        }
    }
}

/// How often an endpoint polls its link and queues (tokio's timer resolution).
pub const POLL_PERIOD: Duration = Duration::from_millis(1);

/// Takes up to [`DRAIN_MAX_FRAMES`] frames already waiting on `link`.
pub fn drain<L: Link>(link: &L, mut on_frame: impl FnMut(&Frame)) -> io::Result<()> {
    for _ in 0..DRAIN_MAX_FRAMES {
        match link.try_recv()? {
            Some(f) => on_frame(&f),
            None => break,
        }
    }
    Ok(())
}
