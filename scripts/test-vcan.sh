#!/usr/bin/env bash
# scripts/test-vcan.sh [TEST ARGS...] -- the tests on real vcan: the SocketCAN smoke test
# (tests/vcan.rs), the rig over vcan, emulator and controller as separate processes
# (tests/vcan_rig.rs), and replay and can-utils (tests/vcan_replay.rs: candump, canplayer).
# Builds the test binaries on the host, then runs them in a single QEMU guest
# (rig/vcan-vm.sh), where a missing vcan0 fails the tests instead of skipping them.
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
replay=$(test_bin vcan_replay)
for b in "$smoke" "$rig" "$replay"; do
	[[ -x $b ]] || { echo "test-vcan: a vcan test binary is missing ($b)" >&2; exit 1; }
done

rc=0
# The rig's and the replay's tests share vcan0: one at a time.
TOUCHDOWN_REQUIRE_VCAN=1 rig/vcan-vm.sh --timeout 1800 -- bash -c \
	'"$1" --nocapture "${@:4}" && "$2" --nocapture --test-threads 1 "${@:4}" && "$3" --nocapture --test-threads 1 "${@:4}"' \
	test-vcan "$smoke" "$rig" "$replay" "$@" || rc=$?
if ((rc == 0)); then echo "test-vcan: PASS"; else echo "test-vcan: FAIL (exit $rc)"; fi
exit "$rc"
