//! Any DBC's layouts (`touchdown::can::layout`) against Python `cantools`' own reading of the
//! same file: a DBC in another style from touchdown's (tests/data/vendor-style.dbc: Motorola
//! signals, 29-bit ids, a 64-byte CAN FD frame, a multiplexed message, IEEE floats of 32 and 64
//! bits, 64-bit integers, value tables, start values), its description, and random raw values
//! of every signal encoded and decoded bit for bit both ways.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use touchdown::can::layout::{Database, FrameLayout, Mux, RawKind, SignalLayout};
use touchdown::rng::SplitMix64;

use crate::common::stdin_oracle;

fn vendor_dbc() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/vendor-style.dbc")
}

/// touchdown's own protocol, for the same checks.
fn touchdown_dbc() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/touchdown.dbc")
}

fn load_from(path: &Path) -> Database {
    let text = std::fs::read_to_string(path).expect("the DBC reads");
    Database::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn load() -> Database {
    load_from(&vendor_dbc())
}

/// cantools on `dbc` with `request`.
fn cantools_on(dbc: &Path, request: &Value) -> Value {
    stdin_oracle("cantools_layout_oracle.py", &[dbc], request)
}

#[test]
fn the_layouts_are_cantools_reading_of_the_same_dbc() {
    for (dbc, count) in [(vendor_dbc(), 5), (touchdown_dbc(), 11)] {
        same_as_cantools(&load_from(&dbc), &cantools_on(&dbc, &json!({})), count);
    }
}

fn same_as_cantools(db: &Database, theirs: &Value, count: usize) {
    let messages = theirs["messages"].as_array().expect("messages");
    assert_eq!(messages.len(), db.messages.len());
    assert_eq!(db.messages.len(), count);
    for (m, t) in db.messages.iter().zip(messages) {
        assert_eq!(t["name"], m.name.as_str());
        assert_eq!(t["id"], m.id, "{}", m.name);
        assert_eq!(t["extended"], m.extended, "{}", m.name);
        assert_eq!(t["fd"], m.fd, "{}", m.name);
        assert_eq!(t["length"], m.len, "{}", m.name);
        assert_eq!(t["cycle_time"], json!(m.cycle_time_ms), "{}", m.name);
        let signals = t["signals"].as_array().expect("signals");
        assert_eq!(signals.len(), m.signals.len(), "{}", m.name);
        for ts in signals {
            let name = ts["name"].as_str().expect("name");
            let s = &m.signals[m.signal(name).unwrap_or_else(|| panic!("{name} missing"))];
            let what = format!("{}.{name}", m.name);
            assert_eq!(ts["start"], s.start_bit, "{what}");
            assert_eq!(ts["length"], s.size_bits, "{what}");
            assert_eq!(ts["motorola"], s.motorola, "{what}");
            assert_eq!(ts["signed"], s.raw != RawKind::Unsigned, "{what}");
            assert_eq!(
                ts["float"],
                matches!(s.raw, RawKind::Float32 | RawKind::Float64),
                "{what}"
            );
            assert_eq!(ts["scale"].as_f64(), Some(s.factor), "{what}");
            assert_eq!(ts["offset"].as_f64(), Some(s.offset), "{what}");
            assert_eq!(ts["multiplexer"], s.mux == Mux::Multiplexor, "{what}");
            let mux_ids = match s.mux {
                Mux::When(v) => json!([v]),
                _ => Value::Null,
            };
            assert_eq!(ts["mux_ids"], mux_ids, "{what}");
            // cantools reads an explicit GenSigStartValue only; the DBC's default (0 here)
            // applies to every other signal, as touchdown reads it.
            assert_eq!(
                ts["initial"].as_f64().unwrap_or(0.0),
                s.start_raw.unwrap_or(0.0),
                "{what}"
            );
            let choices: serde_json::Map<String, Value> = s
                .values
                .iter()
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect();
            assert_eq!(ts["choices"], Value::Object(choices), "{what}");
        }
    }
}

/// Random raw bits for `s`: uniform over its width; a float's bits are a finite value's.
fn random_bits(s: &SignalLayout, rng: &mut SplitMix64) -> u64 {
    let n = u32::from(s.size_bits);
    loop {
        let bits = if n == 64 {
            rng.next_u64()
        } else {
            rng.next_u64() & ((1u64 << n) - 1)
        };
        let finite = match s.raw {
            RawKind::Float32 => f32::from_bits(bits as u32).is_finite(),
            RawKind::Float64 => f64::from_bits(bits).is_finite(),
            _ => true,
        };
        if finite {
            return bits;
        }
    }
}

/// The raw value as cantools takes and gives it: an integer, sign-extended, or the float.
fn raw_json(s: &SignalLayout, bits: u64) -> Value {
    let n = u32::from(s.size_bits);
    match s.raw {
        RawKind::Unsigned => json!(bits),
        RawKind::Signed => json!(((bits << (64 - n)) as i64) >> (64 - n)),
        RawKind::Float32 => json!(f64::from(f32::from_bits(bits as u32))),
        RawKind::Float64 => json!(f64::from_bits(bits)),
    }
}

fn hex(data: &[u8]) -> String {
    data.iter().map(|b| format!("{b:02x}")).collect()
}

/// The frames of the test: per message, the multiplexor's pages (0, 1, 2) in turn, random
/// bits for every signal.
fn random_frames(db: &Database, per_message: usize, seed: u64) -> Vec<(usize, Vec<u64>)> {
    let mut rng = SplitMix64::new(seed);
    let mut frames = Vec::new();
    for (i, m) in db.messages.iter().enumerate() {
        for k in 0..per_message {
            let mut bits: Vec<u64> = m.signals.iter().map(|s| random_bits(s, &mut rng)).collect();
            if let Some(mux) = m.multiplexor {
                bits[mux] = (k % 3) as u64;
            }
            frames.push((i, bits));
        }
    }
    frames
}

/// The signals a frame of `m` with these bits carries, as cantools names them.
fn carried<'a>(
    m: &'a FrameLayout,
    bits: &[u64],
) -> impl Iterator<Item = (usize, &'a SignalLayout)> {
    let selector = m.multiplexor.map(|i| bits[i]);
    m.signals
        .iter()
        .enumerate()
        .filter(move |(i, _)| m.carries(*i, selector))
}

#[test]
fn random_frames_encode_and_decode_bit_for_bit_as_cantools_does() {
    for (dbc, seed) in [(vendor_dbc(), 0x7D0C_2026), (touchdown_dbc(), 0x70DC_2026)] {
        bit_for_bit(&dbc, seed);
    }
}

fn bit_for_bit(dbc: &Path, seed: u64) {
    let db = load_from(dbc);
    let frames = random_frames(&db, 48, seed);
    let mut ours = Vec::new();
    let mut decode = Vec::new();
    let mut encode = Vec::new();
    for (i, bits) in &frames {
        let m = &db.messages[*i];
        let mut data = [0u8; 64];
        m.encode_raw(bits, &mut data).expect("64 bytes");
        let raw: serde_json::Map<String, Value> = carried(m, bits)
            .map(|(k, s)| (s.name.clone(), raw_json(s, bits[k])))
            .collect();
        decode.push(json!({"name": m.name, "data": hex(&data[..m.len])}));
        encode.push(json!({"name": m.name, "raw": raw}));
        ours.push(data);
    }
    let theirs = cantools_on(dbc, &json!({"decode": decode, "encode": encode}));
    let mut checked = [0usize; 3];
    for (n, ((i, bits), data)) in frames.iter().zip(&ours).enumerate() {
        let m = &db.messages[*i];
        // cantools packs the same raw values into the same bytes.
        assert_eq!(
            theirs["encoded"][n].as_str(),
            Some(hex(&data[..m.len]).as_str()),
            "{} frame {n}",
            m.name
        );
        // cantools reads our bytes back to the raw values we put in, and to the physical
        // values we decode.
        let mut physical = vec![None; m.signals.len()];
        m.decode(&data[..m.len], &mut physical)
            .expect("whole frame");
        let t = &theirs["decoded"][n];
        let names: Vec<&String> = t["raw"].as_object().expect("raw").keys().collect();
        assert_eq!(
            names.len(),
            carried(m, bits).count(),
            "{} frame {n}",
            m.name
        );
        for (k, s) in carried(m, bits) {
            let what = format!("{}.{} frame {n}", m.name, s.name);
            assert_eq!(t["raw"][&s.name], raw_json(s, bits[k]), "{what}");
            assert_eq!(s.extract(&data[..m.len]), bits[k], "{what}");
            let p = physical[k].expect("carried signals decode");
            let tp = t["physical"][&s.name].as_f64().expect("number");
            // A 64-bit integer is past f64's 53 bits: cantools keeps the Python integer.
            if s.size_bits <= 53 || matches!(s.raw, RawKind::Float64) {
                assert_eq!(tp, p, "{what}");
                checked[0] += 1;
            }
            // The physical value encodes back to the same bits (exactly, where f64 holds the
            // raw integer, or the float is unscaled: (f + 10) / 2 rounds a small f away).
            let exact = match s.raw {
                RawKind::Float32 | RawKind::Float64 => s.factor == 1.0 && s.offset == 0.0,
                _ => s.size_bits <= 53,
            };
            if exact {
                assert_eq!(s.bits_of(p), bits[k], "{what}: {p}");
                checked[1] += 1;
            }
        }
        for (k, s) in m.signals.iter().enumerate() {
            if !m.carries(k, m.selector(&data[..m.len])) {
                assert!(
                    physical[k].is_none(),
                    "{}.{} is not in this page",
                    m.name,
                    s.name
                );
                checked[2] += 1;
            }
        }
    }
    // touchdown's DBC is not multiplexed: no signal is left out of a frame there.
    let multiplexed = db.messages.iter().any(|m| m.multiplexor.is_some());
    assert!(
        checked[..2].iter().all(|&c| c > 40) && (checked[2] > 40 || !multiplexed),
        "{checked:?}"
    );
}

#[test]
fn a_page_no_signal_uses_decodes_to_the_plain_signals_alone() {
    let db = load();
    let m = db.by_name("DIAG_MUX").expect("message");
    let mut bits = vec![0u64; m.signals.len()];
    bits[m.multiplexor.expect("multiplexed")] = 7;
    bits[m.signal("Reserved").expect("Reserved")] = 0x55;
    let mut data = [0u8; 8];
    m.encode_raw(&bits, &mut data).expect("8 bytes");
    let mut values = vec![Some(-1.0); m.signals.len()];
    m.decode(&data, &mut values).expect("8 bytes");
    assert!(
        m.decode(&data[..7], &mut values).is_err(),
        "a short frame is refused"
    );
    for (s, v) in m.signals.iter().zip(&values) {
        match s.mux {
            Mux::When(_) => assert_eq!(*v, None, "{}", s.name),
            _ => assert!(v.is_some(), "{}", s.name),
        }
    }
    assert_eq!(values[m.signal("Reserved").expect("Reserved")], Some(85.0));
    assert_eq!(data[0], 7);
}

#[test]
fn a_signal_no_value_is_given_for_takes_its_start_value() {
    let db = load();
    let m = db.by_name("CTRL_REQUEST").expect("message");
    let mut data = [0u8; 8];
    m.encode(&vec![None; m.signals.len()], &mut data)
        .expect("8 bytes");
    let mode = &m.signals[m.signal("Mode").expect("Mode")];
    assert_eq!(mode.start_raw, Some(2.0));
    assert_eq!(mode.extract(&data), 2);
    assert_eq!(data[..m.len], [2 << 4, 0, 0, 0, 0, 0, 0, 0]);
}

#[test]
fn bad_layouts_are_refused_naming_the_message_and_signal() {
    let base = std::fs::read_to_string(vendor_dbc()).expect("the DBC reads");
    let cases = [
        (
            " SG_ Crc8 : 63|8@0+",
            " SG_ Crc8 : 63|12@0+",
            "POS_FEEDBACK.Crc8",
            "past the 8 data bytes",
        ),
        (
            "SIG_VALTYPE_ 2016 GapEstimate : 1;",
            "SIG_VALTYPE_ 2016 GapEstimate : 2;",
            "DIAG_MUX.GapEstimate",
            "IEEE float of 32 bits",
        ),
        (
            "BO_ 288 CTRL_REQUEST: 8",
            "BO_ 801 CTRL_REQUEST: 8",
            "CTRL_REQUEST",
            "MACHINE_STATUS",
        ),
        (
            "BO_ 2564428017 HIL_FD_BULK: 64",
            "BO_ 2564428017 HIL_FD_BULK: 40",
            "HIL_FD_BULK",
            "length 40",
        ),
    ];
    for (from, to, names, says) in cases {
        assert!(base.contains(from), "{from}");
        let text = base.replace(from, to);
        let e = Database::parse(&text).expect_err(to).to_string();
        assert!(e.contains(names) && e.contains(says), "{to}: {e}");
    }
    assert!(Database::parse("not a DBC").is_err());
}
