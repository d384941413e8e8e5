#!/usr/bin/env bash
# Retrieval quality through SQL: the shared datasets are loaded with
# `pgmotion load`, indexed with vocabtree, and every clip of a label with at
# least 5 clips queries motion_similar leave-one-out (tests/quality/eval.sql).
# Fails below the targets of the vocabulary-tree issue: hdm05-train
# rank-weighted >= 0.90 and mAP >= 0.88, bandai-namco-1 rank-weighted >= 0.37.
# Skips (exit 0, with a note) when ../shared/data is absent.
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=../shared/data
if [ ! -f "$DATA/hdm05-train/labels.csv" ] || [ ! -f "$DATA/bandai-namco-1/labels.csv" ]; then
  echo "note: $DATA absent; retrieval quality through SQL not checked"; exit 0
fi
PORT=${PGMOTION_QUALITY_PORT:-54338}
cargo build -q --release -p pgmotion-cli
PGM=${CARGO_TARGET_DIR:-target}/release/pgmotion
bash scripts/pg-cluster.sh start quality "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env quality "$PORT")"
trap 'bash scripts/pg-cluster.sh stop quality >/dev/null 2>&1 || true' EXIT
psql -X -q -d postgres -c "SET client_min_messages = warning" -c "DROP DATABASE IF EXISTS quality" -c "CREATE DATABASE quality"
psql -X -q -d quality -c "CREATE EXTENSION pgmotion"
status=0
# (the issue sets no mAP target for bandai-namco-1: 0 means none)
for spec in hdm:hdm05-train:0.90:0.88 bandai:bandai-namco-1:0.37:0; do
  IFS=: read -r tbl dir min_rs min_map <<<"$spec"
  "$PGM" load --quiet --db "host=$PGHOST port=$PGPORT user=$PGUSER dbname=quality" --table "$tbl" "$DATA/$dir/labels.csv"
  psql -X -q -d quality -c "CREATE INDEX ${tbl}_motion ON $tbl USING vocabtree (poses)"
  read -r rs map p10 labels < <(psql -X -q -d quality -tA -F ' ' -v tbl="$tbl" -v idx="${tbl}_motion" -f tests/quality/eval.sql)
  echo "$dir: rank-weighted $rs, mAP $map, P@10 $p10 over $labels labels"
  want="rank-weighted >= $min_rs"; [ "$min_map" != 0 ] && want+=", mAP >= $min_map"
  if awk -v a="$rs" -v b="$min_rs" -v c="$map" -v d="$min_map" 'BEGIN { exit !(a >= b && c >= d) }'; then
    echo "PASS: $dir meets $want"
  else
    echo "FAIL: $dir below $want"; status=1
  fi
done
exit $status
