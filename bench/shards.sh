#!/usr/bin/env bash
# Shards benchmark (issue 16): one library of FRAMES synthetic frames
# (120-frame clips, poses drawn from 20,000 values, as bench/topk.sh) on a
# coordinator, searched
#   * as one local table (the baseline),
#   * as a partitioned table of 1, 2 and 4 postgres_fdw shards
#     (one loopback cluster per shard, on this machine),
# with k = 20: latency (p50, p95, one session, warm), the statistics
# exchange alone (motion_index_statistics on the parent) and a search with
# the statistics given (cached by the caller, one exchange fewer), and
# throughput (pgbench, 1 and 4 clients). Writes bench/results/shards.md
# (or $2).
#   bash bench/shards.sh [FRAMES=1000000] [OUT]
# Clusters bench-shard-coordinator and bench-shard-1..4 on ports
# ${PGMOTION_SHARDS_BENCH_PORT:-54380} .. +4; the extension must be
# installed. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
FRAMES=${1:-1000000}
OUT=${2:-bench/results/shards.md}
PORT=${PGMOTION_SHARDS_BENCH_PORT:-54380}
QUERIES=${PGMOTION_SHARDS_QUERIES:-40}
SECS=${PGMOTION_SHARDS_PGBENCH_S:-10}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
CLIPS=$((FRAMES / 120))
names=(bench-shard-coordinator bench-shard-1 bench-shard-2 bench-shard-3 bench-shard-4)
stop_all() { for n in "${names[@]}"; do bash scripts/pg-cluster.sh stop "$n" >/dev/null 2>&1 || true; done; }
trap stop_all EXIT
for i in 0 1 2 3 4; do bash scripts/pg-cluster.sh start "${names[$i]}" $((PORT + i)) >/dev/null; done
on() { local i=$1; shift; PGHOST="$RUN/${names[$i]}/sock" PGPORT=$((PORT + i)) PGUSER=postgres psql -X -q -A -t -v ON_ERROR_STOP=1 -d shard_bench "$@"; }
for i in 0 1 2 3 4; do
  PGHOST="$RUN/${names[$i]}/sock" PGPORT=$((PORT + i)) PGUSER=postgres dropdb --if-exists shard_bench >/dev/null 2>&1
  PGHOST="$RUN/${names[$i]}/sock" PGPORT=$((PORT + i)) PGUSER=postgres createdb shard_bench
  on "$i" -c "CREATE EXTENSION pgmotion"
done
# The clip of id g, as every cluster generates it.
CLIP="ARRAY(SELECT (abs(hashint8(g % 5000 * 7 + f / 3)) % 20000)::bigint::bit(39)::pose FROM generate_series(1, 120) f)"
t0=$SECONDS
on 0 -c "CREATE TABLE one (id bigint PRIMARY KEY, poses pose[])" -c "INSERT INTO one SELECT g, $CLIP FROM generate_series(1, $CLIPS) g" \
  -c "SELECT motion_tree_build('bench', 'SELECT poses FROM one TABLESAMPLE SYSTEM (20)')" >/dev/null \
  -c "CREATE INDEX one_motion ON one USING vocabtree (poses) WITH (tree = 'bench')" -c "VACUUM ANALYZE one" \
  -c "CREATE EXTENSION postgres_fdw" -c "CREATE EXTENSION dblink" \
  -c "CREATE TABLE bq AS SELECT row_number() OVER () AS qid, poses FROM one WHERE id % ($CLIPS / $QUERIES + 1) = 1"
on 0 -c "SELECT encode(motion_tree_export('bench'), 'hex')" >"$RUN/bench-shards.hex"
for i in 1 2 3 4; do
  { printf "SELECT motion_tree_import('bench', decode('"; cat "$RUN/bench-shards.hex"; printf "', 'hex'));\n"; } | on "$i" >/dev/null
done
for s in 1 2 4; do
  on 0 -c "CREATE TABLE lib$s (id bigint, poses pose[]) PARTITION BY HASH (id)"
  for i in $(seq 1 $s); do
    on "$i" -c "CREATE TABLE c$s (id bigint PRIMARY KEY, poses pose[])" \
      -c "INSERT INTO c$s SELECT g, $CLIP FROM generate_series(1, $CLIPS) g WHERE g % $s = $((i - 1))" \
      -c "CREATE INDEX c${s}_motion ON c$s USING vocabtree (poses) WITH (tree = 'bench')" -c "VACUUM ANALYZE c$s"
    on 0 -c "CREATE SERVER IF NOT EXISTS shard_$i FOREIGN DATA WRAPPER postgres_fdw OPTIONS (host '127.0.0.1', port '$((PORT + i))', dbname 'shard_bench')" \
      -c "DO \$\$ BEGIN CREATE USER MAPPING FOR CURRENT_USER SERVER shard_$i OPTIONS (user 'postgres'); EXCEPTION WHEN duplicate_object THEN NULL; END \$\$" \
      -c "CREATE FOREIGN TABLE lib${s}_$i PARTITION OF lib$s FOR VALUES WITH (MODULUS $s, REMAINDER $((i - 1))) SERVER shard_$i OPTIONS (table_name 'c$s')"
  done
done
setup_s=$((SECONDS - t0))
# The same ranking everywhere (a check, not a timing): ids and scores.
for s in 1 2 4; do
  same=$(on 0 -c "SELECT bool_and((SELECT array_agg(clip_id || ':' || score) FROM motion_similar(poses, 'one_motion', k => 20))
                               = (SELECT array_agg(clip_id || ':' || score) FROM motion_similar(poses, 'lib$s', k => 20))) FROM bq WHERE qid <= 5")
  [ "$same" = t ] || { echo "lib$s ranks differently from one_motion" >&2; exit 1; }
done
stats_bytes=$(on 0 -c "SELECT length(motion_index_statistics('lib4'))")
# Latency: p50 and p95 of each way, one session, after a first search.
lat() { # lat SRC [stats]: "p50 | p95"
  local src=$1 how=${2:-} args=""
  [ "$how" = stats ] && args=", statistics => s"
  on 0 <<SQL
CREATE TEMP TABLE t (ms float8);
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint; s bytea;
BEGIN
  s := motion_index_statistics('$src');
  PERFORM count(*) FROM motion_similar((SELECT poses FROM bq WHERE qid = 1), '$src', k => 20);
  FOR i IN 1..$QUERIES LOOP
    SELECT poses INTO qp FROM bq WHERE qid = 1 + i % (SELECT count(*) FROM bq);
    t0 := clock_timestamp();
    IF '$how' = 'exchange' THEN
      s := motion_index_statistics('$src');
    ELSE
      SELECT count(*) INTO n FROM motion_similar(qp, '$src', k => 20$args);
    END IF;
    INSERT INTO t VALUES (extract(epoch FROM clock_timestamp() - t0) * 1000);
  END LOOP;
END \$\$;
SELECT round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 2) || ' | ' || round(percentile_cont(0.95) WITHIN GROUP (ORDER BY ms)::numeric, 2) FROM t;
SQL
}
tps() { # tps SRC CLIENTS
  local f="$RUN/bench-shards-$1.sql"
  printf '\\set q random(1, %s)\nSELECT count(*) FROM motion_similar((SELECT poses FROM bq WHERE qid = :q), %s, k => 20);\n' \
    "$(on 0 -c 'SELECT count(*) FROM bq')" "'$1'" >"$f"
  PGHOST="$RUN/${names[0]}/sock" PGPORT=$PORT PGUSER=postgres pgbench -n -c "$2" -j "$2" -T "$SECS" -f "$f" shard_bench 2>/dev/null |
    sed -n 's/^tps = \([0-9.]*\) .*/\1/p' | awk '{printf "%.0f", $1}'
}
{
  echo "# Shards: k = 20 over postgres_fdw shards on loopback"
  echo
  echo "Command: \`bash bench/shards.sh $FRAMES\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r) (load average at start: $(cut -d' ' -f1-3 /proc/loadavg))."
  echo "PostgreSQL $(on 0 -c 'SHOW server_version'); five clusters on this machine (a coordinator, four shards), default settings of"
  echo "scripts/pg-cluster.sh. $FRAMES frames = $CLIPS synthetic clips of 120 frames (poses drawn from 20,000 values, 5,000 clip"
  echo "patterns), hashed over the shards by id; one vocabulary ('bench', built from a 20 % sample) imported on every shard."
  echo "Setup took ${setup_s} s. Every configuration's top 20 equals the single index's (ids and scores) for 5 queries,"
  echo "checked before timing. Latency: $QUERIES queries, one session, warm; throughput: pgbench ${SECS} s, -c = -j clients."
  echo "Statistics exchanged: $stats_bytes bytes per shard (N and N_i of $(on 0 -c "SELECT nodes FROM motion_statistics_info(motion_index_statistics('one_motion'))") nodes)."
  echo
  echo "| library | search p50 ms | p95 ms | statistics exchange p50 ms | p95 ms | search, statistics given p50 ms | p95 ms | tps 1 client | tps 4 clients |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
} >"$OUT.tmp"
for src in one_motion lib1 lib2 lib4; do
  a=$(lat "$src"); b=$(lat "$src" exchange); c=$(lat "$src" stats)
  t1=$(tps "$src" 1); t4=$(tps "$src" 4)
  label=$src; [ "$src" = one_motion ] && label="one local table"
  case "$src" in lib*) label="${src#lib} shard(s)" ;; esac
  echo "| $label | $a | $b | $c | $t1 | $t4 |" | tee -a "$OUT.tmp"
done
mv "$OUT.tmp" "$OUT"
cat "$OUT"
