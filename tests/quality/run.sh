#!/usr/bin/env bash
# Retrieval quality through SQL: the shared datasets are loaded with
# `pgmotion load`, indexed with vocabtree, and every clip of a label with at
# least 5 clips queries motion_similar leave-one-out (tests/quality/eval.sql).
# Fails below the targets of the vocabulary-tree issue: hdm05-train
# rank-weighted >= 0.90 and mAP >= 0.88, bandai-namco-1 rank-weighted >= 0.37.
# Then the enhanced scoring: SQL figures equal to `pgmotion eval --scoring
# enhanced` (below). Skips (exit 0, with a note) when ../shared/data is absent.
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
# Enhanced scoring through SQL: the same clips loaded with their motion cues
# (pgmotion load --cues), an index WITH (scoring = 'enhanced', ...) per
# setting, and the figures compared with `pgmotion eval --scoring enhanced`
# on the same files and settings (equal to the third decimal: one tree, one
# score). Settings: the fixed default, and the weights learned on all of
# each data set (docs/retrieval-report.md, "Weights carried between data
# sets"): hdm05-train's (1, 0.5, 0.25, 0.5), beta 20, and bandai-namco-1's
# (0, 0, 0.25, 0), each run on both data sets.
for spec in hdm:hdm05-train bandai:bandai-namco-1; do
  IFS=: read -r tbl dir <<<"$spec"
  "$PGM" load --quiet --cues --db "host=$PGHOST port=$PGPORT user=$PGUSER dbname=quality" --table "${tbl}_cued" "$DATA/$dir/labels.csv"
  for setting in "default:1,0,1,1:0" "hdm05:1,0.5,0.25,0.5:20" "bandai:0,0,0.25,0:0"; do
    IFS=: read -r name weights beta <<<"$setting"
    PGOPTIONS="-c client_min_messages=warning" psql -X -q -d quality -c "DROP INDEX IF EXISTS ${tbl}_cued_motion" \
      -c "CREATE INDEX ${tbl}_cued_motion ON ${tbl}_cued USING vocabtree (poses) WITH (scoring = 'enhanced', weights = '$weights', dtw_weight = $beta)"
    read -r rs map p10 labels < <(psql -X -q -d quality -tA -F ' ' -v tbl="${tbl}_cued" -v idx="${tbl}_cued_motion" -f tests/quality/eval.sql)
    read -r _ _ crs cmap cp10 _ < <("$PGM" eval --labels "$DATA/$dir/labels.csv" --scoring enhanced --weights "$weights" --dtw-weight "$beta" | grep '^average')
    echo "$dir, enhanced ($name weights $weights, dtw_weight $beta): SQL rank-weighted $rs, mAP $map, P@10 $p10; CLI $crs / $cmap / $cp10"
    if awk -v a="$rs" -v b="$map" -v c="$p10" -v x="$crs" -v y="$cmap" -v z="$cp10" \
         'function d(u, v) { return u > v ? u - v : v - u } BEGIN { exit !(d(a, x) <= 0.001 && d(b, y) <= 0.001 && d(c, z) <= 0.001) }'; then
      echo "PASS: $dir enhanced ($name) through SQL equals the CLI"
    else
      echo "FAIL: $dir enhanced ($name) through SQL differs from the CLI"; status=1
    fi
  done
done
exit $status
