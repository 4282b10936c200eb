//! The live view: a run, or a logged run, served over the Foxglove WebSocket protocol with
//! Foxglove's own SDK (the `foxglove` crate), on the log's own channels and schemas, plus 3-D
//! scenes of the machine ([`scene`]).
//!
//! The view is fed from the logger's thread ([`LiveFeed`], a [`LogTap`]): the solver never
//! waits for it. Each message the log writes is offered to the view; state-like channels are
//! decimated to [`LiveOptions::state_rate_hz`], events and commands all go. The SDK queues each
//! client's messages in an outbox of [`LiveOptions::backlog`] messages and, when a slow client
//! lets it fill, drops the oldest. It does not say how many; it logs that a client's outbox is
//! full (at most once per 30 s), and [`LiveReport::outbox_full_reports`] counts those reports.
//!
//! The SDK can write MCAP too; the project keeps one writer, the `mcap` crate's in
//! [`crate::log`], which the log's corruption tests, recovery and summary metadata are built on.

pub mod playback;
pub mod scene;

use std::collections::BTreeMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Once};
use std::time::{Duration, Instant};

use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{Channel as TypedChannel, WebSocketServerHandle};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde::Serialize;

use crate::emulator::record::{StateSample, flags};
use crate::log::run_log::{CHANNELS, LogTap, TOPIC_COMMANDS, TOPIC_EVENTS};
use crate::sim::reduced::BEARINGS;
use scene::{SceneBuilder, SceneGeometry, SceneInput};

/// Default address of `--live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// Topic of the machine's 3-D scene.
pub const TOPIC_SCENE: &str = "/scene/machine";
/// Topics of the orbit scenes, one per auxiliary bearing.
pub const TOPIC_ORBIT_SCENES: [&str; BEARINGS] = ["/scene/orbit_a", "/scene/orbit_b"];
/// Topic of the verdict's checks, published as the run ends.
pub const TOPIC_VERDICT: &str = "/verdict";

const SCHEMA_VERDICT: &str = r#"{"type":"object","title":"touchdown.VerdictCheck","properties":{"time_s":{"type":"number"},"scenario":{"type":"string"},"status":{"type":"string","description":"the run's verdict: PASS, FAIL or INCONCLUSIVE"},"check":{"type":"string"},"exercised":{"type":"boolean"},"pass":{"type":"boolean"},"expected":{"type":"string"},"actual":{"type":"string"},"untrusted":{"type":["string","null"]}}}"#;

/// Errors of the live view.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not host:port.
    #[error("live view address {addr:?}: {reason}")]
    Address {
        /// As given.
        addr: String,
        /// What is wrong.
        reason: String,
    },
    /// The server could not start (port taken, no permission).
    #[error("starting the live view on {addr}: {cause}")]
    Start {
        /// Where.
        addr: String,
        /// Why.
        cause: String,
    },
    /// A channel could not be made.
    #[error("live view channel {topic}: {cause}")]
    Channel {
        /// Its topic.
        topic: String,
        /// Why.
        cause: String,
    },
    /// A rate is not a positive number.
    #[error("{option}: {value} is not a positive rate")]
    Rate {
        /// The option.
        option: &'static str,
        /// Its value.
        value: f64,
    },
}

/// How to serve the view.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// host:port to listen on; port 0 takes a free one.
    pub addr: String,
    /// Rate of the state-like channels (rotor, contacts, damper, thermal, timing, CAN frames).
    pub state_rate_hz: f64,
    /// Rate of the 3-D scenes.
    pub scene_rate_hz: f64,
    /// How much of each journal's orbit the orbit scenes keep.
    pub trail_s: f64,
    /// Messages each client's outbox holds before the SDK drops the oldest.
    pub backlog: usize,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            addr: DEFAULT_ADDR.to_string(),
            state_rate_hz: 1000.0,
            scene_rate_hz: 30.0,
            trail_s: 0.05,
            backlog: 4096,
        }
    }
}

impl LiveOptions {
    fn check(&self) -> Result<SocketAddr, LiveError> {
        for (option, value) in [
            ("--live-rate-hz", self.state_rate_hz),
            ("--live-scene-hz", self.scene_rate_hz),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LiveError::Rate { option, value });
            }
        }
        let bad = |reason: String| LiveError::Address {
            addr: self.addr.clone(),
            reason,
        };
        self.addr
            .to_socket_addrs()
            .map_err(|e| bad(e.to_string()))?
            .next()
            .ok_or_else(|| bad("resolves to no address".into()))
    }
}

/// What the view did, for the run's report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LiveReport {
    /// The address served.
    pub url: String,
    /// Clients that connected.
    pub clients: u64,
    /// Subscriptions clients made.
    pub subscriptions: u64,
    /// Messages the log offered to the view.
    pub offered: u64,
    /// Of those, messages published on their channel (to every subscribed client).
    pub published: u64,
    /// Messages left out by the decimation to the state rate.
    pub decimated: u64,
    /// Published messages per topic, the scenes' and the verdict's included.
    pub published_by_topic: BTreeMap<String, u64>,
    /// 3-D scene updates published (machine and orbits together).
    pub scenes: u64,
    /// The SDK's reports that a client's outbox was full and its oldest messages dropped (it
    /// makes at most one such report per 30 s, and does not count the messages).
    pub outbox_full_reports: u64,
    /// The size of each client's outbox, in messages.
    pub backlog: usize,
}

/// The SDK's "outbox for client … full" reports, counted by [`OutboxWatch`].
static OUTBOX_FULL_REPORTS: AtomicU64 = AtomicU64::new(0);

/// A `tracing` subscriber that sees only the SDK's events and counts its full-outbox reports.
struct OutboxWatch;

struct MessageText(String);

impl tracing::field::Visit for MessageText {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl tracing::Subscriber for OutboxWatch {
    fn enabled(&self, metadata: &tracing::Metadata<'_>) -> bool {
        metadata.is_event()
            && metadata.target().starts_with("foxglove")
            && *metadata.level() <= tracing::Level::INFO
    }

    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        tracing::span::Id::from_u64(1)
    }

    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}

    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}

    fn event(&self, event: &tracing::Event<'_>) {
        let mut text = MessageText(String::new());
        event.record(&mut text);
        if text.0.contains("outbox for client") && text.0.contains("full") {
            OUTBOX_FULL_REPORTS.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn enter(&self, _: &tracing::span::Id) {}

    fn exit(&self, _: &tracing::span::Id) {}
}

/// Installs [`OutboxWatch`] as the process's `tracing` subscriber, once; a subscriber someone
/// else installed first is left in place.
fn watch_outboxes() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = tracing::subscriber::set_global_default(OutboxWatch);
    });
}

/// Counters shared by the server, its feed and its listener.
#[derive(Debug, Default)]
struct Counters {
    clients: AtomicU64,
    subscriptions: AtomicU64,
    subscribed_now: AtomicU64,
    offered: AtomicU64,
    decimated: AtomicU64,
    scenes: AtomicU64,
}

struct Listener {
    counters: Arc<Counters>,
    playback: Option<Arc<playback::Control>>,
}

impl ServerListener for Listener {
    fn on_client_connect(&self) {
        self.counters.clients.fetch_add(1, Ordering::Relaxed);
    }

    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.counters.subscriptions.fetch_add(1, Ordering::Relaxed);
        self.counters.subscribed_now.fetch_add(1, Ordering::Relaxed);
    }

    fn on_unsubscribe(&self, _client: Client, _channel: ChannelView) {
        self.counters.subscribed_now.fetch_sub(1, Ordering::Relaxed);
    }

    fn on_playback_control_request(
        &self,
        request: foxglove::websocket::PlaybackControlRequest,
    ) -> Option<foxglove::websocket::PlaybackState> {
        self.playback.as_ref().map(|p| p.request(&request))
    }
}

/// A channel of the view and what it has published.
struct LiveChannel {
    topic: String,
    channel: Arc<RawChannel>,
    published: AtomicU64,
}

impl LiveChannel {
    fn log(&self, log_time_ns: u64, bytes: &[u8]) {
        self.channel
            .log_with_meta(bytes, PartialMetadata::with_log_time(log_time_ns));
        self.published.fetch_add(1, Ordering::Relaxed);
    }
}

/// The scene channels.
struct SceneChannels {
    machine: TypedChannel<foxglove::schemas::SceneUpdate>,
    orbits: [TypedChannel<foxglove::schemas::SceneUpdate>; BEARINGS],
}

/// A running view: the server, its channels and its figures.
pub struct LiveServer {
    // Declared before the runtime, so it stops while the runtime still runs.
    handle: Option<Arc<WebSocketServerHandle>>,
    runtime: tokio::runtime::Runtime,
    // The server holds its context weakly: the view keeps it.
    _context: Arc<Context>,
    channels: Arc<Vec<LiveChannel>>,
    scenes: Arc<SceneChannels>,
    verdict: Arc<RawChannel>,
    verdict_published: u64,
    counters: Arc<Counters>,
    options: LiveOptions,
    url: String,
}

/// One channel to serve: topic, schema name, schema encoding, schema and message encoding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`).
    pub schema_encoding: String,
    /// Schema.
    pub schema: Vec<u8>,
    /// Message encoding (`json`).
    pub message_encoding: String,
}

/// The run log's channels ([`CHANNELS`]) as specs.
pub fn run_log_channels() -> Vec<ChannelSpec> {
    CHANNELS
        .iter()
        .map(|(topic, name, schema)| ChannelSpec {
            topic: topic.to_string(),
            schema_name: name.to_string(),
            schema_encoding: "jsonschema".into(),
            schema: schema.as_bytes().to_vec(),
            message_encoding: "json".into(),
        })
        .collect()
}

impl LiveServer {
    /// Starts serving `channels` (plus the scenes and the verdict) at `options.addr`. With
    /// `playback`, the server offers Foxglove's playback control over `time_range_ns`.
    pub fn start(
        options: &LiveOptions,
        channels: &[ChannelSpec],
        playback: Option<(Arc<playback::Control>, (u64, u64))>,
    ) -> Result<Self, LiveError> {
        let addr = options.check()?;
        watch_outboxes();
        let start_error = |cause: String| LiveError::Start {
            addr: options.addr.clone(),
            cause,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("touchdown-live")
            .enable_all()
            .build()
            .map_err(|e| start_error(e.to_string()))?;
        let context = Context::new();
        let channel_error = |topic: &str, e: foxglove::FoxgloveError| LiveError::Channel {
            topic: topic.to_string(),
            cause: e.to_string(),
        };
        let mut live = Vec::with_capacity(channels.len());
        for spec in channels {
            let channel = ChannelBuilder::new(spec.topic.clone())
                .context(&context)
                .message_encoding(spec.message_encoding.clone())
                .schema(Schema::new(
                    spec.schema_name.clone(),
                    spec.schema_encoding.clone(),
                    spec.schema.clone(),
                ))
                .build_raw()
                .map_err(|e| channel_error(&spec.topic, e))?;
            live.push(LiveChannel {
                topic: spec.topic.clone(),
                channel,
                published: AtomicU64::new(0),
            });
        }
        let verdict = ChannelBuilder::new(TOPIC_VERDICT)
            .context(&context)
            .message_encoding("json")
            .schema(Schema::new(
                "touchdown.VerdictCheck",
                "jsonschema",
                SCHEMA_VERDICT.as_bytes().to_vec(),
            ))
            .build_raw()
            .map_err(|e| channel_error(TOPIC_VERDICT, e))?;
        let scene_channel = |topic: &str| ChannelBuilder::new(topic).context(&context).build();
        let scenes = SceneChannels {
            machine: scene_channel(TOPIC_SCENE),
            orbits: TOPIC_ORBIT_SCENES.map(scene_channel),
        };
        let counters = Arc::new(Counters::default());
        let mut capabilities = vec![Capability::Time];
        let mut server = WebSocketServer::new()
            .name(format!("touchdown {}", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .message_backlog_size(options.backlog.max(1))
            .tokio_runtime(runtime.handle());
        let control = playback.as_ref().map(|(c, _)| Arc::clone(c));
        if let Some((_, (start, end))) = playback {
            capabilities.push(Capability::PlaybackControl);
            server = server.playback_time_range(start, end);
        }
        let handle = server
            .capabilities(capabilities)
            .listener(Arc::new(Listener {
                counters: Arc::clone(&counters),
                playback: control,
            }))
            .start_blocking()
            .map_err(|e| start_error(e.to_string()))?;
        let url = format!("ws://{}:{}", addr.ip(), handle.port());
        Ok(Self {
            handle: Some(Arc::new(handle)),
            runtime,
            _context: context,
            channels: Arc::new(live),
            scenes: Arc::new(scenes),
            verdict,
            verdict_published: 0,
            counters,
            options: options.clone(),
            url,
        })
    }

    /// The address clients connect to, `ws://host:port`.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Waits until some client has subscribed to a channel and then `settle` more (for its
    /// other subscriptions), or until `timeout`; true if one did.
    pub fn wait_for_subscriber(&self, timeout: Duration, settle: Duration) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if self.counters.subscribed_now.load(Ordering::Relaxed) > 0 {
                std::thread::sleep(settle);
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// The feed that the log's thread drives; `geometry` draws the scenes (none without it).
    pub fn feed(&self, geometry: Option<SceneGeometry>) -> LiveFeed {
        let period = |rate_hz: f64| (1e9 / rate_hz).round() as u64;
        LiveFeed {
            channels: Arc::clone(&self.channels),
            decimators: self
                .channels
                .iter()
                .map(|c| {
                    let every = c.topic == TOPIC_EVENTS || c.topic == TOPIC_COMMANDS;
                    Decimator::new(if every {
                        0
                    } else {
                        period(self.options.state_rate_hz)
                    })
                })
                .collect(),
            scenes: geometry.map(|g| SceneFeed {
                builder: SceneBuilder::new(g, self.options.trail_s),
                channels: Arc::clone(&self.scenes),
                decimator: Decimator::new(period(self.options.scene_rate_hz)),
            }),
            clock: Decimator::new(period(self.options.scene_rate_hz)),
            handle: self.handle.clone(),
            counters: Arc::clone(&self.counters),
        }
    }

    /// Publishes each check of `verdict` (a [`crate::emulator::verdict::Verdict`] as JSON, as
    /// the run's report and the log's summary hold it) on [`TOPIC_VERDICT`] at `time_s`.
    pub fn publish_verdict(&mut self, verdict: &serde_json::Value, time_s: f64) {
        let t = log_time_ns(time_s);
        let field = |key: &str| verdict.get(key).cloned().unwrap_or_default();
        let checks = verdict
            .get("checks")
            .and_then(serde_json::Value::as_array)
            .map_or(&[][..], Vec::as_slice);
        for c in checks {
            let get = |key: &str| c.get(key).cloned().unwrap_or_default();
            let message = serde_json::json!({
                "time_s": time_s,
                "scenario": field("scenario"),
                "status": field("status"),
                "check": get("name"),
                "exercised": get("exercised"),
                "pass": get("pass"),
                "expected": get("expected"),
                "actual": get("actual"),
                "untrusted": get("untrusted"),
            });
            self.verdict.log_with_meta(
                message.to_string().as_bytes(),
                PartialMetadata::with_log_time(t),
            );
            self.verdict_published += 1;
        }
    }

    /// Tells clients the current time (Foxglove's clock follows it).
    pub fn broadcast_time(&self, time_ns: u64) {
        if let Some(h) = &self.handle {
            h.broadcast_time(time_ns);
        }
    }

    /// Tells clients the playback state.
    pub fn broadcast_playback_state(&self, state: foxglove::websocket::PlaybackState) {
        if let Some(h) = &self.handle {
            h.broadcast_playback_state(state);
        }
    }

    /// The figures so far.
    pub fn report(&self) -> LiveReport {
        let c = &self.counters;
        let mut by_topic: BTreeMap<String, u64> = self
            .channels
            .iter()
            .map(|ch| (ch.topic.clone(), ch.published.load(Ordering::Relaxed)))
            .collect();
        let published = by_topic.values().sum();
        let scenes = c.scenes.load(Ordering::Relaxed);
        by_topic.insert(TOPIC_SCENE.into(), scenes / (1 + BEARINGS as u64));
        for t in TOPIC_ORBIT_SCENES {
            by_topic.insert(t.into(), scenes / (1 + BEARINGS as u64));
        }
        by_topic.insert(TOPIC_VERDICT.into(), self.verdict_published);
        LiveReport {
            url: self.url.clone(),
            clients: c.clients.load(Ordering::Relaxed),
            subscriptions: c.subscriptions.load(Ordering::Relaxed),
            offered: c.offered.load(Ordering::Relaxed),
            published,
            decimated: c.decimated.load(Ordering::Relaxed),
            published_by_topic: by_topic,
            scenes,
            outbox_full_reports: OUTBOX_FULL_REPORTS.load(Ordering::Relaxed),
            backlog: self.options.backlog,
        }
    }

    /// Serves `linger` more (so clients get the last messages), stops the server, and reports.
    pub fn finish(mut self, linger: Duration) -> LiveReport {
        std::thread::sleep(linger);
        let report = self.report();
        if let Some(handle) = self.handle.take().and_then(|h| Arc::try_unwrap(h).ok()) {
            let shutdown = handle.stop();
            let _ = self.runtime.block_on(async {
                tokio::time::timeout(Duration::from_secs(2), shutdown.wait()).await
            });
        }
        report
    }
}

/// Simulated seconds as log time in nanoseconds (negative and NaN become 0).
fn log_time_ns(time_s: f64) -> u64 {
    (time_s * 1e9).round().max(0.0) as u64
}

/// Lets a message through once per period of log time (every message with period 0).
#[derive(Debug, Clone, Copy)]
struct Decimator {
    period_ns: u64,
    next_ns: Option<u64>,
}

impl Decimator {
    fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: None,
        }
    }

    /// Whether the message at `t_ns` goes. The times it lets through keep to a grid of the
    /// period (with a hundredth of a period of slack for rounding), so a stream faster than the
    /// rate is thinned to exactly the rate; after a gap the grid starts again, and a time going
    /// back (a seek) starts it over.
    fn take(&mut self, t_ns: u64) -> bool {
        let period = self.period_ns;
        let slack = period / 100;
        let next = match self.next_ns {
            None => t_ns,
            Some(next) if t_ns + slack < next => {
                if t_ns + period < next {
                    t_ns // went back
                } else {
                    return false;
                }
            }
            Some(next) if t_ns >= next + period => t_ns,
            Some(next) => next,
        };
        self.next_ns = Some(next + period);
        true
    }
}

struct SceneFeed {
    builder: SceneBuilder,
    channels: Arc<SceneChannels>,
    decimator: Decimator,
}

impl SceneFeed {
    /// Adds `input` to the trails and, when due and watched, publishes the scenes.
    fn push(&mut self, input: &SceneInput, counters: &Counters) {
        self.builder.push(input);
        let c = &self.channels;
        let watched = c.machine.has_sinks() || c.orbits.iter().any(|o| o.has_sinks());
        if !self.decimator.take(input.time_ns) || !watched {
            return;
        }
        let meta = || PartialMetadata::with_log_time(input.time_ns);
        c.machine
            .log_with_meta(&self.builder.machine(input), meta());
        for (b, o) in c.orbits.iter().enumerate() {
            o.log_with_meta(&self.builder.orbit(b, input), meta());
        }
        counters
            .scenes
            .fetch_add(1 + BEARINGS as u64, Ordering::Relaxed);
    }

    fn clear(&mut self) {
        self.builder.clear();
        self.decimator = Decimator::new(self.decimator.period_ns);
    }
}

/// What the log's thread hands each written message to: it publishes them, decimated, and
/// draws the scenes from the state samples.
pub struct LiveFeed {
    channels: Arc<Vec<LiveChannel>>,
    decimators: Vec<Decimator>,
    scenes: Option<SceneFeed>,
    /// When clients are next told the time (at the scene rate, with or without scenes).
    clock: Decimator,
    handle: Option<Arc<WebSocketServerHandle>>,
    counters: Arc<Counters>,
}

impl LiveFeed {
    /// Offers one message on `topic`; a topic the view does not serve is ignored.
    pub fn offer(&mut self, topic: &str, log_time_ns: u64, bytes: &[u8]) {
        let Some(i) = self.channels.iter().position(|c| c.topic == topic) else {
            return;
        };
        self.counters.offered.fetch_add(1, Ordering::Relaxed);
        if self.decimators[i].take(log_time_ns) {
            self.channels[i].log(log_time_ns, bytes);
        } else {
            self.counters.decimated.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Draws the scenes at `input` when due, and tells clients the time.
    pub fn scene(&mut self, input: &SceneInput) {
        if let Some(s) = self.scenes.as_mut() {
            s.push(input, &self.counters);
        }
        if self.clock.take(input.time_ns)
            && let Some(h) = &self.handle
        {
            h.broadcast_time(input.time_ns);
        }
    }

    /// Starts the decimation and the trails over (after a seek).
    pub fn restart(&mut self) {
        for d in &mut self.decimators {
            *d = Decimator::new(d.period_ns);
        }
        if let Some(s) = self.scenes.as_mut() {
            s.clear();
        }
        self.clock = Decimator::new(self.clock.period_ns);
    }
}

impl LogTap for LiveFeed {
    fn message(&mut self, topic: &'static str, log_time_ns: u64, json: &[u8]) {
        self.offer(topic, log_time_ns, json);
    }

    fn state(&mut self, s: &StateSample) {
        self.scene(&SceneInput {
            time_ns: log_time_ns(s.sim_time_s),
            journal_xy_m: s.journal_xy_m,
            outer_xy_m: s.outer_xy_m,
            contact: [
                s.flags & flags::CONTACT_A != 0,
                s.flags & flags::CONTACT_B != 0,
            ],
            spin_angle_rad: s.spin_angle_rad,
            spin_speed_rpm: s.spin_speed_rad_s * 30.0 / std::f64::consts::PI,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_a_stream_at_its_rate_and_thins_a_faster_one() {
        let mut d = Decimator::new(1_000_000);
        // At exactly 1 kHz, with rounding jitter of ±1 ns: every message goes.
        let kept = (0..1000u64)
            .filter(|i| d.take(i * 1_000_000 + (i % 3)))
            .count();
        assert_eq!(kept, 1000);
        // At 10 kHz: one in ten.
        let mut d = Decimator::new(1_000_000);
        let kept = (0..10_000u64).filter(|i| d.take(i * 100_000)).count();
        assert_eq!(kept, 1000);
        // A time going back starts over rather than holding everything back.
        assert!(d.take(0));
        let mut every = Decimator::new(0);
        assert!((0..5).all(|_| every.take(7)));
    }
}
