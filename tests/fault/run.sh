#!/usr/bin/env bash
# Fault suite (issue 12): what a hostile operator or a failing machine does
# to a vocabtree index.
#
#   1. unlogged tables: an unlogged table with a vocabtree index survives a
#      crash (immediate stop): its init fork's metapage is WAL-logged, so
#      after recovery INSERT, search and motion_index_check work;
#   2. cancellation of every long operation of the access method, each
#      waited for at most 60 s (without interrupt checks they run for
#      minutes): CREATE INDEX under statement_timeout, pg_cancel_backend
#      and pg_terminate_backend during its clustering (the session, resp.
#      the server, carries on), VACUUM building the first tree of an index
#      created empty, and a search building a provisional tree. (Parsing
#      motion files is "harden"'s, as is the out-of-memory case.)
#   3. kill -9 cycles (--cycles N, default 5; bench/fault.sh runs 100):
#      kill -9 of the postmaster and its children while 2 sessions insert
#      (one in 7 rolled back), one deletes, one runs VACUUM and one
#      searches; after each restart: every acknowledged row is there, no
#      rolled-back or deleted one, motion_index_check is clean, and after a
#      VACUUM motion_similar equals the motion_score oracle for 4 queries.
#
# Own cluster "fault" on port PGMOTION_FAULT_PORT (54345). Data: random
# walks of poses generated in SQL (tests/stress-lib.sh). Exits non-zero on
# any failure; one PASS/FAIL line per check. --report FILE appends the
# figures (cycles, rows, losses) as Markdown.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_FAULT_PORT:-54345}
NAME=fault
DB=fault
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"
CYCLES=5
REPORT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --cycles) CYCLES=$2; shift 2 ;;
    --report) REPORT=$2; shift 2 ;;
    *) echo "usage: $0 [--cycles N] [--report FILE]" >&2; exit 2 ;;
  esac
done
export PGMOTION_STRESS_SOURCE=sql PGMOTION_STRESS_CLIPS=${PGMOTION_STRESS_CLIPS:-60}
source "$ROOT/tests/stress-lib.sh"
BG_PIDS=()
cleanup() {
  touch "$WORK/stop" 2>/dev/null
  for p in "${BG_PIDS[@]}"; do kill "$p" 2>/dev/null; done
  wait 2>/dev/null
  cluster stop "$NAME" >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 130' INT TERM

say "setup: cluster $NAME on port $PORT"
cluster destroy "$NAME" >/dev/null 2>&1
rm -rf "$WORK"; mkdir -p "$WORK"; chmod 777 "$WORK"
cluster start "$NAME" "$PORT" >/dev/null || { bad "start the cluster"; finish; }
eval "$(cluster env "$NAME" "$PORT")"
DATA="$RUN/$NAME/data"
createdb "$DB" && q "CREATE EXTENSION pgmotion" || { bad "create the database and the extension"; finish; }

postmaster_pid() { head -1 "$DATA/postmaster.pid"; }
# kill -9 of the postmaster and its children; waits until every one is gone.
crash() {
  local pm children t
  # stopped first so that it forks no new child (as tests/crash does)
  pm=$(postmaster_pid); kill -STOP "$pm" || return 1; children=$(pgrep -P "$pm" | tr '\n' ' ')
  kill -9 "$pm" || return 1
  for c in $children; do kill -9 "$c" 2>/dev/null; done
  for t in $(seq 1 300); do
    # (until reaped, a killed postmaster is a zombie pg_ctl takes for a server)
    local left=""; for p in $pm $children; do [ -e "/proc/$p" ] && left+=" $p"; done
    [ -z "$left" ] && return 0; sleep 0.1
  done
  echo "server processes still alive after kill -9: $left" >&2; return 1
}
restart() { cluster start "$NAME" "$PORT" >/dev/null; }
# wait_pid PID SECONDS: waits for a background job at most SECONDS.
wait_pid() {
  local t; for t in $(seq 1 $(($2 * 10))); do kill -0 "$1" 2>/dev/null || { wait "$1" 2>/dev/null; return 0; }; sleep 0.1; done
  return 1
}

# ---------------------------------------------------------------------------
say "1. an unlogged table with a vocabtree index, through a crash"
q "CREATE UNLOGGED TABLE u_empty (id int PRIMARY KEY, poses pose[])" \
  "CREATE INDEX u_empty_motion ON u_empty USING vocabtree (poses)" \
  "CREATE UNLOGGED TABLE u_full (id int PRIMARY KEY, poses pose[])" \
  "INSERT INTO u_full SELECT g, ARRAY[(g % 7)::bigint::pose, (g % 5)::bigint::pose, g::bigint::pose] FROM generate_series(1, 50) g" \
  "CREATE INDEX u_full_motion ON u_full USING vocabtree (poses)" >/dev/null \
  && ok "unlogged tables and indexes created" || bad "create the unlogged tables"
as_pg "$PGBIN/pg_ctl" -D "$DATA" -m immediate stop >/dev/null && ok "immediate stop (a crash: no shutdown checkpoint)" || bad "immediate stop"
restart && ok "restart after the crash" || { bad "restart"; finish; }
for t in u_empty u_full; do
  out=$(q "INSERT INTO $t VALUES (1000, ARRAY[3::bigint::pose, 4::bigint::pose])" 2>&1) \
    && ok "$t: INSERT after the crash" || bad "$t: INSERT after the crash: $out"
  out=$(q "SELECT clip_id || ':' || score FROM motion_similar(ARRAY[3::bigint::pose, 4::bigint::pose], '${t}_motion')" 2>&1)
  check "$t: search after the crash finds the one row (reset by recovery) at score 0" "$out" "1000:0"
  out=$(q "SELECT motion_index_check('${t}_motion')" 2>&1)
  [[ "$out" == "ok: 1 clips"* ]] && ok "$t: motion_index_check after the crash ($out)" || bad "$t: motion_index_check after the crash: $out"
done
q "DROP TABLE u_empty, u_full" >/dev/null

# ---------------------------------------------------------------------------
say "2. cancellation of long operations"
# 3,000 distinct poses in one clip, all build samples: a clustering of
# 3,000 points that runs for minutes without interrupt checks.
q "CREATE TABLE big (id int PRIMARY KEY, poses pose[])" \
  "INSERT INTO big SELECT 1, array_agg(((g * 2654435761) % 549755813888)::bigint::pose ORDER BY g) FROM generate_series(1, 3000) g" >/dev/null \
  || bad "create the table to cluster"
BUILD="SET maintenance_work_mem = '1GB'; CREATE INDEX big_motion ON big USING vocabtree (poses) WITH (max_points = 3000, sample_stride = 1)"
# The same points pending in an index created empty: VACUUM builds its
# first tree from them, and until then a search builds one in memory.
q "CREATE TABLE big2 (id int PRIMARY KEY, poses pose[])" \
  "CREATE INDEX big2_motion ON big2 USING vocabtree (poses) WITH (max_points = 3000, sample_stride = 1, autobuild_pages = 0)" \
  "INSERT INTO big2 SELECT * FROM big" >/dev/null || bad "create the index created empty"
# (a) statement_timeout stops each; the session goes on
for op in "$BUILD" "VACUUM big2" "SELECT count(*) FROM motion_similar(1::bigint, 'big2_motion')"; do
  psql -X -d "$DB" >"$WORK/op.out" 2>&1 <<SQL &
SET maintenance_work_mem = '1GB';
SET statement_timeout = '1s';
$op;
SELECT 'session continues';
SQL
  job=$!
  if wait_pid $job 60; then
    out=$(cat "$WORK/op.out")
    [[ "$out" == *"canceling statement due to statement timeout"* && "$out" == *"session continues"* ]] \
      && ok "statement_timeout stops '${op#*; }' while it clusters; the session continues" || bad "'$op' under statement_timeout: $(head -c 400 "$WORK/op.out")"
  else bad "'$op' still running after 60 s under a 1 s statement_timeout"; kill $job 2>/dev/null; fi
done
# (b) pg_cancel_backend and (c) pg_terminate_backend, once it is clustering
for how in cancel terminate; do
  psql -X -d "$DB" >"$WORK/$how.out" 2>&1 <<SQL &
SELECT pg_backend_pid() AS pid \gset
\o $WORK/$how.pid
\qecho :pid
\o
$BUILD;
SELECT 'session continues';
SQL
  job=$!
  pid=""; for t in $(seq 1 600); do
    [ -s "$WORK/$how.pid" ] && pid=$(tr -dc 0-9 <"$WORK/$how.pid")
    [ -n "$pid" ] && [ "$(q "SELECT phase FROM pg_stat_progress_create_index WHERE pid = $pid")" = "building index: clustering" ] && break
    sleep 0.1
  done
  q "SELECT pg_${how}_backend($pid)" >/dev/null
  if wait_pid $job 60; then
    out=$(cat "$WORK/$how.out")
    if [ $how = cancel ]; then
      [[ "$out" == *"canceling statement due to user request"* && "$out" == *"session continues"* ]] \
        && ok "pg_cancel_backend stops CREATE INDEX during clustering; the session continues" || bad "pg_cancel_backend: $(head -c 400 "$WORK/$how.out")"
    else
      [[ "$out" == *"terminating connection due to administrator command"* ]] \
        && ok "pg_terminate_backend ends the backend during clustering" || bad "pg_terminate_backend: $(head -c 400 "$WORK/$how.out")"
    fi
  else bad "pg_${how}_backend: CREATE INDEX still running after 60 s"; kill $job 2>/dev/null; fi
done
check "the server is up and no index was left behind" "$(q "SELECT count(*) FROM pg_class WHERE relname = 'big_motion'")" "0"
q "DROP TABLE big, big2" >/dev/null
check_server_log "no crash in the server log after the cancellations" 0

# ---------------------------------------------------------------------------
say "3. $CYCLES kill -9 cycles under writers, deletes, VACUUM and searches"
load_source "$DB" >/dev/null || { bad "load the source clips"; finish; }
create_clips "$DB" || { bad "create the clips table"; finish; }
q "SELECT setseed(0.3)" "INSERT INTO clips (id, name, poses) SELECT g, 'initial', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 40) g" \
  "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" \
  "CREATE TABLE queries AS SELECT g AS qid, stress_variant(1 + ((g * 7) % $NSRC)::int) AS poses FROM generate_series(1, 4) g" >/dev/null \
  || { bad "initial clips and index"; finish; }
writer() { # W CYCLE
  local i=0 id
  while [ ! -e "$WORK/stop" ]; do
    i=$((i+1)); id=$(($2*100000 + $1*10000 + i))
    if [ $((i % 7)) -eq 0 ]; then
      psql -X -q -d "$DB" -c "BEGIN" -c "INSERT INTO clips (id, name, poses) VALUES ($id, 'rolled back', stress_variant($((RANDOM % NSRC + 1))))" -c "ROLLBACK" \
        >/dev/null 2>&1 && echo "$id" >>"$WORK/rolled.$1"
    else
      psql -X -q -v ON_ERROR_STOP=1 -d "$DB" -c "INSERT INTO clips (id, name, poses) VALUES ($id, 'variant', stress_variant($((RANDOM % NSRC + 1))))" \
        >/dev/null 2>&1 && echo "$id" >>"$WORK/acked.$1"
    fi
  done
}
# deleter: logs the id it is about to delete (a delete whose commit the
# crash cut off may or may not have happened), then the id once the DELETE
# was acknowledged.
deleter() {
  local id
  while [ ! -e "$WORK/stop" ]; do
    id=$(psql -X -A -t -q -d "$DB" -c "SELECT id FROM clips ORDER BY random() LIMIT 1" 2>/dev/null)
    [ -n "$id" ] || { sleep 0.1; continue; }
    echo "$id" >>"$WORK/deleting"
    psql -X -q -v ON_ERROR_STOP=1 -d "$DB" -c "DELETE FROM clips WHERE id = $id" >/dev/null 2>&1 && echo "$id" >>"$WORK/deleted.d"
    sleep 0.1
  done
}
vacuumer() { while [ ! -e "$WORK/stop" ]; do psql -X -q -d "$DB" -c "VACUUM clips" >/dev/null 2>&1; sleep 0.3; done; }
searcher() { while [ ! -e "$WORK/stop" ]; do psql -X -q -d "$DB" -c "SELECT count(*) FROM queries, motion_similar(queries.poses, 'clips_motion')" >/dev/null 2>&1; done; }
lost=0; present=0; unclean=0; oracle_bad=0
for cycle in $(seq 1 "$CYCLES"); do
  rm -f "$WORK/stop"; BG_PIDS=()
  writer 1 "$cycle" & BG_PIDS+=($!); writer 2 "$cycle" & BG_PIDS+=($!)
  deleter & BG_PIDS+=($!); vacuumer & BG_PIDS+=($!); searcher & BG_PIDS+=($!)
  sleep $((2 + RANDOM % 3))
  crash || bad "cycle $cycle: kill -9"
  touch "$WORK/stop"; for p in "${BG_PIDS[@]}"; do wait "$p" 2>/dev/null; done; BG_PIDS=()
  restart || { bad "cycle $cycle: restart after kill -9"; break; }
  sort -u "$WORK"/deleted.* >"$WORK/deleted.all" 2>/dev/null || : >"$WORK/deleted.all"
  sort -u "$WORK"/deleting "$WORK/deleted.all" >"$WORK/maybe-deleted" 2>/dev/null || : >"$WORK/maybe-deleted"
  sort -u "$WORK"/acked.* 2>/dev/null | comm -23 - "$WORK/maybe-deleted" >"$WORK/acked.all"
  sort -u "$WORK"/rolled.* >"$WORK/rolled.all" 2>/dev/null || : >"$WORK/rolled.all"
  q "DROP TABLE IF EXISTS acked, rolled, deleted" "CREATE TABLE acked (id bigint)" "CREATE TABLE rolled (id bigint)" "CREATE TABLE deleted (id bigint)" >/dev/null
  psql -X -q -d "$DB" -c "\\copy acked FROM '$WORK/acked.all'" -c "\\copy rolled FROM '$WORK/rolled.all'" -c "\\copy deleted FROM '$WORK/deleted.all'" >/dev/null
  m=$(q "SELECT count(*) FROM (SELECT id FROM acked EXCEPT SELECT id FROM clips) x")
  p=$(q "SELECT count(*) FROM ((SELECT id FROM rolled UNION SELECT id FROM deleted) INTERSECT SELECT id FROM clips) x")
  # (the logs hold every cycle so far: these counts are cumulative)
  if [ "$m" != 0 ]; then
    # What the missing ids are, and whether a plain heap scan (no index, no
    # visibility map) finds them: kept in lost.ids, looked at again at the end.
    ids=$(q "SELECT string_agg(id::text, ',' ORDER BY id) FROM (SELECT id FROM acked EXCEPT SELECT id FROM clips) x")
    heap=$(q "SET enable_indexscan = off" "SET enable_indexonlyscan = off" "SET enable_bitmapscan = off" \
             "SELECT count(*) FROM clips WHERE id IN ($ids)")
    echo "$cycle $ids" >>"$WORK/lost.ids"
    bad "cycle $cycle: $m acknowledged rows lost (ids $ids; a heap scan finds $heap of them)"
  fi
  [ "$p" = 0 ] || bad "cycle $cycle: $p rolled-back or deleted rows present"
  lost=$m; present=$p
  c=$(q "SELECT motion_index_check('clips_motion')" 2>&1) || { unclean=$((unclean+1)); bad "cycle $cycle: motion_index_check: $c"; }
  q "VACUUM (INDEX_CLEANUP ON) clips" >/dev/null
  n=$(q "SELECT count(*) FROM clips")
  c2=$(q "SELECT motion_index_check('clips_motion')" 2>&1)
  [[ "$c2" == "ok: $n clips ($n live, 0 dead"* ]] || { unclean=$((unclean+1)); bad "cycle $cycle: after VACUUM, expected '$n clips ($n live, 0 dead': $c2"; }
  d=$(q "SELECT count(*) FROM queries, stress_oracle_diff('clips_motion', queries.poses)" 2>&1)
  [ "$d" = 0 ] || { oracle_bad=$((oracle_bad+1)); bad "cycle $cycle: motion_similar differs from the oracle: $d"; }
  echo "cycle $cycle: $(wc -l <"$WORK/acked.all") acknowledged rows, $n in the table, $m lost, $p rolled-back/deleted present"
done
if [ -s "$WORK/lost.ids" ]; then
  while read -r c ids; do
    echo "ids missing at cycle $c: now in the table: $(q "SELECT coalesce(string_agg(id::text, ','), 'none') FROM clips WHERE id IN ($ids)");" \
      "among the possibly deleted: $(tr ',' '\n' <<<"$ids" | grep -cxFf - "$WORK/maybe-deleted")"
  done <"$WORK/lost.ids"
fi
acked=$(wc -l <"$WORK/acked.all")
[ "$acked" -gt 20 ] && ok "writers were running ($acked rows acknowledged over $CYCLES cycles)" || bad "too few acknowledged rows ($acked)"
check "no acknowledged row lost over $CYCLES kill -9 cycles" "$lost" "0"
check "no rolled-back or deleted row present" "$present" "0"
check "motion_index_check clean after every cycle" "$unclean" "0"
check "motion_similar equals the oracle after every cycle" "$oracle_bad" "0"
check_server_log "no PANIC or unexpected crash in the server log" "$((CYCLES * 10))"
if [ -n "$REPORT" ]; then
  {
    echo "| kill -9 cycles | rows acknowledged | rows lost | rolled-back/deleted present | unclean checks | oracle mismatches |"
    echo "|---|---|---|---|---|---|"
    echo "| $CYCLES | $acked | $lost | $present | $unclean | $oracle_bad |"
  } >>"$REPORT"
fi
finish
