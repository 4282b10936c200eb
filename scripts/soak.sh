#!/usr/bin/env bash
# scripts/soak.sh [--in-process] [CYCLES] -- the soak of repeated drops on real vcan: emulator
# and reference controller as separate processes on vcan0 (scripts/soak.py has the checks).
# CYCLES defaults to $TOUCHDOWN_SOAK_CYCLES or 20. Where vcan0 exists (scripts/vcan-up.sh) it
# runs here; elsewhere in a QEMU guest (rig/vcan-vm.sh). With --in-process, the emulator alone on
# this machine, in real time, with the reference controller on its in-process bus (the long
# soak: `scripts/soak.sh --in-process 1000`, about 17 minutes). Results in target/soak/ (or
# target/soak-in-process/): the MCAP log, soak-junit.xml, rss.csv and files.csv (open files and
# log size through the run), emulator.json and controller.json (the reports).
# TOUCHDOWN_BIN=PATH soaks that binary instead of building one.
set -euo pipefail
cd "$(dirname "$0")/.."
in_process=0
if [[ ${1:-} == --in-process ]]; then
	in_process=1
	shift
fi
cycles=${1:-${TOUCHDOWN_SOAK_CYCLES:-20}}
# $TOUCHDOWN_BIN: a binary already built (scripts/test.sh passes the one its tests ran: a
# `cargo build` after `cargo test` builds the crate again, against dependencies whose features
# the dev-dependencies do not widen).
bin=${TOUCHDOWN_BIN:-}
if [[ -z $bin ]]; then
	cargo build --release --quiet
	bin=target/release/touchdown
fi
scripts/setup.sh
if ((in_process)); then
	exec .venv/bin/python scripts/soak.py --can loopback --cycles "$cycles" --out target/soak-in-process --touchdown "$bin"
fi
cmd=(.venv/bin/python scripts/soak.py --can vcan0 --cycles "$cycles" --out target/soak --touchdown "$bin")
if [[ -e /sys/class/net/vcan0 ]]; then
	"${cmd[@]}"
else
	rig/vcan-vm.sh --timeout 3000 -- "${cmd[@]}"
fi
