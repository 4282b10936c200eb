#!/usr/bin/env bash
# A real-time run of the default scenario at the configured rate (10 kHz), for as long as asked
# (default 60 s of the drop's coast), and its figures: lateness percentiles, compute time,
# overruns, log drops. Usage: scripts/bench-realtime.sh [SECONDS] [extra emulate options...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
out="$(mktemp -d)/realtime.mcap"
cargo build --release --quiet
report="$(./target/release/touchdown emulate --duration-s "$seconds" --out "$out" --json "$@")"
python3 - "$report" <<'PY'
import json, sys
r = json.loads(sys.argv[1])
t, l, s = r["timing"], r["log"], r["shm"]
print(f"real-time run: {r['sim_time_s']:.1f} s simulated in {t['wall_s']:.1f} s wall, {t['steps']} steps of {t['period_us']:.0f} us")
print(f"lateness us: p50 {t['lateness_us_p50']:.0f}  p99 {t['lateness_us_p99']:.0f}  p99.9 {t['lateness_us_p999']:.0f}  max {t['lateness_us_max']:.0f}")
print(f"compute us: p50 {t['compute_us_p50']:.1f}  p99 {t['compute_us_p99']:.1f}  max {t['compute_us_max']:.1f}; measured period p50 {t['measured_period_us_p50']:.0f} us")
print(f"overruns {t['overruns']}, skipped ticks {t['skipped_ticks']}")
print(f"log: {l['messages']} messages, {l['dropped']} dropped, {l['bytes']} bytes; shared memory: {s['published']} published, {s['dropped']} dropped")
for w in r["realtime_warnings"]:
    print("warning:", w)
PY
rm -f "$out"
