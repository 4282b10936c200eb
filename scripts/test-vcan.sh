#!/usr/bin/env bash
# scripts/test-vcan.sh [TEST ARGS...] -- the tests on real vcan: the SocketCAN smoke test
# (tests/vcan.rs) and the rig over vcan, emulator and controller as separate processes
# (tests/vcan_rig.rs). Builds the test binaries on the host, then runs both in a single QEMU
# guest (rig/vcan-vm.sh), where a missing vcan0 fails the tests instead of skipping them.
set -euo pipefail
cd "$(dirname "$0")/.."

log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --release --no-run --message-format=json-render-diagnostics >"$log"
# The executable of the integration-test target named $1, from cargo's JSON messages.
test_bin() {
	grep "\"name\":\"$1\",\"src_path\"" "$log" | grep -o '"executable":"[^"]*"' | cut -d'"' -f4 | tail -n 1
}
smoke=$(test_bin vcan)
rig=$(test_bin vcan_rig)
for b in "$smoke" "$rig"; do
	[[ -x $b ]] || { echo "test-vcan: a vcan test binary is missing ($b)" >&2; exit 1; }
done

rc=0
# The rig's tests share vcan0: one at a time.
TOUCHDOWN_REQUIRE_VCAN=1 rig/vcan-vm.sh --timeout 1500 -- bash -c \
	'"$1" --nocapture "${@:3}" && "$2" --nocapture --test-threads 1 "${@:3}"' \
	test-vcan "$smoke" "$rig" "$@" || rc=$?
if ((rc == 0)); then echo "test-vcan: PASS"; else echo "test-vcan: FAIL (exit $rc)"; fi
exit "$rc"
