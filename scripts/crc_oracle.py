#!/usr/bin/env python3
"""Checksum oracle for tests/io/checksum.rs: the independent Python `crccheck` package computes
the checksums touchdown puts in and checks on CAN frames. Reads one JSON object on stdin,
{"frames": ["hex", ...], "data_id": N}, and prints, per frame, each checksum of its bytes:
{"crc8_sae_j1850": [...], "crc8_h2f": [...], "e2e_profile1": [...], "xor": [...], "sum": [...]}.
E2E profile 1 (data id mode both) is CRC-8 with the J1850 polynomial from 0x00, no final XOR,
over the data id's low byte, its high byte and then the bytes."""
import json
import sys

from crccheck.checksum import Checksum8, ChecksumXor8
from crccheck.crc import Crc8Autosar, Crc8Base, Crc8SaeJ1850


class Crc8E2eProfile1(Crc8Base):
    _width = 8
    _poly = 0x1D
    _initvalue = 0x00
    _reflect_input = False
    _reflect_output = False
    _xor_output = 0x00


def main():
    request = json.load(sys.stdin)
    frames = [bytes.fromhex(f) for f in request["frames"]]
    data_id = request["data_id"]
    prefix = bytes([data_id & 0xFF, data_id >> 8])
    json.dump({
        "crc8_sae_j1850": [Crc8SaeJ1850.calc(f) for f in frames],
        "crc8_h2f": [Crc8Autosar.calc(f) for f in frames],
        "e2e_profile1": [Crc8E2eProfile1.calc(prefix + f) for f in frames],
        "xor": [ChecksumXor8.calc(f) for f in frames],
        "sum": [Checksum8.calc(f) for f in frames],
    }, sys.stdout)


if __name__ == "__main__":
    main()
