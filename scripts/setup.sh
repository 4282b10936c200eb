#!/usr/bin/env bash
# Installs what touchdown needs beyond a Rust toolchain, on Debian as root (or with sudo): the
# font the PNG plots use, Slurm and MUNGE for the single-node cluster of the sweep tests
# (scripts/slurm.sh), can-utils (candump, canplayer, cansend: the vcan replay tests run the host's
# binaries in the guest), and a Python virtual environment (.venv) with the independent tools
# the tests check against (the `mcap` reader, the `rainflow` counter, the `cantools` CAN codec,
# `python-can`'s candump log reader, `websockets` and `protobuf` for the Foxglove WebSocket client,
# `crccheck` for the frame checksums). Idempotent: installs only what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
for p in fonts-dejavu-core python3-venv slurmctld slurmd slurm-client munge can-utils; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' || need_apt+=("$p")
done
# A python3 that is not Debian's (pyenv, /usr/local) brings its own venv module.
if python3 -c 'import venv, ensurepip' 2>/dev/null; then
  need_apt=("${need_apt[@]/python3-venv}")
fi
need_apt=($(printf '%s\n' "${need_apt[@]}" | grep -v '^$' || true))

if ((${#need_apt[@]})); then
  sudo=""
  [[ $(id -u) == 0 ]] || sudo="sudo"
  echo "setup: installing ${need_apt[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi

command -v cargo >/dev/null || { echo "setup: cargo not found: install Rust 1.95 or newer (rustup)" >&2; exit 1; }

# Python oracles for the tests, pinned to the major versions the tests were written against.
if ! .venv/bin/python -c 'import mcap, rainflow, cantools, can, websockets, google.protobuf, crccheck' 2>/dev/null; then
  echo "setup: creating .venv with the Python test oracles" >&2
  python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check 'mcap>=1.2,<2' 'rainflow>=3.2,<4' 'cantools>=39' 'python-can>=4.2,<5' \
    'websockets>=13,<16' 'protobuf>=5,<7' 'crccheck>=1.3,<2'
fi
