//! The frame checksums (`touchdown::can::checksum`) against Python `crccheck`, an independent
//! implementation, on random frames of every length a CAN FD frame can have.

use serde_json::{Value, json};
use touchdown::can::checksum::{Algorithm, Checksum};
use touchdown::can::layout::FD_LENGTHS;
use touchdown::rng::SplitMix64;

use crate::common::stdin_oracle;

fn crccheck(request: &Value) -> Value {
    stdin_oracle("crc_oracle.py", &[], request)
}

#[test]
fn every_checksum_is_crcchecks_on_random_frames() {
    let mut rng = SplitMix64::new(0xC4C8_2026);
    let data_id: u16 = 0x0A5C;
    let frames: Vec<Vec<u8>> = FD_LENGTHS
        .iter()
        .flat_map(|&len| std::iter::repeat_n(len, 6))
        .map(|len| (0..len).map(|_| rng.next_u64() as u8).collect())
        .collect();
    let hex: Vec<String> = frames
        .iter()
        .map(|f| f.iter().map(|b| format!("{b:02x}")).collect())
        .collect();
    let theirs = crccheck(&json!({"frames": hex, "data_id": data_id}));
    let algorithms = [
        ("crc8_sae_j1850", Algorithm::Crc8SaeJ1850),
        ("crc8_h2f", Algorithm::Crc8H2f),
        ("e2e_profile1", Algorithm::E2eProfile1 { data_id }),
        ("xor", Algorithm::Xor),
        ("sum", Algorithm::Sum),
    ];
    for (name, algorithm) in algorithms {
        for (n, f) in frames.iter().enumerate() {
            assert_eq!(
                theirs[name][n],
                u64::from(algorithm.of(f.iter().copied())),
                "{name} of {} bytes",
                f.len()
            );
        }
    }
}

#[test]
fn a_checksum_leaves_its_own_byte_out_of_its_range() {
    // The CRC in byte 0 of an 8-byte frame, covering the whole frame: the CRC of bytes 1..8.
    let c = Checksum {
        algorithm: Algorithm::Crc8SaeJ1850,
        byte: 0,
        covers: 0..8,
    };
    let mut data = [0xAA, 1, 2, 3, 4, 5, 6, 7];
    assert_eq!(
        c.compute(&data),
        Algorithm::Crc8SaeJ1850.of([1, 2, 3, 4, 5, 6, 7])
    );
    c.seal(&mut data);
    assert!(c.holds(&data));
    assert!(c.fits(8) && !c.fits(7));
}
