#!/usr/bin/env bash
# scripts/test-vcan.sh [TEST ARGS...] -- the SocketCAN smoke test (tests/vcan.rs) on real vcan.
# Builds the test binaries on the host, then runs the vcan one in a single QEMU guest
# (rig/vcan-vm.sh), where a missing vcan0 fails the test instead of skipping it.
set -euo pipefail
cd "$(dirname "$0")/.."

log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --release --no-run --message-format=json-render-diagnostics >"$log"
# The executable of the integration-test target named "vcan", from cargo's JSON messages.
bin=$(grep '"name":"vcan","src_path"' "$log" | grep -o '"executable":"[^"]*"' | cut -d'"' -f4 | tail -n 1)
[[ -x $bin ]] || { echo "test-vcan: no vcan test binary found" >&2; exit 1; }

rc=0
TOUCHDOWN_REQUIRE_VCAN=1 rig/vcan-vm.sh --timeout 600 -- "$bin" --nocapture "$@" || rc=$?
if ((rc == 0)); then echo "test-vcan: PASS"; else echo "test-vcan: FAIL (exit $rc)"; fi
exit "$rc"
