#!/usr/bin/env python3
"""cantools oracle for any DBC, for tests/io/can_layout.rs: the independent Python `cantools`
package reads the DBC (its own parser), describes its messages and signals, and decodes and
encodes raw frames, so touchdown's run-time layouts (src/can/layout.rs) are checked bit for bit
against another reading of the same file.

Usage: cantools_layout_oracle.py DBC, with one JSON object on stdin:
  {"decode": [{"name": "MSG", "data": "hex"}, ...],
   "encode": [{"name": "MSG", "raw": {"SIG": raw value, ...}}, ...]}
and one JSON object on stdout:
  {"messages": [{"name", "id", "extended", "fd", "length", "cycle_time",
                 "signals": [{"name", "start", "length", "motorola", "signed", "float",
                              "scale", "offset", "multiplexer", "mux_ids", "initial",
                              "choices"}]}],
   "decoded": [{"raw": {...}, "physical": {...}}, ...],
   "encoded": ["hex", ...]}
Raw values are integers (floats for IEEE signals); a frame decodes to the signals its
multiplexor selects."""
import json
import sys

import cantools


def describe(db):
    out = []
    for m in db.messages:
        out.append({
            "name": m.name, "id": m.frame_id, "extended": m.is_extended_frame, "fd": m.is_fd,
            "length": m.length, "cycle_time": m.cycle_time,
            "signals": [{
                "name": s.name, "start": s.start, "length": s.length,
                "motorola": s.byte_order == "big_endian", "signed": s.is_signed,
                "float": s.is_float, "scale": s.scale, "offset": s.offset,
                "multiplexer": s.is_multiplexer, "mux_ids": s.multiplexer_ids,
                "initial": s.raw_initial,
                "choices": {str(k): str(v) for k, v in (s.choices or {}).items()},
            } for s in m.signals],
        })
    return out


def main():
    db = cantools.database.load_file(sys.argv[1])
    request = json.load(sys.stdin)
    decoded = []
    for frame in request.get("decode", []):
        m = db.get_message_by_name(frame["name"])
        data = bytes.fromhex(frame["data"])
        decoded.append({
            "raw": m.decode(data, decode_choices=False, scaling=False),
            "physical": m.decode(data, decode_choices=False, scaling=True),
        })
    encoded = []
    for item in request.get("encode", []):
        m = db.get_message_by_name(item["name"])
        encoded.append(m.encode(item["raw"], scaling=False, padding=False, strict=False).hex())
    json.dump({"messages": describe(db), "decoded": decoded, "encoded": encoded}, sys.stdout)


if __name__ == "__main__":
    main()
