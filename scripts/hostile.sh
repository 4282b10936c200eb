#!/usr/bin/env bash
# scripts/hostile.sh [FRAMES] [SEED] -- FRAMES (default 1,000,000) malformed frames from a third
# process against the emulator and the reference controller on vcan0, beside a clean run of the
# same drop (scripts/hostile.py has the checks: nothing crashes, every frame counted by kind at
# both ends, the verdict unchanged). Where vcan0 exists it runs here, elsewhere in a QEMU guest
# (rig/vcan-vm.sh). Outside CI: 1,000,000 frames take a few minutes in the software guest.
# TOUCHDOWN_BIN=PATH uses that binary instead of building one; results in target/hostile/.
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-1000000}
seed=${2:-1}
bin=${TOUCHDOWN_BIN:-}
if [[ -z $bin ]]; then
	cargo build --release --quiet
	bin=target/release/touchdown
fi
scripts/setup.sh
cmd=(.venv/bin/python scripts/hostile.py --can vcan0 --frames "$frames" --seed "$seed" --out target/hostile --touchdown "$bin")
if [[ -e /sys/class/net/vcan0 ]]; then
	"${cmd[@]}"
else
	rig/vcan-vm.sh --timeout 3000 -- "${cmd[@]}"
fi
