#!/usr/bin/env bash
# The CAN bridge's throughput on vcan0: `touchdown bench-can` at R frames/s each way (default
# 22,000) for T seconds (default 3), without and with its MCAP log, and its figures: frames/s
# each way, frames lost by the counts and the rolling counters. Where the kernel has no vcan, in
# the throw-away QEMU guest (rig/vcan-vm.sh); that guest is software-emulated, 10-50 times
# slower than the host, so its figures are a floor, not the bridge's speed on a real kernel.
# Usage: scripts/bench-can.sh [FRAMES_PER_S] [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rate="${1:-22000}"
seconds="${2:-3}"
cargo build --release --quiet
dir=target/bench-can
rm -rf "$dir" && mkdir -p "$dir"
bench='
target/release/touchdown bench-can --can vcan0 --seconds "$2" --frames-per-s "$1" --no-log >"$3/no-log.json" || true
target/release/touchdown bench-can --can vcan0 --seconds "$2" --frames-per-s "$1" --out "$3/bench-can.mcap" >"$3/log.json" || true'
if [[ -e /sys/class/net/vcan0 ]]; then
	bash -c "$bench" bench-can "$rate" "$seconds" "$dir"
else
	rig/vcan-vm.sh -- bash -c "$bench" bench-can "$rate" "$seconds" "$dir"
fi
python3 - "$dir" "$rate" "$seconds" <<'PY'
import json, pathlib, sys
d, rate, seconds = pathlib.Path(sys.argv[1]), sys.argv[2], sys.argv[3]
for name, log in (("no-log", "without"), ("log", "with")):
    f = json.loads((d / f"{name}.json").read_text())
    print(f"bench-can, {rate} frames/s each way for {seconds} s, {log} its log: "
          f"bridge tx {f['bridge_tx_frames_per_s']:.0f} frames/s, rx {f['bridge_rx_frames_per_s']:.0f} frames/s; "
          f"lost {f['frames_lost_to_bridge']} to the bridge, {f['frames_lost_to_peer']} to the peer; "
          f"{f['log_messages']} log messages; {f['seconds']:.2f} s wall")
PY
