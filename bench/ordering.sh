#!/usr/bin/env bash
# The ordered index scan (issue 10, item 2): latency of the best 20 clips as
#   motion_similar(q, index, k => 20)                       (the function)
#   SELECT id FROM bt ORDER BY poses <=> q LIMIT 20           (the operator)
#   ... WHERE tag < 10 / tag = 0 ORDER BY ... LIMIT 20        (a filter that
#                                                              keeps 10 % / 1 %)
#   ... JOIN assets ... WHERE a.studio = 'north' ...          (a join, 10 %)
# and the same operator query with index scans off (a sort over <=> computed
# row by row: what the planner's alternative costs), with the plan each one
# got; backend memory (RssAnon) before and after 100 operator searches in
# one session; throughput of the operator query with 1, 2 and 8 clients
# (pgbench, 15 s each). Synthetic clips of 120 frames, poses drawn from
# 20,000 values, as bench/topk.sh. Writes bench/results/ordering.md (or $2).
#   bash bench/ordering.sh [SIZES=100000,1000000] [OUT]
# Private cluster "bench-order" (port ${PGMOTION_ORDER_PORT:-54373}) run from
# a snapshot of the installation (bench/snapshot.sh). Timings are reported,
# never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${1:-100000,1000000}
OUT=${2:-bench/results/ordering.md}
PORT=${PGMOTION_ORDER_PORT:-54373}
QUERIES=${PGMOTION_ORDER_QUERIES:-40}
source bench/snapshot.sh
pg_snapshot bench-order
trap 'bash scripts/pg-cluster.sh stop bench-order >/dev/null 2>&1 || true' EXIT
bash scripts/pg-cluster.sh start bench-order "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env bench-order "$PORT")"
q() { psql -X -q -A -t -v ON_ERROR_STOP=1 -d order_bench "$@"; }
dropdb --if-exists order_bench >/dev/null 2>&1; createdb order_bench
q -c "CREATE EXTENSION pgmotion"
{
  echo "# Ordered index scan: ORDER BY poses <=> q LIMIT 20"
  echo
  echo "Command: \`bash bench/ordering.sh $SIZES\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r)"
  echo "(load average at start: $(cut -d' ' -f1-3 /proc/loadavg)). PostgreSQL $(q -c 'SHOW server_version'), from a snapshot of the installation, default settings."
  echo "Synthetic clips of 120 frames, poses drawn from 20,000 values; $QUERIES queries (clips of the table), warm,"
  echo "one session, p50 / p95 in ms; the plan's scan of \`bt\` in brackets."
  echo
} > "$OUT.tmp"
for frames in ${SIZES//,/ }; do
  clips=$((frames / 120))
  q -c "DROP TABLE IF EXISTS bt, assets" \
    -c "CREATE TABLE bt (id bigint PRIMARY KEY, tag int, poses pose[])" \
    -c "INSERT INTO bt SELECT g, g % 100, ARRAY(SELECT (abs(hashint8(g % 5000 * 7 + f / 3)) % 20000)::bigint::bit(39)::pose
                                      FROM generate_series(1, 120) f) FROM generate_series(1, $clips) g" \
    -c "CREATE INDEX bt_motion ON bt USING vocabtree (poses)" \
    -c "CREATE TABLE assets (clip_id bigint PRIMARY KEY, studio text)" \
    -c "INSERT INTO assets SELECT g, CASE WHEN g % 10 = 3 THEN 'north' ELSE 'south' END FROM generate_series(1, $clips) g" \
    -c "VACUUM ANALYZE bt" -c "VACUUM ANALYZE assets"
  size=$(q -c "SELECT pg_relation_size('bt_motion')")
  declare -A SQL=(
    [function]="SELECT count(*) FROM motion_similar(qp, 'bt_motion', k => 20)"
    [operator]="SELECT count(*) FROM (SELECT id FROM bt ORDER BY poses <=> qp LIMIT 20) x"
    [filter10]="SELECT count(*) FROM (SELECT id FROM bt WHERE tag < 10 ORDER BY poses <=> qp LIMIT 20) x"
    [filter1]="SELECT count(*) FROM (SELECT id FROM bt WHERE tag = 0 ORDER BY poses <=> qp LIMIT 20) x"
    [join10]="SELECT count(*) FROM (SELECT b.id FROM bt b JOIN assets a ON a.clip_id = b.id WHERE a.studio = 'north' ORDER BY b.poses <=> qp LIMIT 20) x"
  )
  cases="function operator filter10 filter1 join10"
  row="| $frames | $clips | $((size / 1024)) |"
  for c in $cases sorted; do
    if [ "$c" = sorted ]; then sql=${SQL[operator]}; setting="SET enable_indexscan = off;"; else sql=${SQL[$c]}; setting=""; fi
    explain=${sql//qp/(SELECT poses FROM bt WHERE id = 1)}
    # the scan of bt itself, not the subquery's (alias bt_1)
    plan=$(q -c "$setting EXPLAIN (COSTS OFF) $explain" | sed -E 's/^ *(->)? *//' \
             | grep -E '^(Index Scan using [a-z_]+ on bt( b)?|Seq Scan on bt( b)?|Bitmap Heap Scan on bt( b)?|Function Scan on motion_similar)$' | head -1 || true)
    stats=$(q <<SQL
$setting
CREATE TEMP TABLE t (ms float8);
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint;
BEGIN
  SELECT poses INTO qp FROM bt WHERE id = 1;
  ${sql/qp/qp} INTO n;
  FOR i IN 1..$QUERIES LOOP
    SELECT poses INTO qp FROM bt WHERE id = 1 + (i * 7919) % $clips;
    t0 := clock_timestamp();
    ${sql} INTO n;
    INSERT INTO t VALUES (extract(epoch FROM clock_timestamp() - t0) * 1000);
  END LOOP;
END \$\$;
SELECT round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 2) || ' / ' ||
       round(percentile_cont(0.95) WITHIN GROUP (ORDER BY ms)::numeric, 2) FROM t;
SQL
)
    [ "$c" = function ] && plan="Function Scan"
    row+=" $stats [${plan:-?}] |"
    echo "$frames $c: $stats [$plan]"
  done
  # backend memory before and after 100 operator searches, one session
  mem=$(q <<SQL
SELECT pg_backend_pid() AS pid \gset
\setenv BACKEND :pid
\! awk '/^RssAnon/ {print "before", \$2}' /proc/\$BACKEND/status
SELECT count(*) FROM (SELECT id FROM bt ORDER BY poses <=> (SELECT poses FROM bt WHERE id = 1) LIMIT 20) x;
\! awk '/^RssAnon/ {print "first", \$2}' /proc/\$BACKEND/status
DO \$\$ DECLARE qp pose[]; n bigint; BEGIN
  FOR i IN 1..100 LOOP
    SELECT poses INTO qp FROM bt WHERE id = 1 + (i * 7919) % $clips;
    SELECT count(*) INTO n FROM (SELECT id FROM bt ORDER BY poses <=> qp LIMIT 20) x;
  END LOOP; END \$\$;
\! awk '/^RssAnon/ {print "after", \$2}' /proc/\$BACKEND/status
SQL
)
  b=$(awk '/^before/ {print $2}' <<<"$mem"); f=$(awk '/^first/ {print $2}' <<<"$mem"); a=$(awk '/^after/ {print $2}' <<<"$mem")
  row+=" $((b / 1024)).$((b % 1024 * 10 / 1024)) → $((f / 1024)).$((f % 1024 * 10 / 1024)) → $((a / 1024)).$((a % 1024 * 10 / 1024)) |"
  # throughput, 1, 2 and 8 clients
  script=$(mktemp)
  printf '%s\n' "\\set id random(1, $clips)" \
    "SELECT id FROM bt ORDER BY poses <=> (SELECT poses FROM bt WHERE id = :id) LIMIT 20;" > "$script"
  for c in 1 2 8; do
    tps=$("$PGBIN/pgbench" -n -c $c -j $c -T 15 -f "$script" order_bench 2>/dev/null | sed -n 's/^tps = \([0-9.]*\).*/\1/p' | head -1)
    row+=" ${tps%.*} |"
    echo "$frames: $c clients: $tps tps"
  done
  rm -f "$script"
  ROWS+=("$row")
done
{
  echo "| frames | clips | index KB | motion_similar k => 20 | ORDER BY <=> LIMIT 20 | + WHERE keeps 10 % | + WHERE keeps 1 % | + JOIN, 10 % | index scans off (sort) | backend RssAnon MB: new → 1 search → 101 | tps 1 client | tps 2 | tps 8 |"
  echo "|---:|---:|---:|---|---|---|---|---|---|---|---:|---:|---:|"
  printf '%s\n' "${ROWS[@]}"
} >> "$OUT.tmp"
mv "$OUT.tmp" "$OUT"
cat "$OUT"
