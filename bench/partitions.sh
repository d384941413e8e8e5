#!/usr/bin/env bash
# Partitions benchmark (issue 16): one library of CLIPS synthetic clips
# (6-16 poses drawn from 400 values) as one table and as a table hash
# partitioned 1, 10 and 100 ways, all on one vocabulary, searched with
# k = 10 two ways: motion_similar(q, parent, k => 10) and ORDER BY poses <=> q
# LIMIT 10 on the parent (a Merge Append of the partitions' index scans,
# each with the library's statistics). p50 and p95 over QUERIES queries,
# one session, warm, and the first search of a new session. Writes
# bench/results/partitions.md (or $2).
#   bash bench/partitions.sh [CLIPS=10000] [OUT]
# Cluster bench-parts on port ${PGMOTION_PARTS_BENCH_PORT:-54396}, run from
# a snapshot of the installation; timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
CLIPS=${1:-10000}
OUT=${2:-bench/results/partitions.md}
PORT=${PGMOTION_PARTS_BENCH_PORT:-54396}
QUERIES=${PGMOTION_PARTS_QUERIES:-40}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
source bench/snapshot.sh
pg_snapshot bench-parts
trap 'bash scripts/pg-cluster.sh stop bench-parts >/dev/null 2>&1 || true' EXIT
bash scripts/pg-cluster.sh start bench-parts "$PORT" >/dev/null
export PGHOST="$RUN/bench-parts/sock" PGPORT=$PORT PGUSER=postgres
dropdb --if-exists parts_bench >/dev/null 2>&1; createdb parts_bench
on() { psql -X -q -A -t -v ON_ERROR_STOP=1 -d parts_bench "$@"; }
CLIP="ARRAY(SELECT (abs(hashint8(g % 97 * 1000 + f)) % 400)::bigint::bit(39)::pose FROM generate_series(1, 6 + (g % 11)::int) f)"
on -c "CREATE EXTENSION pgmotion" \
   -c "CREATE TABLE one (id bigint PRIMARY KEY, poses pose[])" -c "INSERT INTO one SELECT g, $CLIP FROM generate_series(1, $CLIPS) g" \
   -c "SELECT motion_tree_build('bench', 'SELECT poses FROM one')" >/dev/null
on -c "CREATE INDEX one_motion ON one USING vocabtree (poses) WITH (tree = 'bench')" \
   -c "CREATE TABLE bq AS SELECT row_number() OVER () AS qid, poses FROM one WHERE id % ($CLIPS / $QUERIES + 1) = 1"
for p in 1 10 100; do
  on -c "CREATE TABLE p$p (id bigint PRIMARY KEY, poses pose[]) PARTITION BY HASH (id)" \
     -c "DO \$\$ BEGIN FOR i IN 0..$((p - 1)) LOOP EXECUTE format('CREATE TABLE p${p}_%s PARTITION OF p$p FOR VALUES WITH (MODULUS $p, REMAINDER %s)', i, i); END LOOP; END \$\$" \
     -c "INSERT INTO p$p SELECT * FROM one" -c "CREATE INDEX p${p}_motion ON p$p USING vocabtree (poses) WITH (tree = 'bench')"
done
on -c "VACUUM ANALYZE"
# The same ranking everywhere (a check, not a timing), ties by id.
for p in 1 10 100; do
  same=$(on -c "SELECT bool_and((SELECT array_agg(clip_id || ':' || score ORDER BY score, clip_id) FROM motion_similar(poses, 'one_motion', k => 10))
                              = (SELECT array_agg(clip_id || ':' || score ORDER BY score, clip_id) FROM motion_similar(poses, 'p$p', k => 10))) FROM bq WHERE qid <= 5")
  [ "$same" = t ] || { echo "p$p ranks differently from one_motion" >&2; exit 1; }
done
sql_of() { # sql_of SRC WAY: one search of query qp
  case $2 in
    similar) echo "SELECT count(*) INTO n FROM motion_similar(qp, '$1', k => 10)" ;;
    order) echo "SELECT count(*) INTO n FROM (SELECT id FROM $1 ORDER BY poses <=> qp LIMIT 10) x" ;;
  esac
}
lat() { # lat SRC WAY: "p50 | p95"
  on <<SQL
CREATE TEMP TABLE t (ms float8);
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint;
BEGIN
  qp := (SELECT poses FROM bq WHERE qid = 1);
  $(sql_of "$1" "$2");
  FOR i IN 1..$QUERIES LOOP
    SELECT poses INTO qp FROM bq WHERE qid = 1 + i % (SELECT count(*) FROM bq);
    t0 := clock_timestamp();
    $(sql_of "$1" "$2");
    INSERT INTO t VALUES (extract(epoch FROM clock_timestamp() - t0) * 1000);
  END LOOP;
END \$\$;
SELECT round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 2) || ' | ' || round(percentile_cont(0.95) WITHIN GROUP (ORDER BY ms)::numeric, 2) FROM t;
SQL
}
first() { # first SRC WAY: ms of one search in a new session
  on <<SQL
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint;
BEGIN
  qp := (SELECT poses FROM bq WHERE qid = 2);
  t0 := clock_timestamp();
  $(sql_of "$1" "$2");
  RAISE NOTICE '%', round((extract(epoch FROM clock_timestamp() - t0) * 1000)::numeric, 2);
END \$\$;
SQL
}
{
  echo "# Partitions: k = 10 over one table and its hash partitions"
  echo
  echo "Command: \`bash bench/partitions.sh $CLIPS\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r) (load average at start: $(cut -d' ' -f1-3 /proc/loadavg))."
  echo "PostgreSQL $(on -c 'SHOW server_version'), one cluster from a snapshot of the installation, default settings of"
  echo "scripts/pg-cluster.sh. $CLIPS synthetic clips of 6-16 poses (drawn from 400 values), one vocabulary ('bench') for every"
  echo "index. Every configuration's top 10 equals the single table's (ids and scores) for 5 queries, checked before timing."
  echo "Latency: $QUERIES queries, one session, warm (p50 | p95 ms); 'first': one search in a new session."
  echo
  echo "| library | motion_similar p50 | p95 | first | ORDER BY <=> LIMIT 10 p50 | p95 | first |"
  echo "|---|---:|---:|---:|---:|---:|---:|"
} >"$OUT.tmp"
for src in one p1 p10 p100; do
  label=$src; [ "$src" = one ] && label="one table"
  case "$src" in p*) label="${src#p} partition(s)" ;; esac
  a=$(lat "$src" similar); fa=$(first "$src" similar 2>&1 | sed -n 's/.*NOTICE: *//p')
  b=$(lat "$src" order); fb=$(first "$src" order 2>&1 | sed -n 's/.*NOTICE: *//p')
  echo "| $label | $a | $fa | $b | $fb |" | tee -a "$OUT.tmp"
done
mv "$OUT.tmp" "$OUT"
cat "$OUT"
