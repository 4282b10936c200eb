#!/usr/bin/env python3
"""Oracle for tests/io/wire.rs: Python `cantools` decodes the frames touchdown's wire encodes
from a DBC and its signal map, and `crccheck` recomputes each frame's checksum as the map
declares it. Usage: wire_oracle.py DBC < request.json, with the request
{"frames": [{"message": NAME, "hex": DATA}, ...],
 "checksums": {NAME: {"byte": B, "first": F, "last": L, "algorithm": A, "data_id": D}}}.
Prints {"decoded": [{signal: value or value-table name}, ...], "checksum_ok": [bool or null]}.
E2E profile 1 is crc_oracle.py's (the script beside this one)."""
import json
import sys

import cantools
from crccheck.checksum import Checksum8, ChecksumXor8
from crccheck.crc import Crc8Autosar, Crc8SaeJ1850

from crc_oracle import Crc8E2eProfile1


def checksum(spec, data):
    covered = bytes(b for i, b in enumerate(data)
                    if spec["first"] <= i <= spec["last"] and i != spec["byte"])
    algorithm = spec["algorithm"]
    if algorithm == "crc8-sae-j1850":
        return Crc8SaeJ1850.calc(covered)
    if algorithm == "crc8-h2f":
        return Crc8Autosar.calc(covered)
    if algorithm == "e2e-profile1":
        data_id = spec["data_id"]
        return Crc8E2eProfile1.calc(bytes([data_id & 0xFF, data_id >> 8]) + covered)
    if algorithm == "xor":
        return ChecksumXor8.calc(covered)
    if algorithm == "sum":
        return Checksum8.calc(covered)
    raise ValueError(algorithm)


def plain(value):
    if isinstance(value, (int, float)):
        return value
    return str(value)


def main():
    db = cantools.database.load_file(sys.argv[1])
    request = json.load(sys.stdin)
    decoded, ok = [], []
    for frame in request["frames"]:
        data = bytes.fromhex(frame["hex"])
        message = db.get_message_by_name(frame["message"])
        values = message.decode(data, decode_choices=True, scaling=True)
        decoded.append({k: plain(v) for k, v in values.items()})
        spec = request["checksums"].get(frame["message"])
        ok.append(None if spec is None else checksum(spec, data) == data[spec["byte"]])
    json.dump({"decoded": decoded, "checksum_ok": ok}, sys.stdout)


if __name__ == "__main__":
    main()
