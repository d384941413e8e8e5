#!/usr/bin/env bash
# In-memory locate benchmark (issue 13): CPU time per query of the exact
# fast search over a LocateTable (crates/core/src/locate.rs) over takes
# assembled REPLICATE times from hdm05-train (every 4th frame, 30 Hz;
# 11,342 frames per copy, so 176 copies ≈ 2.0 M frames), oracle off.
# Two kinds of queries:
#   self     clip intervals cut from the takes (every copy holds them: the
#            k best are exact copies, the easy case for the bounds);
#   held-out HDM_dg_'s clips are kept out of the takes and queried whole
#            (another actor's performances: 260 copies of the other two
#            actors' takes ≈ 2.06 M frames).
#   bash bench/locate.sh [REPLICATE_SELF] [REPLICATE_HELD_OUT] [QUERIES] [K]
# Needs ../shared/data/hdm05-train. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
RS=${1:-176}
RH=${2:-260}
Q=${3:-40}
K=${4:-50}
D=../shared/data/hdm05-train
[ -d "$D" ] || { echo "note: $D not found, locate bench skipped"; exit 0; }
cargo build --release -q -p pgmotion-cli
T=${CARGO_TARGET_DIR:-target}
A=(--labels "$D/labels.csv" --poses-csv "$D/poses-reference.csv" --frame-step 4 --oracle-every 0 --max-queries "$Q" --k "$K")
echo "# self queries, $RS copies"
"$T/release/pgmotion" eval --locate "${A[@]}" --replicate "$RS" | tail -1
echo "# held-out actor (HDM_dg_), $RH copies"
"$T/release/pgmotion" eval --locate "${A[@]}" --replicate "$RH" --query-from HDM_dg_ | tail -1
