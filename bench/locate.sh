#!/usr/bin/env bash
# In-memory locate benchmark (issue 13): CPU time per query of the exact
# fast search (crates/core/src/locate.rs) over takes assembled REPLICATE
# times from hdm05-train (every 4th frame, 30 Hz), oracle off.
#   bash bench/locate.sh [REPLICATE] [QUERIES]
# Needs ../shared/data/hdm05-train. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
R=${1:-16}
Q=${2:-10}
D=../shared/data/hdm05-train
[ -d "$D" ] || { echo "note: $D not found, locate bench skipped"; exit 0; }
cargo build --release -q -p pgmotion-cli
target/release/pgmotion eval --locate --labels "$D/labels.csv" --poses-csv "$D/poses-reference.csv" \
  --frame-step 4 --replicate "$R" --max-queries "$Q" --oracle-every 0
