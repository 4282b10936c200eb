#!/usr/bin/env python3
"""cantools oracle for tests/io/can_codec.rs: the independent Python `cantools` package
(`pip install 'cantools>=39'`) loads configs/touchdown.dbc and decodes and encodes frames, so the
Rust codec is checked byte for byte against another reading of the same DBC.

Reads one JSON object on stdin:
  {"decode": [{"id": 256, "data": "0180..."}, ...],               # frames to decode
   "encode": [{"message": "EMU_POS_A", "signals": {"X": 1.5, ...}}, ...]}  # physical values
and prints one JSON object:
  {"decoded": [{"message": "EMU_POS_A", "signals": {"X": 1.5, ...}}, ...],  # raw enum numbers
   "encoded": [{"id": 256, "data": "0f00..."}, ...]}
Usage: cantools_oracle.py [DBC] (default: configs/touchdown.dbc beside this script's folder).
Exit code 1 on malformed input; cantools' own errors (a frame it cannot decode, a value out of
range) propagate as a traceback with exit code 1."""
import json
import os
import sys

import cantools


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "configs", "touchdown.dbc")
    db = cantools.database.load_file(path)
    request = json.load(sys.stdin)
    if not isinstance(request, dict):
        print("cantools_oracle: expected a JSON object with 'decode' and/or 'encode'", file=sys.stderr)
        return 1
    decoded = []
    for frame in request.get("decode", []):
        message = db.get_message_by_frame_id(frame["id"])
        signals = message.decode(bytes.fromhex(frame["data"]), decode_choices=False, scaling=True)
        decoded.append({"message": message.name, "signals": signals})
    encoded = []
    for item in request.get("encode", []):
        message = db.get_message_by_name(item["message"])
        data = message.encode(item["signals"], scaling=True, strict=True)
        encoded.append({"id": message.frame_id, "data": data.hex()})
    json.dump({"decoded": decoded, "encoded": encoded}, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
