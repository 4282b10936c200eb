//! Encode and decode of whole frames by a DBC's run-time layouts (`can::layout`): an 8-byte
//! message of Motorola signals and a 64-byte CAN FD message of floats and 64-bit integers, from
//! tests/data/vendor-style.dbc, beside the typed codec's 8-byte `EMU_POS_A` for comparison.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use touchdown::can::layout::Database;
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
