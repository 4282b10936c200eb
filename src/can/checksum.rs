//! The checksums a CAN database cannot describe but controllers put in their frames: CRC-8
//! SAE J1850, CRC-8/H2F (AUTOSAR), the data-id-seeded CRC-8 of AUTOSAR E2E profile 1, XOR and
//! byte sum, over a declared byte range with the checksum's own byte left out.
//!
//! CRC parameters are those of the CRC RevEng catalogue ("CRC-8/SAE-J1850": poly 0x1D, init
//! 0xFF, no reflection, xorout 0xFF, check 0x4B; "CRC-8/AUTOSAR", the H2F polynomial: poly 0x2F,
//! init 0xFF, no reflection, xorout 0xFF, check 0xDF). AUTOSAR E2E profile 1 (AUTOSAR
//! SWS E2E Library, profile 1, data id mode "both") runs the J1850 polynomial from 0x00 with no
//! final XOR over the data id's low byte, its high byte, then the data without the CRC byte.

use std::ops::Range;

/// The 256-entry table of an MSB-first CRC-8 with polynomial `poly`.
const fn crc8_table(poly: u8) -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ poly
            } else {
                c << 1
            };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

const J1850: [u8; 256] = crc8_table(0x1D);
const H2F: [u8; 256] = crc8_table(0x2F);

/// Continues an MSB-first CRC-8 register `crc` over `bytes`.
fn crc8(table: &[u8; 256], crc: u8, bytes: impl IntoIterator<Item = u8>) -> u8 {
    bytes
        .into_iter()
        .fold(crc, |c, b| table[usize::from(c ^ b)])
}

/// A checksum's algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    /// CRC-8 SAE J1850.
    Crc8SaeJ1850,
    /// CRC-8/H2F, AUTOSAR's CRC-8.
    Crc8H2f,
    /// AUTOSAR E2E profile 1 with this data id (both bytes in the CRC).
    E2eProfile1 {
        /// The data id.
        data_id: u16,
    },
    /// XOR of the bytes.
    Xor,
    /// Sum of the bytes, modulo 256.
    Sum,
}

impl Algorithm {
    /// The checksum of `bytes`.
    pub fn of(self, bytes: impl IntoIterator<Item = u8>) -> u8 {
        match self {
            Algorithm::Crc8SaeJ1850 => crc8(&J1850, 0xFF, bytes) ^ 0xFF,
            Algorithm::Crc8H2f => crc8(&H2F, 0xFF, bytes) ^ 0xFF,
            Algorithm::E2eProfile1 { data_id } => {
                let [high, low] = data_id.to_be_bytes();
                crc8(&J1850, 0x00, [low, high].into_iter().chain(bytes))
            }
            Algorithm::Xor => bytes.into_iter().fold(0, |a, b| a ^ b),
            Algorithm::Sum => bytes.into_iter().fold(0, u8::wrapping_add),
        }
    }
}

/// A checksum in a frame: its algorithm, the byte that holds it, and the bytes it covers
/// (its own byte left out if the range holds it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Checksum {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// The byte that holds the checksum.
    pub byte: usize,
    /// The bytes covered.
    pub covers: Range<usize>,
}

impl Checksum {
    /// The checksum of `data` as this declares it (`data` at least as long as the range and
    /// the checksum's byte; see [`Self::fits`]).
    pub fn compute(&self, data: &[u8]) -> u8 {
        let byte = self.byte;
        self.algorithm.of(data[self.covers.clone()]
            .iter()
            .enumerate()
            .filter(move |(i, _)| self.covers.start + i != byte)
            .map(|(_, b)| *b))
    }

    /// Writes the checksum into its byte.
    pub fn seal(&self, data: &mut [u8]) {
        data[self.byte] = self.compute(data);
    }

    /// Whether `data`'s checksum byte holds its checksum.
    pub fn holds(&self, data: &[u8]) -> bool {
        data[self.byte] == self.compute(data)
    }

    /// Whether a frame of `len` bytes has the range and the byte.
    pub fn fits(&self, len: usize) -> bool {
        self.byte < len && self.covers.start <= self.covers.end && self.covers.end <= len
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The catalogue's check values: each CRC of the ASCII bytes "123456789".
    #[test]
    fn the_crcs_give_their_catalogue_check_values() {
        let check = *b"123456789";
        assert_eq!(Algorithm::Crc8SaeJ1850.of(check), 0x4B);
        assert_eq!(Algorithm::Crc8H2f.of(check), 0xDF);
        assert_eq!(Algorithm::Xor.of(check), 0x31);
        assert_eq!(Algorithm::Sum.of(check), (477 % 256) as u8);
    }

    #[test]
    fn a_sealed_frame_holds_and_a_flipped_bit_does_not() {
        let c = Checksum {
            algorithm: Algorithm::E2eProfile1 { data_id: 0x1234 },
            byte: 7,
            covers: 0..8,
        };
        let mut data = [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x00];
        c.seal(&mut data);
        assert!(c.holds(&data));
        for bit in 0..56 {
            let mut bad = data;
            bad[bit / 8] ^= 1 << (bit % 8);
            assert!(!c.holds(&bad), "bit {bit}");
        }
    }
}
