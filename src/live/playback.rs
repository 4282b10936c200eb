//! `touchdown replay RUN.mcap --live`: a logged run served like a running one, at its logged
//! pace, with Foxglove's playback control (play, pause, speed, seek). The scenes are drawn from
//! the logged `/rotor/state` and `/ab/contact`, the verdict's checks come from the log's
//! summary when playback reaches the end.

use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use foxglove::websocket::{PlaybackCommand, PlaybackControlRequest, PlaybackState, PlaybackStatus};
use serde::Serialize;

use super::scene::{SceneGeometry, SceneInput};
use super::{ChannelSpec, LiveError, LiveOptions, LiveReport, LiveServer};
use crate::log::LogError;
use crate::log::read::{LogContents, metadata, read_contents, run_config};
use crate::log::run_log::{TOPIC_CONTACT, TOPIC_ROTOR, TOPIC_TIMING};
use crate::sim::reduced::BEARINGS;

/// Errors of a live replay.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The view could not be served.
    #[error(transparent)]
    Live(#[from] LiveError),
    /// The log has no message to play.
    #[error("{path}: no message to play")]
    Empty {
        /// The log.
        path: String,
    },
}

/// What the player does when nobody asks otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaybackOptions {
    /// Speed-up over the logged pace.
    pub rate: f64,
    /// Start over after the end.
    pub repeat: bool,
    /// Wait this long for a client to subscribe before playing (0: play at once).
    pub wait_s: f64,
}

/// What a live replay did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlaybackReport {
    /// The log.
    pub path: String,
    /// Messages in the log that play (all but `/rt/timing`, whose log time is the loop's
    /// clock, not simulated time).
    pub messages: u64,
    /// Log time span played, first and last message.
    pub start_ns: u64,
    /// Last message.
    pub end_ns: u64,
    /// Times playback reached the end.
    pub passes: u64,
    /// Seeks clients asked for.
    pub seeks: u64,
    /// The view's figures.
    pub live: LiveReport,
}

#[derive(Debug, Clone, Copy)]
struct ControlState {
    playing: bool,
    ended: bool,
    speed: f64,
    now_ns: u64,
    seek_ns: Option<u64>,
}

/// The playback state Foxglove's controls act on, shared by the server's listener and the
/// player.
#[derive(Debug)]
pub struct Control {
    state: Mutex<ControlState>,
    range_ns: (u64, u64),
}

impl Control {
    /// Paused at the start of `range_ns`, at `speed`.
    pub fn new(range_ns: (u64, u64), speed: f64) -> Arc<Self> {
        Arc::new(Self {
            state: Mutex::new(ControlState {
                playing: false,
                ended: false,
                speed,
                now_ns: range_ns.0,
                seek_ns: None,
            }),
            range_ns,
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, ControlState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn state_of(s: &ControlState, did_seek: bool, request_id: Option<String>) -> PlaybackState {
        PlaybackState {
            status: match (s.ended, s.playing) {
                (true, _) => PlaybackStatus::Ended,
                (false, true) => PlaybackStatus::Playing,
                (false, false) => PlaybackStatus::Paused,
            },
            current_time: s.now_ns,
            playback_speed: s.speed as f32,
            did_seek,
            request_id,
        }
    }

    /// Applies a client's request: play or pause, speed, and a seek (clamped to the log's
    /// span). Play at the end starts over.
    pub fn request(&self, r: &PlaybackControlRequest) -> PlaybackState {
        let mut s = self.lock();
        s.playing = r.playback_command == PlaybackCommand::Play;
        let speed = f64::from(r.playback_speed);
        if speed.is_finite() && speed > 0.0 {
            s.speed = speed;
        }
        let seek = match r.seek_time {
            Some(t) => Some(t.clamp(self.range_ns.0, self.range_ns.1)),
            None if s.ended && s.playing => Some(self.range_ns.0),
            None => None,
        };
        if let Some(t) = seek {
            s.seek_ns = Some(t);
            s.now_ns = t;
            s.ended = false;
        }
        Self::state_of(&s, seek.is_some(), Some(r.request_id.clone()))
    }

    fn play(&self) {
        self.lock().playing = true;
    }
}

/// The scene's state from the logged state messages of one time.
#[derive(Debug, Default)]
struct SceneFromLog {
    input: SceneInput,
    rotor_at_ns: Option<u64>,
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v.get(key)
        .and_then(serde_json::Value::as_f64)
        .unwrap_or(0.0)
}

impl SceneFromLog {
    /// Takes a `/rotor/state` or `/ab/contact` message; the scene's input once both of one time
    /// are in.
    fn take(&mut self, topic: &str, log_time_ns: u64, data: &[u8]) -> Option<SceneInput> {
        let v: serde_json::Value = serde_json::from_slice(data).ok()?;
        let array = |key: &str| v.get(key).and_then(serde_json::Value::as_array).cloned();
        if topic == TOPIC_ROTOR {
            let journals = array("journals")?;
            for (b, j) in journals.iter().take(BEARINGS).enumerate() {
                self.input.journal_xy_m[b] = [number(j, "x_um") * 1e-6, number(j, "y_um") * 1e-6];
            }
            let flag = |k: &str| {
                v.get("flags")
                    .and_then(|f| f.get(k))
                    .and_then(serde_json::Value::as_bool)
                    .unwrap_or(false)
            };
            self.input.contact = [flag("contact_a"), flag("contact_b")];
            self.input.spin_angle_rad = number(&v, "spin_angle_rad");
            self.input.spin_speed_rpm = number(&v, "spin_speed_rpm");
            self.input.time_ns = log_time_ns;
            self.rotor_at_ns = Some(log_time_ns);
            None
        } else if topic == TOPIC_CONTACT && self.rotor_at_ns == Some(log_time_ns) {
            for (b, c) in array("bearings")?.iter().take(BEARINGS).enumerate() {
                self.input.outer_xy_m[b] = [
                    number(c, "outer_x_um") * 1e-6,
                    number(c, "outer_y_um") * 1e-6,
                ];
            }
            Some(self.input)
        } else {
            None
        }
    }
}

/// The log's messages that play, in log-time order (file order among equal times).
fn playable(contents: &mut LogContents) -> Vec<usize> {
    let timing = contents
        .channels
        .iter()
        .position(|c| c.topic == TOPIC_TIMING);
    let mut order: Vec<usize> = (0..contents.messages.len())
        .filter(|&i| Some(contents.messages[i].channel) != timing)
        .collect();
    order.sort_by_key(|&i| contents.messages[i].log_time_ns);
    order
}

/// Serves the log at `path` until `stop` says so: plays it from the start at `options.rate`
/// (after a client subscribes, when `options.wait_s` > 0) and then does what clients ask.
/// `on_ready` gets the server's address before anything plays.
pub fn serve(
    path: &Path,
    live: &LiveOptions,
    options: &PlaybackOptions,
    stop: impl Fn() -> bool,
    on_ready: impl FnOnce(&str),
) -> Result<PlaybackReport, PlaybackError> {
    let mut contents = read_contents(path)?;
    let order = playable(&mut contents);
    let time = |k: usize| contents.messages[order[k]].log_time_ns;
    let (Some(first), Some(last)) = (order.first(), order.last()) else {
        return Err(PlaybackError::Empty {
            path: path.display().to_string(),
        });
    };
    let range = (
        contents.messages[*first].log_time_ns,
        contents.messages[*last].log_time_ns,
    );
    // Not a touchdown log (no configuration): no scenes, the rest still plays.
    let geometry = run_config(path).ok().as_ref().and_then(SceneGeometry::of);
    let verdict = metadata(path, "touchdown.summary")?
        .and_then(|m| m.get("summary_json").cloned())
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|s| s.get("verdict").cloned())
        .filter(|v| !v.is_null());
    let specs: Vec<ChannelSpec> = contents
        .channels
        .iter()
        .filter(|c| c.topic != TOPIC_TIMING)
        .map(|c| ChannelSpec {
            topic: c.topic.clone(),
            schema_name: c.schema_name.clone(),
            schema_encoding: c.schema_encoding.clone(),
            schema: c.schema.clone(),
            message_encoding: c.message_encoding.clone(),
        })
        .collect();
    let control = Control::new(range, options.rate);
    let mut server = LiveServer::start(live, &specs, Some((Arc::clone(&control), range)))?;
    on_ready(server.url());
    let mut feed = server.feed(geometry);
    if options.wait_s > 0.0 {
        server.wait_for_subscriber(
            Duration::from_secs_f64(options.wait_s),
            Duration::from_millis(200),
        );
    }
    control.play();
    let mut report = PlaybackReport {
        path: path.display().to_string(),
        messages: order.len() as u64,
        start_ns: range.0,
        end_ns: range.1,
        ..Default::default()
    };
    let mut scene = SceneFromLog::default();
    let mut next = 0usize;
    let mut wall = Instant::now();
    let mut last_time_sent = Instant::now();
    while !stop() {
        let dt_s = wall.elapsed().as_secs_f64();
        wall = Instant::now();
        let (now_ns, seek) = {
            let mut s = control.lock();
            let seek = s.seek_ns.take();
            if s.playing && !s.ended {
                s.now_ns = s
                    .now_ns
                    .saturating_add((dt_s * s.speed * 1e9) as u64)
                    .min(range.1);
            }
            (s.now_ns, seek)
        };
        if let Some(t) = seek {
            next = order.partition_point(|&i| contents.messages[i].log_time_ns < t);
            feed.restart();
            report.seeks += 1;
        }
        while next < order.len() && time(next) <= now_ns {
            let m = &contents.messages[order[next]];
            let topic = &contents.channels[m.channel].topic;
            feed.offer(topic, m.log_time_ns, &m.data);
            if let Some(input) = scene.take(topic, m.log_time_ns, &m.data) {
                feed.scene(&input);
            }
            next += 1;
        }
        if next == order.len() && !control.lock().ended {
            report.passes += 1;
            if let Some(v) = &verdict {
                server.publish_verdict(v, range.1 as f64 * 1e-9);
            }
            let mut s = control.lock();
            if options.repeat {
                s.seek_ns = Some(range.0);
                s.now_ns = range.0;
            } else {
                s.ended = true;
                s.playing = false;
                server.broadcast_playback_state(Control::state_of(&s, false, None));
            }
        }
        if last_time_sent.elapsed() >= Duration::from_millis(50) {
            server.broadcast_time(now_ns);
            last_time_sent = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    drop(feed);
    report.live = server.finish(Duration::ZERO);
    Ok(report)
}
