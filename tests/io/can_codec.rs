//! The CAN codec against its DBC: the protocol's layouts, round trips of every message at its
//! edges, saturation, every decode error, rolling counters, properties over any value and any
//! bytes, no allocation on encode or decode, and the independent Python `cantools` reading the
//! same DBC byte for byte, both ways.

use crate::common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use proptest::prelude::*;
use touchdown::can::counters::FrameCounters;
use touchdown::can::map::Direction;
use touchdown::can::wire::{SLOTS, Sequences, Wire};
use touchdown::can::{
    Bearing, CounterCheck, CounterTracker, CtrlCmd, CtrlHeartbeat, CtrlShutdown, CtrlState,
    DecodeError, Decoded, EMBEDDED_DBC, EmuAbDamage, EmuAbHealth, EmuHeartbeat, EmuPos, EmuPower,
    EmuSpeed, EmuState, EmuTouchdown, Frame, Message, MessageKind, Protocol, ProtocolError,
    ShutdownReason, SignalLayout,
};

// ---- the test's own mapping of typed fields to DBC signal names ----

fn protocol() -> Protocol {
    Protocol::embedded().expect("the embedded DBC is a valid protocol")
}

/// What Rust type a DBC signal has in the typed layer (the test's own table).
#[derive(Clone, Copy, PartialEq, Debug)]
enum Field {
    Scalar,
    Flag,
    Enum,
    Count,
}

fn field(name: &str) -> Field {
    match name {
        "PowerGood" | "MainsPresent" | "ContactA" | "ContactB" | "BackwardWhirl"
        | "LevitationEnable" | "AmplifierEnable" | "Brake" | "RelevitateRequest" | "Request" => {
            Field::Flag
        }
        "State" | "Reason" => Field::Enum,
        "DropsToFailure" | "Overruns" | "Alive" => Field::Count,
        _ => Field::Scalar,
    }
}

type Values = BTreeMap<String, f64>;

/// A typed message from physical values by DBC signal name.
fn build(kind: MessageKind, v: &Values) -> Message {
    let g = |n: &str| *v.get(n).unwrap_or_else(|| panic!("no value for {n}"));
    let b = |n: &str| g(n) != 0.0;
    let raw = |n: &str| g(n).round() as i64;
    match kind {
        MessageKind::EmuPosA | MessageKind::EmuPosB => Message::EmuPos(EmuPos {
            bearing: if kind == MessageKind::EmuPosA {
                Bearing::A
            } else {
                Bearing::B
            },
            x_um: g("X"),
            y_um: g("Y"),
        }),
        MessageKind::EmuSpeed => Message::EmuSpeed(EmuSpeed {
            speed_rpm: g("Speed"),
        }),
        MessageKind::EmuPower => Message::EmuPower(EmuPower {
            bus_voltage_v: g("BusVoltage"),
            power_good: b("PowerGood"),
            mains_present: b("MainsPresent"),
        }),
        MessageKind::EmuTouchdown => Message::EmuTouchdown(EmuTouchdown {
            contact_a: b("ContactA"),
            contact_b: b("ContactB"),
            backward_whirl: b("BackwardWhirl"),
            force_a_n: g("ForceA"),
            force_b_n: g("ForceB"),
        }),
        MessageKind::EmuAbHealth => Message::EmuAbHealth(EmuAbHealth {
            ball_temp_a_c: g("BallTempA"),
            ball_temp_b_c: g("BallTempB"),
            drops_to_failure: g("DropsToFailure") as u64,
        }),
        MessageKind::EmuAbDamage => Message::EmuAbDamage(EmuAbDamage {
            drop_damage_fraction: g("DropDamage"),
        }),
        MessageKind::EmuHeartbeat => Message::EmuHeartbeat(EmuHeartbeat {
            state: EmuState::from_raw(raw("State")).expect("a valid state"),
            sim_time_s: g("SimTime"),
            overruns: g("Overruns") as u64,
        }),
        MessageKind::CtrlCmd => Message::CtrlCmd(CtrlCmd {
            levitation_enable: b("LevitationEnable"),
            amplifier_enable: b("AmplifierEnable"),
            brake: b("Brake"),
            relevitate_request: b("RelevitateRequest"),
            speed_setpoint_rpm: g("SpeedSetpoint"),
        }),
        MessageKind::CtrlShutdown => Message::CtrlShutdown(CtrlShutdown {
            request: b("Request"),
            reason: ShutdownReason::from_raw(raw("Reason")).expect("a valid reason"),
        }),
        MessageKind::CtrlHeartbeat => Message::CtrlHeartbeat(CtrlHeartbeat {
            alive: g("Alive") as u8,
            state: CtrlState::from_raw(raw("State")).expect("a valid state"),
        }),
    }
}

/// A typed message's physical values by DBC signal name (the counter apart).
fn signals(m: &Message) -> Values {
    let f = |on: bool| if on { 1.0 } else { 0.0 };
    let list: Vec<(&str, f64)> = match *m {
        Message::EmuPos(p) => vec![("X", p.x_um), ("Y", p.y_um)],
        Message::EmuSpeed(s) => vec![("Speed", s.speed_rpm)],
        Message::EmuPower(p) => vec![
            ("BusVoltage", p.bus_voltage_v),
            ("PowerGood", f(p.power_good)),
            ("MainsPresent", f(p.mains_present)),
        ],
        Message::EmuTouchdown(t) => vec![
            ("ContactA", f(t.contact_a)),
            ("ContactB", f(t.contact_b)),
            ("BackwardWhirl", f(t.backward_whirl)),
            ("ForceA", t.force_a_n),
            ("ForceB", t.force_b_n),
        ],
        Message::EmuAbHealth(h) => vec![
            ("BallTempA", h.ball_temp_a_c),
            ("BallTempB", h.ball_temp_b_c),
            ("DropsToFailure", h.drops_to_failure as f64),
        ],
        Message::EmuAbDamage(d) => vec![("DropDamage", d.drop_damage_fraction)],
        Message::EmuHeartbeat(h) => vec![
            ("State", f64::from(h.state as u8)),
            ("SimTime", h.sim_time_s),
            ("Overruns", h.overruns as f64),
        ],
        Message::CtrlCmd(c) => vec![
            ("LevitationEnable", f(c.levitation_enable)),
            ("AmplifierEnable", f(c.amplifier_enable)),
            ("Brake", f(c.brake)),
            ("RelevitateRequest", f(c.relevitate_request)),
            ("SpeedSetpoint", c.speed_setpoint_rpm),
        ],
        Message::CtrlShutdown(s) => vec![
            ("Request", f(s.request)),
            ("Reason", f64::from(s.reason as u8)),
        ],
        Message::CtrlHeartbeat(h) => vec![
            ("Alive", f64::from(h.alive)),
            ("State", f64::from(h.state as u8)),
        ],
    };
    list.into_iter().map(|(n, v)| (n.to_string(), v)).collect()
}

/// The value on the DBC grid nearest `x`, clamped to the DBC range: what a round trip gives.
fn quantized(s: &SignalLayout, x: f64) -> f64 {
    let raw = ((x.clamp(s.min, s.max) - s.offset) / s.factor).round();
    raw * s.factor + s.offset
}

fn assert_values_close(kind: MessageKind, p: &Protocol, got: &Values, want: &Values) {
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{kind:?}"
    );
    for s in &p.message(kind).signals {
        let (g, w) = (got[&s.name], want[&s.name]);
        assert!(
            (g - w).abs() <= 1e-6 * s.factor,
            "{}.{}: got {g}, want {w}",
            kind.name(),
            s.name
        );
    }
}

fn frame(id: u32, data: [u8; 8]) -> Frame {
    let mut f = Frame {
        id,
        len: 8,
        ..Frame::default()
    };
    f.data[..8].copy_from_slice(&data);
    f
}

// ---- the protocol ----

#[test]
fn the_embedded_dbc_has_the_designed_ids_lengths_and_rates() {
    let p = protocol();
    let want: [(MessageKind, u16, Option<u32>); 11] = [
        (MessageKind::EmuPosA, 0x100, Some(1)),
        (MessageKind::EmuPosB, 0x101, Some(1)),
        (MessageKind::EmuSpeed, 0x110, Some(10)),
        (MessageKind::EmuPower, 0x120, Some(1)),
        (MessageKind::EmuTouchdown, 0x130, Some(1)),
        (MessageKind::EmuAbHealth, 0x140, Some(100)),
        (MessageKind::EmuAbDamage, 0x141, Some(100)),
        (MessageKind::EmuHeartbeat, 0x1F0, Some(100)),
        (MessageKind::CtrlCmd, 0x200, Some(10)),
        (MessageKind::CtrlShutdown, 0x210, None),
        (MessageKind::CtrlHeartbeat, 0x2F0, Some(100)),
    ];
    assert_eq!(p.messages().len(), want.len());
    for (kind, id, cycle) in want {
        let m = p.message(kind);
        assert_eq!((m.kind, m.id, m.dlc, m.cycle_time_ms), (kind, id, 8, cycle));
        assert_eq!(p.kind_of(u32::from(id)), Some(kind));
        assert_eq!(m.counter.name, kind.counter_name());
        assert_eq!((m.counter.start_bit, m.counter.length_bits), (56, 4));
    }
    let x = &p.message(MessageKind::EmuPosA).signals[0];
    assert_eq!(
        (
            x.name.as_str(),
            x.start_bit,
            x.length_bits,
            x.signed,
            x.unit.as_str()
        ),
        ("X", 0, 16, true, "um")
    );
    assert_eq!((x.factor, x.min, x.max), (0.1, -3276.7, 3276.7));
    assert_eq!((x.raw_min, x.raw_max), (-32767, 32767));
    let t = &p.message(MessageKind::EmuAbHealth).signals[0];
    assert_eq!(
        (t.factor, t.offset, t.raw_min, t.raw_max),
        (0.1, -40.0, 0, 65535)
    );
    assert_eq!(EmuState::OnBearings.dbc_name(), "on_bearings");
    assert_eq!(ShutdownReason::PowerLoss.dbc_name(), "power_loss");
    assert_eq!(CtrlState::ShuttingDown.dbc_name(), "shutting_down");
}

#[test]
fn a_dbc_edit_the_code_does_not_follow_fails_at_construction() {
    let broken = |from: &str, to: &str| {
        assert!(EMBEDDED_DBC.contains(from), "the DBC has {from:?}");
        let text = EMBEDDED_DBC.replacen(from, to, 1);
        let err = Protocol::from_dbc(&text).expect_err(&format!("{from:?} -> {to:?} is rejected"));
        err.to_string()
    };
    let e = broken("BO_ 272 EMU_SPEED:", "BO_ 272 EMU_SPEEDO:");
    assert!(e.contains("no message EMU_SPEED"), "{e}");
    let e = broken(" SG_ Speed :", " SG_ Speeds :");
    assert!(e.contains("EMU_SPEED has no signal Speed"), "{e}");
    let e = broken("[-3276.7|3276.7] \"um\"", "[-3276.7|3276.7] \"mm\"");
    assert!(e.contains("EMU_POS_A.X") && e.contains("\"mm\""), "{e}");
    let e = broken(" SG_ Y : 16|16@1-", " SG_ Y : 16|16@0-");
    assert!(e.contains("EMU_POS_A.Y") && e.contains("big-endian"), "{e}");
    let e = broken(" SG_ Y : 16|16@1-", " SG_ Y : 8|16@1-");
    assert!(e.contains("EMU_POS_A") && e.contains("overlaps"), "{e}");
    let e = broken(
        "EMU_POS_A_Counter : 56|4@1+ (1,0) [0|15]",
        "EMU_POS_A_Counter : 56|3@1+ (1,0) [0|7]",
    );
    assert!(
        e.contains("EMU_POS_A.EMU_POS_A_Counter") && e.contains("4 bits"),
        "{e}"
    );
    let e = broken("2 \"falling\"", "2 \"dropping\"");
    assert!(
        e.contains("EMU_HEARTBEAT.State") && e.contains("value table"),
        "{e}"
    );
    let e = broken("[0|5]", "[0|6]");
    assert!(e.contains("EMU_HEARTBEAT.State"), "{e}");
    let e = broken("BO_ 257 EMU_POS_B: 8", "BO_ 256 EMU_POS_B: 8");
    assert!(e.contains("EMU_POS_B") && e.contains("0x100"), "{e}");
    let e = broken("BO_ 272 EMU_SPEED: 8", "BO_ 272 EMU_SPEED: 12");
    assert!(e.contains("EMU_SPEED") && e.contains("8 bytes"), "{e}");
    let e = broken(
        " SG_ Speed : 0|16@1+",
        " SG_ Torque : 16|16@1+ (1,0) [0|100] \"Nm\" CONTROLLER\n SG_ Speed : 0|16@1+",
    );
    assert!(e.contains("EMU_SPEED has signal Torque"), "{e}");
    let e = broken(
        "BO_ 272 EMU_SPEED:",
        "BO_ 273 EMU_EXTRA: 8 EMULATOR\n SG_ Z : 0|8@1+ (1,0) [0|1] \"\" CONTROLLER\n\nBO_ 272 EMU_SPEED:",
    );
    assert!(e.contains("EMU_EXTRA") && e.contains("0x111"), "{e}");
    let e = broken("(0.01,0) [0|655.35]", "(0.01,0) [0|655.355]");
    assert!(
        e.contains("EMU_POWER.BusVoltage") && e.contains("maximum"),
        "{e}"
    );
    let e = broken("(2,0) [0|131070]", "(2,0) [0|200000]");
    assert!(e.contains("EMU_TOUCHDOWN.ForceA"), "{e}");
    assert!(matches!(
        Protocol::from_dbc("this is not a DBC"),
        Err(ProtocolError::Parse { .. })
    ));
}

// ---- round trips and saturation ----

/// One physical value per signal, on the DBC grid: its minimum, maximum, zero (clamped), one step
/// below zero (clamped), or a middle raw value.
fn edge_values(p: &Protocol, kind: MessageKind, edge: usize) -> Values {
    p.message(kind)
        .signals
        .iter()
        .map(|s| {
            let raw = match edge {
                0 => s.raw_min,
                1 => s.raw_max,
                2 => ((-s.offset / s.factor).round() as i64).clamp(s.raw_min, s.raw_max),
                3 => ((-s.offset / s.factor).round() as i64 - 1).clamp(s.raw_min, s.raw_max),
                _ => (s.raw_min + s.raw_max) / 2,
            };
            (s.name.clone(), s.physical(raw))
        })
        .collect()
}

#[test]
fn every_message_round_trips_at_its_edges() {
    let p = protocol();
    for kind in MessageKind::ALL {
        for edge in 0..5 {
            let want = edge_values(&p, kind, edge);
            let message = build(kind, &want);
            assert_eq!(message.kind(), kind);
            let counter = (edge * 3) as u8;
            let encoded = message.encode(counter, &p);
            assert_eq!(encoded.saturated, 0, "{kind:?} edge {edge}");
            assert_eq!(encoded.frame.id, u32::from(p.message(kind).id));
            let decoded = p.decode(&encoded.frame).expect("decodes");
            assert_eq!(decoded.counter, counter);
            assert_eq!(decoded.message.kind(), kind);
            assert_values_close(kind, &p, &signals(&decoded.message), &want);
        }
    }
}

#[test]
fn positions_encode_to_the_bytes_of_the_dbc() {
    let p = protocol();
    let e = EmuPos {
        bearing: Bearing::A,
        x_um: -3276.7,
        y_um: 12.34,
    }
    .encode(15, &p);
    assert_eq!(e.frame, frame(0x100, [0x01, 0x80, 0x7B, 0, 0, 0, 0, 0x0F]));
    assert_eq!(e.saturated, 0);
    let e = EmuPos {
        bearing: Bearing::B,
        x_um: -0.1,
        y_um: 0.0,
    }
    .encode(17, &p);
    assert_eq!(e.frame, frame(0x101, [0xFF, 0xFF, 0, 0, 0, 0, 0, 0x01]));
    let d = p.decode(&e.frame).expect("decodes");
    assert_eq!(d.counter, 1, "counters are taken modulo 16");
    let Message::EmuPos(pos) = d.message else {
        panic!("{d:?}")
    };
    assert_eq!(pos.bearing, Bearing::B);
    assert!((pos.x_um + 0.1).abs() < 1e-9 && pos.y_um == 0.0, "{pos:?}");
}

#[test]
fn values_outside_the_dbc_range_saturate_and_are_counted() {
    let p = protocol();
    let pos = |x_um, y_um| EmuPos {
        bearing: Bearing::A,
        x_um,
        y_um,
    };
    let decode_pos = |e: &touchdown::can::Encoded| match p.decode(&e.frame).map(|d| d.message) {
        Ok(Message::EmuPos(m)) => (m.x_um, m.y_um),
        other => panic!("{other:?}"),
    };
    let e = pos(5000.0, -5000.0).encode(0, &p);
    assert_eq!(e.saturated, 2);
    let (x, y) = decode_pos(&e);
    assert!(
        (x - 3276.7).abs() < 1e-9 && (y + 3276.7).abs() < 1e-9,
        "{x} {y}"
    );
    let e = pos(f64::INFINITY, f64::NAN).encode(0, &p);
    assert_eq!(e.saturated, 2, "infinity and NaN saturate");
    let (x, y) = decode_pos(&e);
    assert!(
        (x - 3276.7).abs() < 1e-9 && y == 0.0,
        "NaN encodes as zero: {x} {y}"
    );
    let e = pos(3276.74, -3276.74).encode(0, &p);
    assert_eq!(
        e.saturated, 0,
        "within half a step of the range rounds onto it"
    );

    let e = EmuTouchdown {
        contact_a: true,
        contact_b: false,
        backward_whirl: true,
        force_a_n: -3.0,
        force_b_n: 1e9,
    }
    .encode(0, &p);
    assert_eq!(e.saturated, 2);
    assert_eq!(e.frame.data[..5], [0b101, 0, 0, 0xFF, 0xFF]);

    let e = EmuAbHealth {
        ball_temp_a_c: -60.0,
        ball_temp_b_c: 25.0,
        drops_to_failure: u64::MAX,
    }
    .encode(0, &p);
    assert_eq!(e.saturated, 2);
    match p.decode(&e.frame).map(|d| d.message) {
        Ok(Message::EmuAbHealth(h)) => {
            assert!((h.ball_temp_a_c + 40.0).abs() < 1e-9, "{h:?}");
            assert!((h.ball_temp_b_c - 25.0).abs() < 1e-9, "{h:?}");
            assert_eq!(h.drops_to_failure, 65535);
        }
        other => panic!("{other:?}"),
    }
    let e = EmuHeartbeat {
        state: EmuState::Fault,
        sim_time_s: -1.0,
        overruns: 1_000_000,
    }
    .encode(0, &p);
    assert_eq!(e.saturated, 2);
    match p.decode(&e.frame).map(|d| d.message) {
        Ok(Message::EmuHeartbeat(h)) => {
            assert_eq!(
                (h.state, h.sim_time_s, h.overruns),
                (EmuState::Fault, 0.0, 65535)
            );
        }
        other => panic!("{other:?}"),
    }
    let e = EmuAbDamage {
        drop_damage_fraction: 5.0,
    }
    .encode(0, &p);
    assert_eq!(e.saturated, 1);
    assert_eq!(e.frame.data[..4], [0xFF; 4]);
}

// ---- decode errors ----

#[test]
fn every_decode_error_names_the_frame() {
    let p = protocol();
    let e = p.decode(&frame(0x7FF, [0; 8])).expect_err("unknown");
    assert_eq!(e, DecodeError::UnknownId { id: 0x7FF });
    assert!(e.to_string().contains("0x7FF"), "{e}");
    let extended = 0x8000_0100;
    assert_eq!(
        p.decode(&frame(extended, [0; 8])),
        Err(DecodeError::UnknownId { id: extended })
    );
    let remote = Frame {
        remote: true,
        ..frame(0x200, [0; 8])
    };
    let e = p.decode(&remote).expect_err("remote");
    assert_eq!(
        e,
        DecodeError::Remote {
            id: 0x200,
            message: "CTRL_CMD"
        }
    );
    assert!(e.to_string().contains("0x200 (CTRL_CMD)"), "{e}");

    for len in [0u8, 7, 9, 255] {
        let f = Frame {
            id: 0x200,
            len,
            ..Frame::default()
        };
        let e = p.decode(&f).expect_err("wrong length");
        assert_eq!(
            e,
            DecodeError::WrongLength {
                id: 0x200,
                message: "CTRL_CMD",
                expected: 8,
                got: len,
            }
        );
        let text = e.to_string();
        assert!(
            text.contains("0x200") && text.contains("CTRL_CMD"),
            "{text}"
        );
    }

    let out_of_range = |id, data, signal, raw| {
        let e = p.decode(&frame(id, data)).expect_err("out of range");
        match e {
            DecodeError::OutOfRange {
                id: got_id,
                signal: got_signal,
                raw: got_raw,
                ..
            } => assert_eq!((got_id, got_signal, got_raw), (id, signal, raw), "{e}"),
            other => panic!("{other}"),
        }
        e.to_string()
    };
    let text = out_of_range(0x100, [0x00, 0x80, 0, 0, 0, 0, 0, 0], "X", -32768);
    assert!(
        text.contains("EMU_POS_A") && text.contains("-32767..=32767"),
        "{text}"
    );
    out_of_range(0x101, [0, 0, 0x00, 0x80, 0, 0, 0, 0], "Y", -32768);
    for raw in 6..16u8 {
        out_of_range(0x1F0, [raw, 0, 0, 0, 0, 0, 0, 0], "State", i64::from(raw));
    }
    out_of_range(0x210, [0x40, 0, 0, 0, 0, 0, 0, 0], "Reason", 4);
    out_of_range(0x2F0, [0, 5, 0, 0, 0, 0, 0, 0], "State", 5);
    // Bits no signal uses are ignored; the bytes past the length too.
    let d = p
        .decode(&frame(
            0x210,
            [0x3E, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xF7],
        ))
        .expect("decodes");
    assert_eq!(
        d.message,
        Message::CtrlShutdown(CtrlShutdown {
            request: false,
            reason: ShutdownReason::Fault,
        })
    );
    assert_eq!(d.counter, 7);
}

// ---- counters ----

fn heartbeat(counter: u8) -> Decoded {
    Decoded {
        message: Message::CtrlHeartbeat(CtrlHeartbeat {
            alive: 0,
            state: CtrlState::Levitating,
        }),
        counter,
    }
}

#[test]
fn counter_tracker_follows_each_id_through_the_wrap() {
    let mut t = CounterTracker::new();
    assert_eq!(t.observe(&heartbeat(13)), CounterCheck::First);
    assert_eq!(t.observe(&heartbeat(14)), CounterCheck::InSequence);
    assert_eq!(t.observe(&heartbeat(15)), CounterCheck::InSequence);
    assert_eq!(
        t.observe(&heartbeat(0)),
        CounterCheck::InSequence,
        "15 -> 0"
    );
    assert_eq!(t.observe(&heartbeat(1)), CounterCheck::InSequence);
    assert_eq!(
        t.observe(&heartbeat(3)),
        CounterCheck::Gap {
            expected: 2,
            got: 3,
            missing: 1
        }
    );
    assert_eq!(
        t.observe(&heartbeat(4)),
        CounterCheck::InSequence,
        "resynchronized"
    );
    assert_eq!(
        t.observe(&heartbeat(4)),
        CounterCheck::Repeated { got: 4 },
        "a repeated counter is not a gap"
    );
    assert_eq!(
        t.observe(&heartbeat(2)),
        CounterCheck::Reordered { got: 2 },
        "the missing 2 arrives late"
    );
    assert_eq!(
        t.observe(&heartbeat(2)),
        CounterCheck::Repeated { got: 2 },
        "and again: a duplicate"
    );
    // Another id has its own sequence.
    let cmd = |counter| Decoded {
        message: Message::CtrlCmd(CtrlCmd {
            levitation_enable: true,
            amplifier_enable: true,
            brake: false,
            relevitate_request: false,
            speed_setpoint_rpm: 0.0,
        }),
        counter,
    };
    assert_eq!(t.observe(&cmd(9)), CounterCheck::First);
    assert_eq!(t.observe(&heartbeat(5)), CounterCheck::InSequence);
    assert_eq!(t.observe(&cmd(10)), CounterCheck::InSequence);

    // Through the codec: 40 frames with a rolling u8 counter, one dropped.
    let p = protocol();
    let mut t = CounterTracker::new();
    let mut checks = Vec::new();
    for n in 0u8..40 {
        if n == 20 {
            continue;
        }
        let f = EmuSpeed { speed_rpm: 100.0 }.encode(n, &p).frame;
        checks.push(t.observe(&p.decode(&f).expect("decodes")));
    }
    assert_eq!(checks[0], CounterCheck::First);
    let jumps: Vec<_> = checks
        .iter()
        .filter(|c| !matches!(c, CounterCheck::InSequence | CounterCheck::First))
        .collect();
    assert_eq!(
        jumps,
        [&CounterCheck::Gap {
            expected: 4,
            got: 5,
            missing: 1
        }]
    );
}

/// The counts of `counters` (a heartbeat frame per value, encoded by the typed codec and
/// received through the bridge's wire) as (gaps, lost, reordered, repeated).
fn counter_accounting(counters: &[u8]) -> (u64, u64, u64, u64) {
    let p = protocol();
    let wire = Wire::builtin().expect("wire");
    let mut frames = FrameCounters::default();
    let mut sequences = Sequences::new(&wire);
    let mut values = [None; SLOTS];
    for &c in counters {
        let f = CtrlHeartbeat {
            alive: 0,
            state: CtrlState::Levitating,
        }
        .encode(c, &p)
        .frame;
        frames
            .received(&wire, Direction::Send, &f, &mut values, &mut sequences)
            .expect("decodes");
    }
    (
        frames.counter_jumps,
        frames.frames_lost_by_counters,
        frames.counter_reordered,
        frames.counter_repeated,
    )
}

/// Issue 22, 6: what happened on the bus, not a loss for every surprise. Two frames swapped
/// (6, 8, 7, 9) lose nothing (it counted 3 jumps and 16 frames lost); a stuck counter repeats
/// (it counted 24,345 frames lost against 3,249 received); a duplicate repeats; frames really
/// missing are lost, across the wrap.
#[test]
fn counter_accounting_tells_reordered_repeated_and_missing_frames_apart() {
    assert_eq!(counter_accounting(&[6, 8, 7, 9]), (1, 0, 1, 0), "swapped");
    assert_eq!(
        counter_accounting(&[3, 5, 4, 7, 6, 8]),
        (2, 0, 2, 0),
        "two swaps"
    );
    assert_eq!(counter_accounting(&[5; 3249]), (0, 0, 0, 3248), "stuck");
    assert_eq!(
        counter_accounting(&[1, 2, 2, 3]),
        (0, 0, 0, 1),
        "duplicated"
    );
    assert_eq!(
        counter_accounting(&[13, 14, 1, 2]),
        (1, 2, 0, 0),
        "15 and 0 lost"
    );
    assert_eq!(counter_accounting(&[0, 1, 2, 6]), (1, 3, 0, 0), "3 missing");
    assert_eq!(
        counter_accounting(&[0, 5, 10, 15, 4]),
        (4, 16, 0, 0),
        "bursts lost"
    );
    let clean: Vec<u8> = (0..100u8).map(|k| k % 16).collect();
    assert_eq!(
        counter_accounting(&clean),
        (0, 0, 0, 0),
        "in sequence through the wrap"
    );
}

// ---- properties ----

/// A message of `kind` from fractions: discrete fields pick a valid raw value with `u`, scalar
/// and count fields range over the DBC range widened by a quarter on each side with `w`.
fn from_fractions(p: &Protocol, kind: MessageKind, u: &[f64; 5], w: &[f64; 5]) -> Values {
    p.message(kind)
        .signals
        .iter()
        .zip(u.iter().zip(w))
        .map(|(s, (&u, &w))| {
            let span = s.max - s.min;
            let v = match field(&s.name) {
                Field::Flag | Field::Enum => {
                    s.physical(((u * (s.raw_max + 1) as f64) as i64).min(s.raw_max))
                }
                Field::Count if s.name == "Alive" => (u * 255.0).round(),
                Field::Count => (w.abs() * s.max).round(),
                Field::Scalar => s.min + w * span,
            };
            (s.name.clone(), v)
        })
        .collect()
}

fn any_kind() -> impl Strategy<Value = MessageKind> {
    (0..MessageKind::ALL.len()).prop_map(|i| MessageKind::ALL[i])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn decode_of_encode_is_the_value_quantized_to_the_dbc(
        kind in any_kind(),
        u in prop::array::uniform5(0.0f64..1.0),
        w in prop::array::uniform5(-0.25f64..1.25),
        counter in any::<u8>(),
    ) {
        let p = protocol();
        let values = from_fractions(&p, kind, &u, &w);
        let encoded = build(kind, &values).encode(counter, &p);
        let want: Values = p
            .message(kind)
            .signals
            .iter()
            .map(|s| (s.name.clone(), quantized(s, values[&s.name])))
            .collect();
        let saturations = p
            .message(kind)
            .signals
            .iter()
            .filter(|s| {
                let raw = ((values[&s.name] - s.offset) / s.factor).round();
                raw < s.raw_min as f64 || raw > s.raw_max as f64
            })
            .count();
        prop_assert_eq!(usize::from(encoded.saturated), saturations);
        let decoded = p.decode(&encoded.frame).expect("an encoded frame decodes");
        prop_assert_eq!(decoded.counter, counter % 16);
        assert_values_close(kind, &p, &signals(&decoded.message), &want);
    }

    #[test]
    fn any_bytes_decode_without_panic_and_re_encode_to_the_same_message(
        id in prop_oneof![0u32..0x800, 0x100u32..0x300, any::<u32>()],
        len in prop_oneof![Just(8u8), any::<u8>()],
        data in any::<[u8; 8]>(),
    ) {
        let p = protocol();
        let mut f = Frame { id, len, ..Frame::default() };
        f.data[..8].copy_from_slice(&data);
        if let Ok(d) = p.decode(&f) {
            let again = d.message.encode(d.counter, &p);
            prop_assert_eq!(again.saturated, 0);
            prop_assert_eq!(p.decode(&again.frame), Ok(d));
        }
    }
}

#[test]
fn encoding_and_decoding_do_not_allocate() {
    let p = protocol();
    let messages: Vec<Message> = MessageKind::ALL
        .iter()
        .map(|&k| build(k, &edge_values(&p, k, 4)))
        .collect();
    let before = common::allocations();
    let mut sum = 0u64;
    for n in 0..1000u32 {
        for m in &messages {
            let e = m.encode(n as u8, &p);
            sum += u64::from(e.frame.data[7]);
            if let Ok(d) = p.decode(&e.frame) {
                sum += u64::from(d.counter);
            }
            if let Err(err) = p.decode(&Frame { len: 3, ..e.frame }) {
                sum += u64::from(matches!(err, DecodeError::WrongLength { .. }));
            }
        }
    }
    let after = common::allocations();
    assert!(sum > 0);
    assert_eq!(
        after - before,
        0,
        "allocations in 33,000 encodes and decodes"
    );
    // The counter does count this thread's allocations.
    let boxed = std::hint::black_box(Box::new(sum));
    assert_eq!(common::allocations() - after, 1, "{boxed}");
}

// ---- the cantools oracle ----

fn cantools(request: &serde_json::Value) -> serde_json::Value {
    let dbc = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/touchdown.dbc");
    common::stdin_oracle("cantools_oracle.py", &[&dbc], request)
}

/// A deterministic generator, so the oracle sees the same frames every run.
struct SplitMix(touchdown::rng::SplitMix64);

impl SplitMix {
    fn raw(&mut self, s: &SignalLayout) -> i64 {
        let span = (s.raw_max - s.raw_min + 1) as u64;
        s.raw_min + (self.0.next_u64() % span) as i64
    }
}

fn hex(data: &[u8]) -> String {
    data.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn cantools_reads_the_same_bytes_both_ways() {
    let p = protocol();
    let mut rng = SplitMix(touchdown::rng::SplitMix64::new(0x70C4_D0A1));
    // Every message at its edges, then random raw values of every signal.
    let mut cases: Vec<(MessageKind, Values, u8)> = Vec::new();
    for kind in MessageKind::ALL {
        for edge in 0..5 {
            cases.push((kind, edge_values(&p, kind, edge), (edge * 3) as u8));
        }
    }
    for i in 0..400 {
        let kind = MessageKind::ALL[i % MessageKind::ALL.len()];
        let values = p
            .message(kind)
            .signals
            .iter()
            .map(|s| (s.name.clone(), s.physical(rng.raw(s))))
            .collect();
        cases.push((kind, values, (rng.0.next_u64() % 16) as u8));
    }

    let frames: Vec<Frame> = cases
        .iter()
        .map(|(kind, values, counter)| {
            let e = build(*kind, values).encode(*counter, &p);
            assert_eq!(e.saturated, 0);
            e.frame
        })
        .collect();
    let request = serde_json::json!({
        "decode": frames
            .iter()
            .map(|f| serde_json::json!({"id": f.id, "data": hex(&f.data[..usize::from(f.len)])}))
            .collect::<Vec<_>>(),
        "encode": cases
            .iter()
            .map(|(kind, values, counter)| {
                let mut signals: serde_json::Map<String, serde_json::Value> = values
                    .iter()
                    .map(|(n, v)| (n.clone(), serde_json::json!(v)))
                    .collect();
                signals.insert(kind.counter_name().to_string(), serde_json::json!(counter));
                serde_json::json!({"message": kind.name(), "signals": signals})
            })
            .collect::<Vec<_>>(),
    });
    let answer = cantools(&request);
    let decoded = answer["decoded"].as_array().expect("decoded list");
    let encoded = answer["encoded"].as_array().expect("encoded list");
    assert_eq!((decoded.len(), encoded.len()), (cases.len(), cases.len()));

    for (i, ((kind, values, counter), frame)) in cases.iter().zip(&frames).enumerate() {
        // cantools decodes what touchdown encoded.
        let theirs = &decoded[i];
        assert_eq!(theirs["message"], kind.name(), "case {i}");
        let mut got: Values = theirs["signals"]
            .as_object()
            .expect("signals")
            .iter()
            .map(|(n, v)| (n.clone(), v.as_f64().expect("a number")))
            .collect();
        assert_eq!(
            got.remove(kind.counter_name()),
            Some(f64::from(*counter)),
            "case {i} {kind:?}: counter"
        );
        assert_values_close(*kind, &p, &got, values);

        // touchdown's bytes are cantools' bytes, and touchdown decodes cantools' frame.
        let theirs = &encoded[i];
        assert_eq!(theirs["id"], frame.id, "case {i}");
        let data = theirs["data"].as_str().expect("hex data");
        assert_eq!(
            data,
            hex(frame.payload()),
            "case {i} {kind:?} {values:?}: cantools encodes other bytes"
        );
        let bytes: Vec<u8> = data
            .as_bytes()
            .chunks(2)
            .map(|pair| {
                u8::from_str_radix(std::str::from_utf8(pair).expect("ascii"), 16).expect("hex")
            })
            .collect();
        let id = u16::try_from(frame.id).expect("a standard id");
        let ours = p
            .decode(&Frame::standard(id, &bytes))
            .expect("touchdown decodes cantools' frame");
        assert_eq!(ours.counter, *counter);
        assert_values_close(*kind, &p, &signals(&ours.message), values);
    }
}
