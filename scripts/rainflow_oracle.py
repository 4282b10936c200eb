#!/usr/bin/env python3
"""Rainflow oracle for tests/physics/fatigue.rs: reads a JSON list of series (lists of numbers) on stdin
and prints, as one JSON list with one object per series, what the independent Python `rainflow`
package (ASTM E1049-85, `pip install 'rainflow>=3.2,<4'`) finds:
  {"count_cycles": [[range, count], ...],            # rainflow.count_cycles(series)
   "extract_cycles": [[range, mean, count], ...]}    # rainflow.extract_cycles(series), in order
Exit code 1 if the input is not a JSON list of lists."""
import json
import sys

import rainflow


def main():
    batch = json.load(sys.stdin)
    if not isinstance(batch, list) or not all(isinstance(s, list) for s in batch):
        print("rainflow_oracle: expected a JSON list of lists of numbers", file=sys.stderr)
        return 1
    out = []
    for series in batch:
        out.append({
            "count_cycles": [[r, c] for r, c in rainflow.count_cycles(series)],
            "extract_cycles": [[r, m, c] for r, m, c, _, _ in rainflow.extract_cycles(series)],
        })
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
