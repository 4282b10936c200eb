#!/usr/bin/env python3
"""python-can oracle for tests/io/candump.rs: the independent Python `python-can` package
(`pip install 'python-can>=4.2,<5'`) reads a candump log (`candump -l` / `-L` format) with its
`can.CanutilsLogReader`, so touchdown's export is checked against another reader of the format.

Usage: candump_oracle.py FILE.log
Prints one JSON object: {"frames": [{"channel": "vcan0", "id": 256, "extended": false,
"remote": false, "dlc": 8, "data": "0011...", "time_us": 1700000000123456}, ...]} in file order
(time_us: the timestamp in whole microseconds). Exit code 1 if python-can cannot read the file."""
import json
import sys

import can


def main(path):
    frames = []
    with can.CanutilsLogReader(path) as reader:
        for m in reader:
            if m.is_error_frame:
                continue
            frames.append({
                "channel": m.channel,
                "id": m.arbitration_id,
                "extended": m.is_extended_id,
                "remote": m.is_remote_frame,
                "dlc": m.dlc,
                "data": bytes(m.data).hex(),
                "time_us": round(m.timestamp * 1e6),
            })
    print(json.dumps({"frames": frames}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
