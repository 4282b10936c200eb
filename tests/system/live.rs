//! The live view (`emulate --live`, `replay --live`) seen by an independent client: Python's
//! `websockets` speaking the Foxglove WebSocket protocol from its specification
//! (scripts/foxglove_client.py), decoding each message by the schema its channel advertised,
//! checked against the MCAP log of the same run. And the shipped Foxglove layout, checked against
//! what a run publishes.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use touchdown::live::{TOPIC_ORBIT_SCENES, TOPIC_SCENE, TOPIC_VERDICT, scene::ORBIT_SCALE};
use touchdown::log::read::read_raw_topics;
use touchdown::log::run_log::{CHANNELS, TOPIC_EVENTS, TOPIC_ROTOR};

use crate::common::{oracle_python, serial};

/// A touchdown process serving a live view, its address read from its stderr.
struct Served {
    child: Child,
    url: String,
    stderr: std::thread::JoinHandle<String>,
}

/// Starts `touchdown ARGS` and waits for the line that gives the live view's address.
fn serve(args: &[&str]) -> Served {
    let mut child = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("touchdown starts");
    let mut lines = BufReader::new(child.stderr.take().expect("stderr piped"));
    let mut seen = String::new();
    let url = loop {
        let mut line = String::new();
        let n = lines.read_line(&mut line).expect("stderr readable");
        assert!(n > 0, "touchdown ended before serving: {seen}");
        seen.push_str(&line);
        if let Some(at) = line.find("ws://") {
            let url = line[at..].split_whitespace().next().unwrap_or_default();
            break url.trim_end_matches(':').to_string();
        }
    };
    let stderr = std::thread::spawn(move || {
        let mut rest = String::new();
        let _ = lines.read_to_string(&mut rest);
        seen + &rest
    });
    Served { child, url, stderr }
}

impl Served {
    /// Waits for the process (killed past `limit`): exit code, stdout, stderr.
    fn finish(mut self, limit: Duration) -> (i32, String, String) {
        let started = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                break s;
            }
            if started.elapsed() > limit {
                let _ = self.child.kill();
                panic!("touchdown did not finish within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut out = String::new();
        if let Some(mut s) = self.child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        let err = self.stderr.join().unwrap_or_default();
        (status.code().unwrap_or(-1), out, err)
    }
}

/// The Python client on `url`: what it received of `topics`.
fn client(url: &str, topics: &[&str], extra: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/foxglove_client.py");
    let out = Command::new(oracle_python())
        .arg(script)
        .arg(url)
        .args(topics)
        .args(extra)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "the Foxglove client failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the client prints JSON")
}

/// The logged messages of `topic` in `log`, parsed, with their log times.
fn logged(log: &Path, topic: &str) -> Vec<(u64, Value)> {
    read_raw_topics(log, &[topic]).expect("the log reads")[topic]
        .iter()
        .map(|m| {
            (
                m.log_time_ns,
                serde_json::from_slice(&m.data).expect("logged JSON"),
            )
        })
        .collect()
}

/// What the client received of `topic`: log time and decoded value.
fn received(c: &Value, topic: &str) -> Vec<(u64, Value)> {
    c["messages"][topic]
        .as_array()
        .unwrap_or_else(|| panic!("no {topic} in the client's output"))
        .iter()
        .map(|m| (m["log_time_ns"].as_u64().expect("time"), m["value"].clone()))
        .collect()
}

/// Each orbit scene shows its journal where the log has it at that time, ×[`ORBIT_SCALE`],
/// and in the contact colour exactly when the log's contact flag is set.
fn check_orbit_scenes(c: &Value, rotor: &[(u64, Value)], bearing: usize) -> usize {
    let topic = TOPIC_ORBIT_SCENES[bearing];
    let scenes = received(c, topic);
    for (t, scene) in &scenes {
        let (_, state) = rotor
            .iter()
            .find(|(tr, _)| tr == t)
            .unwrap_or_else(|| panic!("{topic} at {t} ns has no logged state"));
        let journal = &state["journals"][bearing];
        let entity = &scene["entities"][0];
        assert_eq!(entity["frame_id"], ["orbit_a", "orbit_b"][bearing]);
        let at = &entity["spheres"][0]["pose"]["position"];
        // protobuf's JSON leaves out zero fields.
        let coord = |k: &str| at.get(k).and_then(Value::as_f64).unwrap_or(0.0);
        for (k, key) in [("x", "x_um"), ("y", "y_um")] {
            let want = journal[key].as_f64().expect("um") * 1e-6 * ORBIT_SCALE;
            assert!(
                (coord(k) - want).abs() <= 1e-9 * ORBIT_SCALE,
                "{topic} at {t} ns: journal {k} {} against the log's {want}",
                coord(k)
            );
        }
        let contact = state["flags"][["contact_a", "contact_b"][bearing]] == true;
        let red = entity["spheres"][0]["color"]["r"].as_f64().unwrap_or(0.0);
        assert_eq!(red > 0.8, contact, "{topic} at {t} ns: contact colour");
    }
    scenes.len()
}

#[test]
fn emulate_live_serves_the_run_as_its_log_records_it() {
    let _one_at_a_time = serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("run.mcap");
    let served = serve(&[
        "emulate",
        "--live",
        "127.0.0.1:0",
        "--live-wait-s",
        "60",
        "--duration-s",
        "0.4",
        "--no-publish",
        "--json",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    let topics = [
        TOPIC_ROTOR,
        TOPIC_EVENTS,
        TOPIC_ORBIT_SCENES[0],
        TOPIC_ORBIT_SCENES[1],
        TOPIC_SCENE,
        TOPIC_VERDICT,
    ];
    // The client ends when the server closes at the run's end.
    let c = client(&served.url, &topics, &["--seconds", "120"]);
    let (code, stdout, stderr) = served.finish(Duration::from_secs(60));
    // A real-time run on a busy 2-core machine (the other tests of this binary run beside it)
    // may lose real time: then its verdict is INCONCLUSIVE, exit 3, and it says so. The view
    // serves it all the same.
    assert!(
        code == 0 || (code == 3 && stderr.contains("lost real time")),
        "emulate failed: {stderr}"
    );
    let report: Value = serde_json::from_str(stdout.trim()).expect("report JSON");

    // Every logged channel is advertised with the log's schema, plus the scenes and the verdict.
    let advertised: BTreeSet<String> = c["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .map(|ch| ch["topic"].as_str().expect("topic").to_string())
        .collect();
    for (topic, schema_name, _) in CHANNELS {
        assert!(advertised.contains(topic), "{topic} not advertised");
        let ch = c["channels"]
            .as_array()
            .and_then(|a| a.iter().find(|ch| ch["topic"] == topic))
            .expect("channel");
        assert_eq!(ch["schemaName"], schema_name);
        assert_eq!(ch["encoding"], "json");
    }

    // The state at the log's own rate (1 kHz, the live view's default): every message, equal.
    let rotor = logged(&log, TOPIC_ROTOR);
    let live_rotor = received(&c, TOPIC_ROTOR);
    assert_eq!(
        live_rotor.len(),
        rotor.len(),
        "rotor messages live and logged"
    );
    assert_eq!(
        live_rotor, rotor,
        "the live rotor state differs from the log"
    );
    // Every event, equal and in order.
    let events = logged(&log, TOPIC_EVENTS);
    assert!(events.len() >= 3, "a drop logs its events");
    assert_eq!(received(&c, TOPIC_EVENTS), events);

    // Scenes at about 30 Hz over 0.4 s, showing the logged orbit.
    for b in 0..2 {
        let n = check_orbit_scenes(&c, &rotor, b);
        assert!((10..=14).contains(&n), "{n} orbit scenes in 0.4 s at 30 Hz");
    }
    // Foxglove's clock follows the server's time messages, sent at the scene rate.
    assert!(c["times"].as_u64().expect("times") >= 10, "{}", c["times"]);
    let machine = received(&c, TOPIC_SCENE);
    assert_eq!(machine[0].1["entities"].as_array().map(Vec::len), Some(3));

    // The verdict's checks as the report has them.
    let checks = report["verdict"]["checks"].as_array().expect("checks");
    let live_checks = received(&c, TOPIC_VERDICT);
    assert_eq!(live_checks.len(), checks.len());
    for ((_, live), logged) in live_checks.iter().zip(checks) {
        assert_eq!(live["check"], logged["name"]);
        assert_eq!(live["pass"], logged["pass"]);
        assert_eq!(live["status"], report["verdict"]["status"]);
    }

    // The report's figures of the view.
    let l = &report["live"];
    assert_eq!(l["clients"], 1);
    assert_eq!(l["subscriptions"], topics.len());
    assert_eq!(l["published_by_topic"][TOPIC_ROTOR], rotor.len());
    assert_eq!(
        l["offered"].as_u64().expect("offered"),
        report["log"]["messages"].as_u64().expect("messages"),
        "every logged message is offered to the view"
    );
}

#[test]
fn a_stalled_client_loses_view_messages_but_the_run_and_its_log_lose_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("run.mcap");
    // Virtual time: the run outpaces any client; an outbox of 8 messages fills at once.
    let served = serve(&[
        "emulate",
        "--virtual-time",
        "--live",
        "127.0.0.1:0",
        "--live-wait-s",
        "60",
        "--live-backlog",
        "8",
        "--duration-s",
        "0.5",
        "--no-publish",
        "--json",
        "--out",
        log.to_str().expect("utf-8"),
    ]);
    let c = client(
        &served.url,
        &[TOPIC_ROTOR, TOPIC_SCENE, TOPIC_ORBIT_SCENES[0]],
        &["--stall", "--seconds", "4"],
    );
    let (code, stdout, stderr) = served.finish(Duration::from_secs(60));
    assert_eq!(code, 0, "emulate failed: {stderr}");
    let report: Value = serde_json::from_str(stdout.trim()).expect("report JSON");
    assert!(
        received(&c, TOPIC_ROTOR).is_empty(),
        "the stalled client read nothing"
    );
    let l = &report["live"];
    assert!(
        l["outbox_full_reports"].as_u64().expect("count") >= 1,
        "the full outbox is reported: {l}"
    );
    // The log has every state sample of the run: 0.5 s at 1 kHz, both ends included.
    assert_eq!(report["log"]["dropped"], 0);
    assert_eq!(logged(&log, TOPIC_ROTOR).len(), 501);
    assert_eq!(l["published_by_topic"][TOPIC_ROTOR], 501);
}

#[test]
fn replay_live_plays_the_log_from_where_the_client_seeks() {
    let dir = tempfile::tempdir().expect("temp dir");
    let log = dir.path().join("run.mcap");
    let log_str = log.to_str().expect("utf-8");
    let made = crate::common::run(&[
        "emulate",
        "--virtual-time",
        "--duration-s",
        "0.3",
        "--no-publish",
        "--out",
        log_str,
    ]);
    assert_eq!(made.code, 0, "{}", made.stderr);
    let served = serve(&[
        "replay",
        log_str,
        "--live",
        "127.0.0.1:0",
        "--live-wait-s",
        "60",
        "--rate",
        "2",
        "--json",
    ]);
    let seek_ns: u64 = 150_000_000;
    let c = client(
        &served.url,
        &[TOPIC_ROTOR, TOPIC_ORBIT_SCENES[1]],
        &[
            "--seek",
            &seek_ns.to_string(),
            "--until-ended",
            "--seconds",
            "60",
        ],
    );
    // Playback has ended; the server holds for more requests until it is told to stop.
    // SAFETY: kill(2) on the child's own pid.
    let pid = served.child.id() as libc::pid_t;
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let (code, stdout, stderr) = served.finish(Duration::from_secs(30));
    assert_eq!(code, 0, "replay --live failed: {stderr}");
    let report: Value = serde_json::from_str(stdout.trim()).expect("report JSON");

    let states = c["playback_states"].as_array().expect("states");
    assert!(
        states.iter().any(|s| s["did_seek"] == true),
        "the seek is acknowledged: {states:?}"
    );
    assert_eq!(states.last().map(|s| &s["status"]), Some(&Value::from(3)));
    assert_eq!(report["seeks"], 1);
    assert_eq!(report["passes"], 1);

    // The seek came while the server waited to start: playback began there, and every state
    // message from there to the end came, equal to the log's.
    let rotor = logged(&log, TOPIC_ROTOR);
    let from_seek: Vec<_> = rotor
        .iter()
        .filter(|(t, _)| *t >= seek_ns)
        .cloned()
        .collect();
    let got = received(&c, TOPIC_ROTOR);
    let first_difference = got.iter().zip(&from_seek).position(|(a, b)| a != b);
    assert!(
        got.len() == from_seek.len() && first_difference.is_none(),
        "{} state messages live against {} logged from the seek; first difference at {:?}",
        got.len(),
        from_seek.len(),
        first_difference
    );
    let n = check_orbit_scenes(&c, &rotor, 1);
    assert!(n >= 3, "{n} orbit scenes");
}

/// The topic and field path of a message path such as `/ab/contact.bearings[0].contact_force_n`.
fn split_path(path: &str) -> (&str, Vec<&str>) {
    let (topic, fields) = path.split_once('.').unwrap_or((path, ""));
    let fields = fields
        .split('.')
        .filter(|f| !f.is_empty())
        .map(|f| f.split('[').next().unwrap_or(f))
        .collect();
    (topic, fields)
}

/// Whether `fields` name a number or boolean through `schema`'s properties (arrays by items).
fn schema_has(schema: &Value, fields: &[&str]) -> bool {
    let mut at = schema;
    for f in fields {
        if at["type"] == "array" {
            at = &at["items"];
        }
        match at["properties"].get(*f) {
            Some(next) => at = next,
            None => return false,
        }
        if at["type"] == "array" {
            at = &at["items"];
        }
    }
    matches!(at["type"].as_str(), Some("number" | "integer" | "boolean"))
}

#[test]
fn the_shipped_layout_names_only_what_a_run_publishes() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/foxglove/touchdown.json");
    let layout: Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("layout")).expect("JSON");
    let panels = layout["configById"].as_object().expect("configById");
    // Every panel the layout tree places has a configuration, and the other way round.
    fn leaves<'a>(node: &'a Value, out: &mut Vec<&'a str>) {
        match node {
            Value::String(id) => out.push(id),
            Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("bad layout node {node}"),
        }
    }
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    let placed: BTreeSet<&str> = placed.into_iter().collect();
    let configured: BTreeSet<&str> = panels.keys().map(String::as_str).collect();
    assert_eq!(placed, configured);

    let schemas: std::collections::BTreeMap<&str, Value> = CHANNELS
        .iter()
        .map(|(t, _, s)| (*t, serde_json::from_str(s).expect("schema")))
        .collect();
    let scenes: BTreeSet<&str> = TOPIC_ORBIT_SCENES
        .iter()
        .copied()
        .chain([TOPIC_SCENE])
        .collect();
    let mut checked = 0;
    for (id, config) in panels {
        // Message paths of plots and state transitions: topic and fields in the schema.
        for p in config["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().expect("path value");
            let (topic, fields) = split_path(value);
            let schema = schemas
                .get(topic)
                .unwrap_or_else(|| panic!("{id}: {topic} is not a logged topic"));
            assert!(
                schema_has(schema, &fields),
                "{id}: {value} is not a field of {topic}"
            );
            checked += 1;
        }
        if let Some(topic) = config["topicPath"].as_str() {
            assert!(
                schemas.contains_key(topic) || topic == TOPIC_VERDICT,
                "{id}: {topic} is not published"
            );
            checked += 1;
        }
        if let Some(topics) = config["topics"].as_object() {
            for topic in topics.keys() {
                assert!(
                    scenes.contains(topic.as_str()),
                    "{id}: {topic} is not a scene"
                );
                checked += 1;
            }
            let frame = config["followTf"].as_str().expect("followTf");
            assert!(
                ["machine", "orbit_a", "orbit_b"].contains(&frame),
                "{id}: frame {frame}"
            );
        }
    }
    assert!(checked >= 20, "{checked} references checked");
}

#[test]
fn bad_live_options_and_logs_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run.mcap");
    let out = out.to_str().expect("utf-8");
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, "not an MCAP file").expect("write");
    // A port that is taken: held by a listener of this test.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    let taken = format!("127.0.0.1:{}", taken.local_addr().expect("addr").port());
    let cases: [(&[&str], &str); 4] = [
        (
            &["emulate", "--live", "nonsense", "--out", out],
            "\"nonsense\"",
        ),
        (
            &[
                "emulate",
                "--live",
                "127.0.0.1:0",
                "--live-rate-hz",
                "0",
                "--out",
                out,
            ],
            "--live-rate-hz",
        ),
        (&["emulate", "--live", &taken, "--out", out], "in use"),
        (
            &[
                "replay",
                garbage.to_str().expect("utf-8"),
                "--live",
                "127.0.0.1:0",
            ],
            "garbage.mcap",
        ),
    ];
    for (args, names) in cases {
        let r = crate::common::run(args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(names), "{args:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    }
    assert!(!Path::new(out).exists(), "nothing ran");
}
