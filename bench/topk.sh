#!/usr/bin/env bash
# Top-k search benchmark (issue 10): latency of the best 20 clips,
#   motion_similar(q, index, k => 20)          (new: partial selection,
#                                               k clips verified)
#   SELECT * FROM motion_similar(q, index) LIMIT 20   (the pre-k way: every
#                                               clip ordered and verified,
#                                               since a set-returning
#                                               function in FROM is
#                                               materialised before LIMIT)
# on synthetic clips (120 frames each, poses drawn from 20,000 values) at
# each size in frames, warm (one session, after a first search), and the
# first search in a new session. Writes a Markdown table to
# bench/results/topk.md (or $2).
#   bash bench/topk.sh [SIZES=100000,1000000] [OUT]
# Private cluster "bench-topk", port ${PGMOTION_TOPK_PORT:-54372}; the
# extension must be installed. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${1:-100000,1000000}
OUT=${2:-bench/results/topk.md}
PORT=${PGMOTION_TOPK_PORT:-54372}
QUERIES=${PGMOTION_TOPK_QUERIES:-50}
trap 'bash scripts/pg-cluster.sh stop bench-topk >/dev/null 2>&1 || true' EXIT
bash scripts/pg-cluster.sh start bench-topk "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env bench-topk "$PORT")"
q() { psql -X -q -A -t -v ON_ERROR_STOP=1 -d topk_bench "$@"; }
dropdb --if-exists topk_bench >/dev/null 2>&1; createdb topk_bench
q -c "CREATE EXTENSION pgmotion"
{
  echo "# Top-k search: k = 20"
  echo
  echo "Command: \`bash bench/topk.sh $SIZES\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r); shared with other sessions"
  echo "(load average at start: $(cut -d' ' -f1-3 /proc/loadavg)). PostgreSQL $(q -c 'SHOW server_version')."
  echo "Synthetic clips of 120 frames, poses drawn from 20,000 values; $QUERIES queries (clips of the table), warm,"
  echo "one session; 'first' is one search in a new session (decodes the index)."
  echo
  echo "| frames | clips | k => 20 p50 ms | k => 20 p95 ms | LIMIT 20 p50 ms | LIMIT 20 p95 ms | first search ms |"
  echo "|---:|---:|---:|---:|---:|---:|---:|"
} > "$OUT.tmp"
for frames in ${SIZES//,/ }; do
  clips=$((frames / 120))
  q -c "DROP TABLE IF EXISTS bt" -c "CREATE TABLE bt (id bigint PRIMARY KEY, poses pose[])" \
    -c "INSERT INTO bt SELECT g, ARRAY(SELECT (abs(hashint8(g % 5000 * 7 + f / 3)) % 20000)::bigint::bit(39)::pose
                                      FROM generate_series(1, 120) f) FROM generate_series(1, $clips) g" \
    -c "CREATE INDEX bt_motion ON bt USING vocabtree (poses)" -c "VACUUM ANALYZE bt"
  first=$(q -c "\\timing on" -c "SELECT count(*) FROM motion_similar(1, 'bt_motion', k => 20)" | sed -n 's/^Time: \([0-9.]*\) ms.*/\1/p')
  stats=$(q <<SQL
CREATE TEMP TABLE t (how text, ms float8);
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint;
BEGIN
  PERFORM count(*) FROM motion_similar(1, 'bt_motion', k => 20);
  FOR i IN 1..$QUERIES LOOP
    SELECT poses INTO qp FROM bt WHERE id = 1 + (i * 7919) % $clips;
    t0 := clock_timestamp();
    SELECT count(*) INTO n FROM motion_similar(qp, 'bt_motion', k => 20);
    INSERT INTO t VALUES ('k', extract(epoch FROM clock_timestamp() - t0) * 1000);
    t0 := clock_timestamp();
    SELECT count(*) INTO n FROM (SELECT * FROM motion_similar(qp, 'bt_motion') LIMIT 20) x;
    INSERT INTO t VALUES ('limit', extract(epoch FROM clock_timestamp() - t0) * 1000);
  END LOOP;
END \$\$;
SELECT string_agg(v, ' | ') FROM (
  SELECT round(percentile_cont(p) WITHIN GROUP (ORDER BY ms)::numeric, 2)::text AS v, how, p
    FROM t, (VALUES (0.5), (0.95)) p(p) GROUP BY how, p ORDER BY how, p) x;
SQL
)
  echo "| $frames | $clips | $stats | $first |" >> "$OUT.tmp"
  echo "$frames frames: $stats | first $first"
done
mv "$OUT.tmp" "$OUT"
cat "$OUT"
