#!/usr/bin/env bash
# The solver's timing with the live view: real-time runs of the default scenario without --live,
# with --live and a client that reads every channel (scripts/foxglove_client.py), and with
# --live and a client that subscribes to every channel and reads nothing, ROUNDS times each,
# one after the other (alternating, so the machine's drift falls on all three alike), and the
# figures side by side. Usage: scripts/bench-live.sh [SECONDS] [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-3}"
rounds="${2:-3}"
cargo build --release --quiet
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
topics=(/rotor/state /ab/contact /sfd/force /ab/thermal /rt/timing /events /can/rx /can/tx
  /ctrl/commands /scene/machine /scene/orbit_a /scene/orbit_b /verdict)
port=8790
run() { # variant round
  local variant=$1 round=$2 out="$dir/$1-$2"
  case $variant in
    none)
      ./target/release/touchdown emulate --duration-s "$seconds" --no-publish --json \
        --out "$out.mcap" >"$out.json" ;;
    reading | stalled)
      port=$((port + 1))
      ./target/release/touchdown emulate --duration-s "$seconds" --no-publish --json \
        --out "$out.mcap" --live "127.0.0.1:$port" --live-wait-s 30 >"$out.json" 2>/dev/null &
      local pid=$!
      local extra=()
      [[ $variant == stalled ]] && extra=(--stall --seconds "$((${seconds%.*} + 3))")
      sleep 0.5
      .venv/bin/python scripts/foxglove_client.py "ws://127.0.0.1:$port" "${topics[@]}" \
        "${extra[@]}" >"$out.client.json"
      wait "$pid" ;;
  esac
}
for r in $(seq 1 "$rounds"); do
  for v in none reading stalled; do run "$v" "$r"; done
done
python3 - "$dir" "$rounds" <<'PY'
import json, pathlib, statistics, sys
d, rounds = pathlib.Path(sys.argv[1]), int(sys.argv[2])
print(f"{'client':<9} {'round':>5} {'late p50':>9} {'p99':>7} {'p99.9':>7} {'max':>7} {'compute p50':>12} {'max':>7} {'overruns':>9} {'view msgs':>10} {'client got':>11} {'outbox full':>12}")
for v in ["none", "reading", "stalled"]:
    for r in range(1, rounds + 1):
        rep = json.loads((d / f"{v}-{r}.json").read_text())
        t = rep["timing"]
        live = rep.get("live") or {}
        got = "-"
        cpath = d / f"{v}-{r}.client.json"
        if cpath.exists():
            c = json.loads(cpath.read_text())
            got = sum(len(m) for m in c["messages"].values())
        print(f"{v:<9} {r:>5} {t['lateness_us_p50']:>9.0f} {t['lateness_us_p99']:>7.0f} {t['lateness_us_p999']:>7.0f} {t['lateness_us_max']:>7.0f} "
              f"{t['compute_us_p50']:>12.1f} {t['compute_us_max']:>7.0f} {t['overruns']:>9} {live.get('published', '-'):>10} {got:>11} {live.get('outbox_full_reports', '-'):>12}")
print("lateness and compute in us; view msgs: messages the view published (scenes and verdict apart); client got: all it decoded")
PY
