#!/usr/bin/env bash
# Searches spread over a streaming standby (issue 16, item 5): throughput
# of motion_similar(q, k => 20) on FRAMES synthetic frames (as
# bench/topk.sh) with pgbench, on the primary alone and on the primary and
# a standby at once (the clients split between them), and latency on each;
# then the standby's replay lag while the primary takes inserts and the
# standby searches. Writes bench/results/replicas.md (or $2).
#   bash bench/replicas.sh [FRAMES=1000000] [OUT]
# Clusters bench-repl-primary / bench-repl-standby on ports
# ${PGMOTION_REPLICAS_BENCH_PORT:-54386} and +1 (loopback, this machine);
# the extension must be installed. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
FRAMES=${1:-1000000}
OUT=${2:-bench/results/replicas.md}
PORT=${PGMOTION_REPLICAS_BENCH_PORT:-54386}
SPORT=$((PORT + 1))
SECS=${PGMOTION_REPLICAS_PGBENCH_S:-10}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
CLIPS=$((FRAMES / 120))
P=bench-repl-primary S=bench-repl-standby
as_pg() { if [ "$(id -u)" -eq 0 ]; then sudo -u postgres -- "$@"; else "$@"; fi; }
PGBIN=$(/usr/bin/pg_config --bindir 2>/dev/null || echo /usr/lib/postgresql/15/bin)
trap 'bash scripts/pg-cluster.sh stop $S >/dev/null 2>&1; bash scripts/pg-cluster.sh stop $P >/dev/null 2>&1' EXIT
bash scripts/pg-cluster.sh destroy $S >/dev/null 2>&1 || true
bash scripts/pg-cluster.sh destroy $P >/dev/null 2>&1 || true
bash scripts/pg-cluster.sh start $P "$PORT" >/dev/null
onp() { PGHOST="$RUN/$P/sock" PGPORT=$PORT PGUSER=postgres psql -X -q -A -t -v ON_ERROR_STOP=1 -d repl_bench "$@"; }
ons() { PGHOST="$RUN/$S/sock" PGPORT=$SPORT PGUSER=postgres psql -X -q -A -t -v ON_ERROR_STOP=1 -d repl_bench "$@"; }
PGHOST="$RUN/$P/sock" PGPORT=$PORT PGUSER=postgres createdb repl_bench
onp -c "CREATE EXTENSION pgmotion" -c "CREATE TABLE bt (id bigint PRIMARY KEY, poses pose[])" \
  -c "INSERT INTO bt SELECT g, ARRAY(SELECT (abs(hashint8(g % 5000 * 7 + f / 3)) % 20000)::bigint::bit(39)::pose FROM generate_series(1, 120) f) FROM generate_series(1, $CLIPS) g" \
  -c "CREATE INDEX bt_motion ON bt USING vocabtree (poses)" -c "VACUUM ANALYZE bt" \
  -c "CREATE TABLE bq AS SELECT row_number() OVER () AS qid, poses FROM bt WHERE id % ($CLIPS / 40 + 1) = 1"
mkdir -p "$RUN/$S/sock" "$RUN/$S/data"; [ "$(id -u)" -eq 0 ] && chown -R postgres:postgres "$RUN/$S"; chmod 700 "$RUN/$S/data"
as_pg "$PGBIN/pg_basebackup" -h 127.0.0.1 -p "$PORT" -U postgres -R -X stream -c fast -D "$RUN/$S/data" >/dev/null
sed -i "s#^unix_socket_directories.*#unix_socket_directories = '$RUN/$S/sock'#" "$RUN/$S/data/postgresql.conf"
echo "hot_standby_feedback = on" >>"$RUN/$S/data/postgresql.conf"
bash scripts/pg-cluster.sh start $S "$SPORT" >/dev/null
for _ in $(seq 60); do [ "$(ons -c 'SELECT count(*) FROM bq' 2>/dev/null)" != "" ] && break; sleep 1; done
NQ=$(onp -c "SELECT count(*) FROM bq")
f="$RUN/bench-replicas.sql"
printf '\\set q random(1, %s)\nSELECT count(*) FROM motion_similar((SELECT poses FROM bq WHERE qid = :q), %s, k => 20);\n' "$NQ" "'bt_motion'" >"$f"
# pgb HOST PORT CLIENTS: tps of a pgbench run.
pgb() { PGHOST=$1 PGPORT=$2 PGUSER=postgres pgbench -n -c "$3" -j "$3" -T "$SECS" -f "$f" repl_bench 2>/dev/null | sed -n 's/^tps = \([0-9.]*\) .*/\1/p' | awk '{printf "%.0f", $1}'; }
# p50 ms of N searches in one session (a function made on the primary,
# so that the standby, read-only, has it too).
onp <<'SQL'
CREATE FUNCTION bench_p50(n int) RETURNS numeric LANGUAGE plpgsql AS $$
DECLARE t0 timestamptz; c bigint; qp pose[]; ms float8[] := '{}'; nq bigint := (SELECT count(*) FROM bq);
BEGIN
  PERFORM count(*) FROM motion_similar((SELECT poses FROM bq WHERE qid = 1), 'bt_motion', k => 20);
  FOR i IN 1..n LOOP
    SELECT poses INTO qp FROM bq WHERE qid = 1 + i % nq;
    t0 := clock_timestamp(); SELECT count(*) INTO c FROM motion_similar(qp, 'bt_motion', k => 20);
    ms := ms || extract(epoch FROM clock_timestamp() - t0) * 1000;
  END LOOP;
  RETURN round((SELECT percentile_cont(0.5) WITHIN GROUP (ORDER BY m) FROM unnest(ms) m)::numeric, 2);
END $$;
SQL
sleep 1
lat() { "$1" -c "SELECT bench_p50(40)"; }
# The same answers on both (a check, not a timing).
a=$(onp -c "SELECT string_agg(clip_id || ':' || score, ' ') FROM motion_similar((SELECT poses FROM bq WHERE qid = 2), 'bt_motion', k => 20)")
b=$(ons -c "SELECT string_agg(clip_id || ':' || score, ' ') FROM motion_similar((SELECT poses FROM bq WHERE qid = 2), 'bt_motion', k => 20)")
[ "$a" = "$b" ] || { echo "the standby ranks differently" >&2; exit 1; }
lp=$(lat onp); ls=$(lat ons)
row() { # row LABEL PRIMARY_CLIENTS STANDBY_CLIENTS
  local tp=0 ts=0 pid=""
  [ "$3" -gt 0 ] && { pgb "$RUN/$S/sock" "$SPORT" "$3" >"$RUN/bench-replicas.ts" & pid=$!; }
  [ "$2" -gt 0 ] && tp=$(pgb "$RUN/$P/sock" "$PORT" "$2")
  [ -n "$pid" ] && { wait "$pid"; ts=$(cat "$RUN/bench-replicas.ts"); }
  echo "| $1 | $2 | $3 | $tp | $ts | $((tp + ts)) |"
}
{
  echo "# Searches over a primary and a streaming standby"
  echo
  echo "Command: \`bash bench/replicas.sh $FRAMES\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r) (load average at start: $(cut -d' ' -f1-3 /proc/loadavg))."
  echo "PostgreSQL $(onp -c 'SHOW server_version'): a primary and a standby (pg_basebackup -R, streaming over 127.0.0.1,"
  echo "hot_standby_feedback = on) on this one machine. $FRAMES frames = $CLIPS synthetic clips of 120 frames; motion_similar(q, k => 20)"
  echo "with $NQ queries; pgbench ${SECS} s per run, -c = -j. The standby's top 20 equals the primary's (checked)."
  echo
  echo "Latency p50 (one session, 40 searches, warm): primary $lp ms, standby $ls ms."
  echo
  echo "| run | clients on the primary | clients on the standby | tps primary | tps standby | tps total |"
  echo "|---|---:|---:|---:|---:|---:|"
  row "primary alone" 2 0
  row "primary alone" 4 0
  row "split" 1 1
  row "split" 2 2
  row "standby alone" 0 2
} >"$OUT.tmp"
# Replay lag while the primary inserts (clips of 120 frames, one per
# transaction) and the standby searches.
( for i in $(seq 1 200); do onp -c "INSERT INTO bt SELECT $CLIPS + $i, poses FROM bt WHERE id = $i" >/dev/null; done ) &
ins=$!
lagmax=0
while kill -0 $ins 2>/dev/null; do
  l=$(ons -c "SELECT coalesce(round(extract(epoch FROM now() - pg_last_xact_replay_timestamp()) * 1000), 0)" 2>/dev/null || echo 0)
  [ "${l%.*}" -gt "$lagmax" ] 2>/dev/null && lagmax=${l%.*}
  ons -c "SELECT count(*) FROM motion_similar((SELECT poses FROM bq WHERE qid = 3), 'bt_motion', k => 20)" >/dev/null
done
wait $ins
sleep 1
seen=$(ons -c "SELECT count(*) FROM bt WHERE id > $CLIPS")
{
  echo
  echo "Replay while the primary inserts 200 clips (one transaction each) and the standby searches in a loop: the largest"
  echo "\`now() - pg_last_xact_replay_timestamp()\` seen on the standby was $lagmax ms (an upper bound: it also counts the"
  echo "time since the last commit); a second after the last insert the standby had $seen of the 200."
} >>"$OUT.tmp"
mv "$OUT.tmp" "$OUT"
cat "$OUT"
