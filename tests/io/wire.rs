//! The wire the bridge and the reference controller speak (`touchdown::can::wire`), on both
//! shipped protocols (configs/touchdown.dbc with its built-in map, and the vendor-style
//! configs/protocols/amb-vendor.dbc with its map): random values of every mapped quantity are
//! encoded and decoded by Python `cantools` (each bound signal within half a raw step of its
//! value, each enumeration by its value-table name, each unbound signal at its start value,
//! each counter as sent), every checksum recomputed by Python `crccheck`, every frame decoded
//! back by the wire to the same values, and every single-bit corruption refused by the
//! checksum.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use touchdown::can::counters::FrameCounters;
use touchdown::can::layout::{Database, FrameLayout, RawKind};
use touchdown::can::map::{Direction, Need, QUANTITIES, SignalMap};
use touchdown::can::wire::{RxError, SLOTS, Schedule, Sequences, Values, Wire};
use touchdown::rng::SplitMix64;

use crate::common::{self, stdin_oracle};

struct Protocol {
    dbc: PathBuf,
    db: Database,
    map: SignalMap,
    wire: Wire,
}

fn protocol(dbc: &str, map: Option<&str>) -> Protocol {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dbc = root.join(dbc);
    let text = std::fs::read_to_string(&dbc).expect("the DBC reads");
    let map = match map {
        Some(m) => {
            let path = root.join(m);
            let toml = std::fs::read_to_string(&path).expect("the map reads");
            SignalMap::from_toml(&toml, m).expect("the map parses")
        }
        None => SignalMap::builtin(),
    };
    let wire = Wire::new(&text, &map).expect("the map fits its DBC");
    Protocol {
        db: Database::parse(&text).expect("the DBC loads"),
        dbc,
        map,
        wire,
    }
}

fn both() -> [Protocol; 2] {
    [
        protocol("configs/touchdown.dbc", None),
        protocol(
            "configs/protocols/amb-vendor.dbc",
            Some("configs/protocols/amb-vendor.map.toml"),
        ),
    ]
}

/// The signal a quantity is bound to, as "MESSAGE.Signal".
fn target<'a>(p: &'a Protocol, key: &str) -> Option<&'a str> {
    p.map
        .send
        .get(key)
        .or_else(|| p.map.receive.get(key))
        .map(String::as_str)
}

fn layout<'a>(p: &'a Protocol, message: &str) -> &'a FrameLayout {
    p.db.by_name(message).expect("a mapped message")
}

/// Random values of every bound quantity, within what both the quantity and its signal carry.
fn random_values(p: &Protocol, rng: &mut SplitMix64) -> Values {
    let mut v = [None; SLOTS];
    for (slot, q) in QUANTITIES.iter().enumerate() {
        let Some((m, s)) = target(p, q.key).and_then(|t| t.split_once('.')) else {
            continue;
        };
        let l = layout(p, m);
        let sig = &l.signals[l.signal(s).expect("a mapped signal")];
        let u = rng.next_unit();
        v[slot] = Some(match q.need {
            Need::Scalar { unit, min, max, .. } => {
                assert_eq!(
                    sig.unit, unit,
                    "{}: the test takes the units as equal",
                    q.key
                );
                let (lo, hi) = if sig.min == 0.0 && sig.max == 0.0 {
                    (min, max)
                } else {
                    (min.max(sig.min), max.min(sig.max))
                };
                lo + u * (hi - lo)
            }
            Need::Flag => (u * 2.0).floor(),
            Need::Count { max } => (u * (max.min(65_535.0) + 1.0)).floor(),
            Need::Enum(names) => (u * names.len() as f64).floor(),
        });
    }
    v
}

/// What a value becomes in its signal: the nearest raw step's value (a float's own rounding).
fn tolerance(sig: &touchdown::can::layout::SignalLayout, value: f64) -> f64 {
    match sig.raw {
        RawKind::Float32 => 1e-6 * value.abs().max(1e-30),
        RawKind::Float64 => 1e-12 * value.abs(),
        _ => 0.5 * sig.factor.abs() * (1.0 + 1e-9) + 1e-12 * value.abs(),
    }
}

/// The map's checksums as the oracle takes them.
fn checksums(p: &Protocol) -> Value {
    let mut out = serde_json::Map::new();
    for (name, entry) in &p.map.messages {
        let Some(c) = &entry.checksum else { continue };
        let l = layout(p, name);
        let sig = &l.signals[l.signal(&c.signal).expect("the checksum's signal")];
        out.insert(
            name.clone(),
            json!({
                "byte": sig.start_bit / 8,
                "first": c.bytes[0],
                "last": c.bytes[1],
                "algorithm": c.algorithm,
                "data_id": c.data_id,
            }),
        );
    }
    Value::Object(out)
}

/// The other end: a message the emulator sends is decoded by the controller's end.
fn receiver_of(direction: Direction) -> Direction {
    match direction {
        Direction::Send => Direction::Receive,
        Direction::Receive => Direction::Send,
    }
}

#[test]
fn every_mapped_frame_is_what_cantools_and_crccheck_read_and_decodes_back() {
    for p in both() {
        let mut rng = SplitMix64::new(0x5EED_0001);
        let mut frames = Vec::new();
        let mut sent = Vec::new();
        for round in 0..40u64 {
            let values = random_values(&p, &mut rng);
            for (i, m) in p.wire.messages().iter().enumerate() {
                let counter = round * 7 + i as u64;
                let frame = p.wire.encode(i, &values, counter);
                frames.push(json!({
                    "message": m.layout.name,
                    "hex": frame.payload().iter().map(|b| format!("{b:02x}")).collect::<String>(),
                }));
                sent.push((i, values, counter, frame));
            }
        }
        let answer = stdin_oracle(
            "wire_oracle.py",
            &[&p.dbc],
            &json!({"frames": frames, "checksums": checksums(&p)}),
        );
        let mut compared = 0usize;
        for (k, (i, values, counter, frame)) in sent.iter().enumerate() {
            let m = &p.wire.messages()[*i];
            let name = &m.layout.name;
            let theirs = &answer["decoded"][k];
            let entry = p.map.messages.get(name).cloned().unwrap_or_default();
            // Checksums by crccheck.
            match answer["checksum_ok"][k].as_bool() {
                Some(ok) => assert!(ok, "{name}: crccheck disagrees with {frame:?}"),
                None => assert!(entry.checksum.is_none(), "{name}"),
            }
            // Every signal: bound ones at their value, the counter as sent, the rest at their
            // start value.
            for sig in &m.layout.signals {
                let got = &theirs[&sig.name];
                let full = format!("{name}.{}", sig.name);
                let bound = QUANTITIES
                    .iter()
                    .enumerate()
                    .find(|(_, q)| target(&p, q.key) == Some(full.as_str()));
                if entry.counter.as_deref() == Some(sig.name.as_str()) {
                    let modulus = 1u64 << sig.size_bits;
                    assert_eq!(got.as_u64(), Some(counter % modulus), "{full}");
                } else if entry
                    .checksum
                    .as_ref()
                    .is_some_and(|c| c.signal == sig.name)
                {
                    continue;
                } else if let Some((slot, q)) = bound {
                    let v = values[slot].expect("a bound value");
                    match q.need {
                        Need::Enum(names) => {
                            let ours = names[v as usize];
                            let want = p
                                .map
                                .enums
                                .get(q.key)
                                .and_then(|e| e.get(ours))
                                .map_or(ours, String::as_str);
                            assert_eq!(got.as_str(), Some(want), "{full}: {v}");
                        }
                        _ => {
                            let g = got.as_f64().unwrap_or(f64::NAN);
                            assert!(
                                (g - v).abs() <= tolerance(sig, v),
                                "{full}: cantools reads {g}, the wire encoded {v}"
                            );
                        }
                    }
                    compared += 1;
                } else {
                    let start = sig.start_raw.unwrap_or(0.0);
                    let named = sig.values.iter().find(|(r, _)| *r as f64 == start);
                    match named {
                        Some((_, n)) => assert_eq!(got.as_str(), Some(n.as_str()), "{full}"),
                        None => assert_eq!(
                            got.as_f64(),
                            Some(start * sig.factor + sig.offset),
                            "{full}"
                        ),
                    }
                }
            }
            // The wire reads its own frame back to the same values.
            let mut back = [None; SLOTS];
            let r = p
                .wire
                .decode(frame, receiver_of(m.direction), &mut back)
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(r.counter.is_some(), entry.counter.is_some(), "{name}");
            for slot in m.slots() {
                let (v, b) = (
                    values[slot].unwrap_or(f64::NAN),
                    back[slot].unwrap_or(f64::NAN),
                );
                let sig_name = target(&p, QUANTITIES[slot].key)
                    .and_then(|t| t.split_once('.'))
                    .map(|(_, s)| s)
                    .unwrap_or_default();
                let sig = &m.layout.signals[m.layout.signal(sig_name).expect("signal")];
                let tol = if matches!(QUANTITIES[slot].need, Need::Enum(_)) {
                    0.0
                } else {
                    tolerance(sig, v)
                };
                assert!(
                    (v - b).abs() <= tol,
                    "{name}: {} {v} came back {b}",
                    sig.name
                );
            }
            // Any one bit flipped in a checksummed frame is refused, and nothing is taken.
            if entry.checksum.is_some() {
                let bit = rng.next_u64() % (8 * m.layout.len as u64);
                let mut bad = *frame;
                bad.data[(bit / 8) as usize] ^= 1 << (bit % 8);
                let mut untouched = [None; SLOTS];
                let e = p
                    .wire
                    .decode(&bad, receiver_of(m.direction), &mut untouched);
                assert!(
                    matches!(e, Err(RxError::Checksum { .. })),
                    "{name} bit {bit}: {e:?}"
                );
                assert_eq!(untouched, [None; SLOTS]);
            }
        }
        assert!(
            compared > 40 * 20,
            "{}: {compared} values compared",
            p.dbc.display()
        );
    }
}

/// A frame of a message the receiving end sends itself, or of the wrong format or length, is
/// refused naming the frame.
#[test]
fn frames_a_receiver_cannot_use_are_refused_by_name() {
    let p = &both()[1];
    let wire = &p.wire;
    let values = [Some(1.0); SLOTS];
    let status = wire
        .message_named("MACHINE_STATUS")
        .expect("MACHINE_STATUS");
    let frame = wire.encode(status, &values, 3);
    let mut v = [None; SLOTS];
    let e = wire
        .decode(&frame, Direction::Send, &mut v)
        .expect_err("its own message");
    assert!(e.to_string().contains("MACHINE_STATUS"), "{e}");
    let mut short = frame;
    short.len = 7;
    let e = wire
        .decode(&short, Direction::Receive, &mut v)
        .expect_err("short");
    assert!(
        matches!(
            e,
            RxError::WrongLength {
                expected: 8,
                got: 7,
                ..
            }
        ),
        "{e}"
    );
    let mut fd = frame;
    fd.fd = true;
    let e = wire
        .decode(&fd, Direction::Receive, &mut v)
        .expect_err("FD");
    assert!(matches!(e, RxError::WrongFormat { .. }), "{e}");
    let bulk = wire.message_named("HIL_FD_BULK").expect("HIL_FD_BULK");
    let frame = wire.encode(bulk, &values, 0);
    assert!(frame.fd && frame.extended && frame.len == 64, "{frame:?}");
    wire.decode(&frame, Direction::Receive, &mut v)
        .expect("an FD frame of an FD message");
    assert_eq!(v, {
        let mut want = [None; SLOTS];
        for s in wire.messages()[bulk].slots() {
            want[s] = Some(1.0);
        }
        want
    });
}

/// The bridge's path through the wire (schedule, encode, receive with its counters and
/// sequences) allocates nothing once each message has been counted by name.
#[test]
fn the_wire_path_does_not_allocate() {
    for p in both() {
        let wire = &p.wire;
        let mut rng = SplitMix64::new(7);
        let values = random_values(&p, &mut rng);
        let mut schedule = Schedule::new(wire, Direction::Send);
        let mut counters = FrameCounters::default();
        let mut sequences = Sequences::new(wire);
        let mut read = [None; SLOTS];
        let mut frames = Vec::with_capacity(64);
        let mut round = |t: f64, frames: &mut Vec<_>| {
            frames.clear();
            schedule.due(wire, t, &values, &[], |_, f| frames.push(f));
            for f in frames.iter() {
                let _ = counters.received(wire, Direction::Receive, f, &mut read, &mut sequences);
            }
        };
        // Every message once, so that each is counted by name.
        round(0.0, &mut frames);
        let before = common::allocations();
        for k in 1..=2000 {
            round(f64::from(k) * 1e-3, &mut frames);
        }
        assert_eq!(common::allocations() - before, 0, "{}", p.dbc.display());
        assert!(counters.rx_frames > 2000, "{counters:?}");
        assert_eq!(counters.bad.total(), 0, "{:?}", counters.bad);
        assert_eq!(counters.counter_jumps, 0);
    }
}
