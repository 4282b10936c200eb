#!/usr/bin/env bash
# scripts/test-vcan.sh [TEST ARGS...] -- the tests on real vcan, the test binary `vcan` (feature
# `vcan-tests`): the SocketCAN smoke test (tests/vcan/smoke.rs), the rig over vcan, emulator and
# controller as separate processes (tests/vcan/rig.rs), and replay and can-utils
# (tests/vcan/replay.rs: candump, canplayer). Builds the binary on the host, then runs it in a
# QEMU guest (rig/vcan-vm.sh); a missing vcan interface fails its tests.
set -euo pipefail
cd "$(dirname "$0")/.."

log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --release --features vcan-tests --test vcan --no-run --message-format=json-render-diagnostics >"$log"
# The test executable of the target `vcan`, from cargo's JSON messages.
bin=$(grep '"name":"vcan","src_path"' "$log" | grep -o '"executable":"[^"]*"' | cut -d'"' -f4 | tail -n 1)
[[ -x $bin ]] || { echo "test-vcan: the vcan test binary is missing ($bin)" >&2; exit 1; }

rc=0
# Its tests share vcan0 and vcan1 and take turns ([`common::serial`]).
rig/vcan-vm.sh --timeout 1800 -- "$bin" --nocapture "$@" || rc=$?
if ((rc == 0)); then echo "test-vcan: PASS"; else echo "test-vcan: FAIL (exit $rc)"; fi
exit "$rc"
