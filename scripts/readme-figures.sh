#!/usr/bin/env bash
# The README's pictures, from a run of the current code: the default `touchdown emulate` (the
# paper's machine, power lost at 0.2 s, the reference controller), its state logged at every
# step rather than every 10th so the orbit is drawn from every step, through `touchdown plot`.
# Usage: scripts/readme-figures.sh (writes docs/figures/readme/)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
./target/release/touchdown emulate --log-every-steps 1 --no-publish --out "$dir/default.mcap"
./target/release/touchdown plot "$dir/default.mcap" --out "$dir/plots" >/dev/null
mkdir -p docs/figures/readme
for f in orbit-A contact-force whirl; do
  cp "$dir/plots/default-$f.png" "docs/figures/readme/$f.png"
done
