#!/usr/bin/env bash
# The pgmotion benchmark suite: one command.
#
#   bash bench/run.sh [--sizes 100000,1000000,10000000] [--smoke] [--out DIR] [pgmotion bench-sql options]
#
# Builds the `pgmotion` CLI (release), starts the private cluster `bench`
# (port ${PGMOTION_BENCH_PORT:-54350}, loopback, under ${PGMOTION_RUN:-/tmp/pgmotion}/bench;
# `bench-smoke` on port 54351 with --smoke)
# with the settings below, recreates database pgmotion_bench with the
# extension (which must be installed: scripts/demo.sh or cargo pgrx install),
# and runs `pgmotion bench-sql` (crates/cli/src/bench_sql.rs), which writes
# RESULTS.md, results.json and PNG plots to bench/results (or --out).
# Uses ../shared/data when present, else the synthetic corpus.
#
# --smoke: 40,000 frames, few queries, short timeouts, bandai (or synthetic)
# only, written to ${PGMOTION_RUN:-/tmp/pgmotion}/bench-smoke-results; about a
# minute. Timings are never asserted. The cluster is stopped at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
CMDLINE="bash bench/run.sh $*"
SIZES=""; OUT=""; SMOKE=0; EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sizes) SIZES=$2; shift 2 ;;
    --sizes=*) SIZES=${1#--sizes=}; shift ;;
    --out) OUT=$2; shift 2 ;;
    --smoke) SMOKE=1; shift ;;
    *) EXTRA+=("$1"); shift ;;
  esac
done
# The smoke run (part of the test command) has its own cluster, so that it
# can run while a full run is in progress.
if [ "$SMOKE" = 1 ]; then
  NAME=bench-smoke; PORT=${PGMOTION_BENCH_PORT:-54351}
  SIZES=${SIZES:-40000}; OUT=${OUT:-$RUN/bench-smoke-results}
  EXTRA=(--smoke --queries 5 --rounds 2 --peer-queries 1 --timeout-s 10 "${EXTRA[@]}")
else
  NAME=bench; PORT=${PGMOTION_BENCH_PORT:-54350}
  SIZES=${SIZES:-100000,1000000,10000000}; OUT=${OUT:-bench/results}
fi

# Cluster settings (stated in RESULTS.md).
SETTINGS=(
  "shared_buffers = '2GB'"
  "effective_cache_size = '8GB'"
  "work_mem = '64MB'"
  "maintenance_work_mem = '1GB'"
  "max_wal_size = '16GB'"
  "checkpoint_timeout = '30min'"
  "jit = off"
)
[ "$SMOKE" = 1 ] && SETTINGS[0]="shared_buffers = '256MB'"

echo "==> building the pgmotion CLI (release)"
cargo build --release -q -p pgmotion-cli
PGMOTION="${CARGO_TARGET_DIR:-target}/release/pgmotion"

# The cluster runs from a private snapshot of the installation
# (bench/snapshot.sh). PGMOTION_BENCH_SNAPSHOT=0 uses the system one.
if [ "${PGMOTION_BENCH_SNAPSHOT:-1}" = 1 ]; then
  source bench/snapshot.sh
  pg_snapshot "$NAME"
fi

echo "==> cluster $NAME on port $PORT"
bash scripts/pg-cluster.sh start $NAME "$PORT"
eval "$(bash scripts/pg-cluster.sh env $NAME "$PORT")"
for s in "${SETTINGS[@]}"; do psql -X -q -d postgres -c "ALTER SYSTEM SET $s"; done
# Restart so that shared_buffers takes effect.
bash scripts/pg-cluster.sh stop $NAME
bash scripts/pg-cluster.sh start $NAME "$PORT"
trap 'bash scripts/pg-cluster.sh stop '"$NAME"' || true' EXIT
psql -X -q -d postgres -c "DROP DATABASE IF EXISTS pgmotion_bench" -c "CREATE DATABASE pgmotion_bench"
psql -X -q -d pgmotion_bench -c "CREATE EXTENSION pgmotion"
SNAPNOTE=""
[ -n "${SNAP:-}" ] && SNAPNOTE=" The server ran from a private snapshot of the PostgreSQL 15 installation taken at the start ($SNAP; pgmotion.so sha256 $(sha256sum "$SNAP$LIB/pgmotion.so" | cut -c1-16), installed $(date -u -r "$SNAP$LIB/pgmotion.so" '+%F %T UTC')), so that reinstalls during the run could not change it."
NOTE="Cluster \`$NAME\` (scripts/pg-cluster.sh: initdb --auth=trust, fsync on, wal_level replica, loopback) with ALTER SYSTEM: $(printf '`%s`, ' "${SETTINGS[@]}" | sed 's/, $//').$SNAPNOTE"

echo "==> pgmotion bench-sql --sizes $SIZES --out $OUT"
mkdir -p "$OUT"
"$PGMOTION" bench-sql --db "host=$PGHOST port=$PORT user=$PGUSER dbname=pgmotion_bench" \
  --data ../shared/data --sizes "$SIZES" --out "$OUT" --command "$CMDLINE" --cluster-note "$NOTE" "${EXTRA[@]}"
echo "==> wrote $OUT/RESULTS.md"
