#!/bin/bash
# In-memory scoring speed and index size of `--scoring thesis` and
# `--scoring enhanced` side by side (issue 15), through `pgmotion eval`:
# per data set of ../shared/data, each mode ROUNDS times (default 5), the
# fastest round's mean query time (descent of the query's frames into words
# plus its full ranking over every clip, LOO) and the index's postings.
# Writes a markdown table to stdout. Usage: bash bench/scoring.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-5}
D=../shared/data
cargo build --release -q -p pgmotion-cli
P=${CARGO_TARGET_DIR:-target}/release/pgmotion
echo "| data set | mode | mAP | query ms (best of $ROUNDS) | words | postings |"
echo "|---|---|---:|---:|---:|---:|"
for ds in hdm05-train bandai-namco-1 cmu-iclone-subset; do
  [ -e $D/$ds/labels.csv ] || { echo "| $ds | (absent) | | | | |"; continue; }
  for mode in thesis enhanced; do
    for r in $(seq 1 "$ROUNDS"); do
      $P eval --labels $D/$ds/labels.csv --poses-csv $D/$ds/poses-reference.csv --scoring $mode --format json
    done | python3 -c '
import json, sys
dec = json.JSONDecoder(); s = sys.stdin.read(); i = 0; runs = []
while i < len(s):
    while i < len(s) and s[i].isspace(): i += 1
    if i >= len(s): break
    o, i = dec.raw_decode(s, i); runs.append(o)
best = min(r["average"]["query_ms"] for r in runs)
r = runs[0]
if "enhanced" in r:
    ix = r["enhanced"]["index"]; words = sum(ix["words"]); post = sum(ix["postings"])
    detail = " (" + ", ".join("%s %d" % (c, p) for c, p in zip(ix["channels"], ix["postings"]) if p) + ")"
else:
    # the thesis index: one posting per (node, clip) reached; count it from the tree run
    words = r["vocabulary_nodes"]; post = None; detail = ""
print("| %s | %s | %.3f | %.3f | %d | %s |" % ("'$ds'", "'$mode'", r["average"]["map"], best, words,
      ("%d%s" % (post, detail)) if post is not None else "= enhanced nodes channel"))
'
  done
done
