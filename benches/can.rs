//! Encode and decode of whole frames by a DBC's run-time layouts (`can::layout`): an 8-byte
//! message of Motorola signals and a 64-byte CAN FD message of floats and 64-bit integers, from
//! tests/data/vendor-style.dbc, beside the typed codec's 8-byte `EMU_POS_A` for comparison; and
//! the same through the signal map as the bridge sends and reads them (`can::wire`: values to
//! signals, rolling counter, checksum, and the checks on receipt), on the second protocol of
//! configs/protocols: `POS_FB_A` (8 bytes, CRC-8 SAE J1850) and `HIL_FD_BULK` (64 bytes, FD).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use touchdown::can::layout::Database;
use touchdown::can::map::{Direction, SignalMap};
use touchdown::can::wire::{SLOTS, Wire};
use touchdown::can::{EmuPos, Protocol};

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/vendor-style.dbc");
    let Ok(db) = std::fs::read_to_string(path).map(|t| Database::parse(&t)) else {
        eprintln!("cannot read {path}");
        return;
    };
    let Ok(db) = db else {
        eprintln!("{path} does not load");
        return;
    };
    for name in ["POS_FEEDBACK", "HIL_FD_BULK"] {
        let Some(m) = db.by_name(name) else {
            eprintln!("{name} is not in {path}");
            return;
        };
        let values: Vec<Option<f64>> = (0..m.signals.len()).map(|i| Some(1.5 + i as f64)).collect();
        let mut data = [0u8; 64];
        c.bench_function(&format!("layout_encode_{}_bytes", m.len), |b| {
            b.iter(|| m.encode(black_box(&values), &mut data))
        });
        let mut decoded = vec![None; m.signals.len()];
        c.bench_function(&format!("layout_decode_{}_bytes", m.len), |b| {
            b.iter(|| m.decode(black_box(&data[..m.len]), &mut decoded))
        });
    }
    let Ok(protocol) = Protocol::embedded() else {
        eprintln!("the embedded DBC does not load");
        return;
    };
    let pos = EmuPos {
        bearing: touchdown::can::Bearing::A,
        x_um: 12.5,
        y_um: -40.25,
    };
    c.bench_function("typed_encode_emu_pos", |b| {
        b.iter(|| black_box(&pos).encode(3, &protocol))
    });
    let Some(wire) = vendor_wire() else {
        return;
    };
    for name in ["POS_FB_A", "HIL_FD_BULK"] {
        let Some(i) = wire.message_named(name) else {
            eprintln!("{name} is not in the second protocol");
            return;
        };
        let len = wire.messages()[i].layout.len;
        let mut values = [None; SLOTS];
        for s in wire.messages()[i].slots() {
            values[s] = Some(1.5 + s as f64);
        }
        let mut counter = 0u64;
        c.bench_function(&format!("wire_encode_{len}_bytes"), |b| {
            b.iter(|| {
                counter += 1;
                wire.encode(i, black_box(&values), counter)
            })
        });
        let frame = wire.encode(i, &values, 5);
        let mut read = [None; SLOTS];
        c.bench_function(&format!("wire_decode_{len}_bytes"), |b| {
            b.iter(|| wire.decode(black_box(&frame), Direction::Receive, &mut read))
        });
    }
}

/// configs/protocols/amb-vendor.dbc with its map.
fn vendor_wire() -> Option<Wire> {
    let root = env!("CARGO_MANIFEST_DIR");
    let read = |p: &str| std::fs::read_to_string(format!("{root}/configs/protocols/{p}")).ok();
    let (Some(dbc), Some(map)) = (read("amb-vendor.dbc"), read("amb-vendor.map.toml")) else {
        eprintln!("cannot read configs/protocols/amb-vendor.*");
        return None;
    };
    let wire = SignalMap::from_toml(&map, "amb-vendor.map.toml")
        .map_err(|e| e.to_string())
        .and_then(|m| Wire::new(&dbc, &m).map_err(|e| e.to_string()));
    wire.inspect_err(|e| eprintln!("{e}")).ok()
}

criterion_group!(benches, bench);
criterion_main!(benches);
