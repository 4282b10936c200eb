#!/usr/bin/env bash
# scripts/soak.sh [CYCLES] -- the soak of repeated drops on real vcan: emulator and reference
# controller as separate processes on vcan0 (scripts/soak.py has the checks). CYCLES defaults
# to $TOUCHDOWN_SOAK_CYCLES or 20. Where vcan0 exists (scripts/vcan-up.sh) it runs here;
# elsewhere in a QEMU guest (rig/vcan-vm.sh). Results in target/soak/: the MCAP log and
# soak-junit.xml.
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=${1:-${TOUCHDOWN_SOAK_CYCLES:-20}}
# The features of scripts/test.sh's build (the vcan tests' gate), so that the soak reuses its
# binary instead of building the crate a second time.
cargo build --release --quiet --features vcan-tests
scripts/setup.sh
cmd=(.venv/bin/python scripts/soak.py --can vcan0 --cycles "$cycles" --out target/soak)
if [[ -e /sys/class/net/vcan0 ]]; then
	"${cmd[@]}"
else
	rig/vcan-vm.sh --timeout 3000 -- "${cmd[@]}"
fi
