#!/usr/bin/env bash
# The whole test suite: set up, then every unit and integration test in release mode (the physics
# tests are numerically heavy), then the SocketCAN tests on real vcan (tests/vcan, inside a
# throw-away QEMU guest where the kernel has no CAN: rig/vcan-vm.sh), then the soak of repeated drops on vcan
# (scripts/soak.sh, $TOUCHDOWN_SOAK_CYCLES cycles, default 20), then one closing line with the
# totals. TOUCHDOWN_SKIP_VCAN=1 leaves out the vcan part and the soak.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
log=$(mktemp)
trap 'rm -f "$log"' EXIT
set +e
# One build for the host and the guest: the vcan binary needs the `vcan-tests` feature, and the
# same features everywhere keep cargo from building the crate twice. The host runs every test
# binary but that one (tests/*/main.rs: physics, io, system, realtime), the unit tests and the
# benchmarks in test mode.
host_tests=()
for main in tests/*/main.rs; do
	name=$(basename "$(dirname "$main")")
	[[ $name == vcan ]] || host_tests+=(--test "$name")
done
cargo test --release --features vcan-tests --lib --bins --benches "${host_tests[@]}" "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
if [[ $status == 0 && ${TOUCHDOWN_SKIP_VCAN:-0} != 1 ]]; then
	scripts/test-vcan.sh 2>&1 | tee -a "$log"
	status=${PIPESTATUS[0]}
fi
if [[ $status == 0 && ${TOUCHDOWN_SKIP_VCAN:-0} != 1 ]]; then
	# The binary the tests above ran (cargo test builds it for them).
	TOUCHDOWN_BIN=target/release/touchdown scripts/soak.sh 2>&1 | tee -a "$log"
	status=${PIPESTATUS[0]}
fi
set -e
passed=$(grep -oE '^test result: .* ([0-9]+) passed' "$log" | grep -oE '[0-9]+ passed' | awk '{s+=$1} END {print s+0}')
failed=$(grep -oE '[0-9]+ failed;' "$log" | awk '{s+=$1} END {print s+0}')
echo "tests: $passed passed, $failed failed"
exit "$status"
