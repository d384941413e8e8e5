#!/usr/bin/env bash
# Crash safety of the vocabtree index (issue 5).
#
# A private cluster (scripts/pg-cluster.sh, name stress-crash, port
# PGMOTION_CRASH_PORT or 54340) with a clips table, the motion_extract_poses
# trigger and a vocabtree index. Two crash rounds, each during 4 concurrent
# insert sessions (one clip per transaction, one in 7 rolled back; an id is
# logged as committed only after COMMIT returned, as rolled back only after
# ROLLBACK returned):
#   round 1: kill -9 of the postmaster (and of its children), restart;
#   round 2: kill -9 of one inserting backend (the postmaster's own crash
#            restart), inserts carry on after recovery;
#   round 3: kill -9 of the postmaster while 2 sessions insert, one deletes
#            (logging acknowledged deletes) and one runs VACUUM in a loop;
#   round 4: kill -9 of the postmaster while VACUUM merges a large pending
#            list into new posting lists.
# After each round: motion_index_check passes; every acknowledged id is in
# the table and motion_similar(id) finds it at score 0, ranked first or tied
# at 0; no rolled-back or deleted id is in the table or in any result; after VACUUM the
# index check counts exactly the table's rows and motion_similar equals the
# motion_score oracle for many queries. Finally REINDEX, and the oracle,
# self-search and index check again. The server log shows no PANIC, no
# assertion and no crash other than the ones made here.
#
# Data: the bandai-namco-1 BVH clips under ../shared/data (or
# PGMOTION_STRESS_DATA) when present, else `pgmotion synth` clips when the
# CLI is built, else random walks of poses generated in SQL
# (PGMOTION_STRESS_SOURCE=bvh|synth|sql forces one).
# Exits non-zero on any failure; prints one PASS/FAIL line per check.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_CRASH_PORT:-54340}
NAME=stress-crash
DB=crash
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"
WORKERS=4
INSERT_SECONDS=${PGMOTION_CRASH_SECONDS:-6}

source "$ROOT/tests/stress-lib.sh"  # ok/bad/check, cluster, q, data loading, oracle checks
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
rm -rf "$WORK"; mkdir -p "$WORK"
cluster start "$NAME" "$PORT" || { bad "start the cluster"; finish; }
eval "$(cluster env "$NAME" "$PORT")"
createdb "$DB" && q "CREATE EXTENSION pgmotion" || { bad "create the database and the extension"; finish; }
# Every GenericXLog record carries a full-page image that crash recovery compares
# with the page its redo produced ("inconsistent page found" otherwise).
psql -X -q -d postgres -c "ALTER SYSTEM SET wal_consistency_checking = 'generic'" -c "SELECT pg_reload_conf()" >/dev/null
check "wal_consistency_checking = generic" "$(psql -X -A -t -d postgres -c "SHOW wal_consistency_checking")" "generic"
load_source "$DB" || { bad "load the source clips"; finish; }
create_clips "$DB" || { bad "create the clips table"; finish; }
# 60 clips before the index is built (so the tree is built from data), then
# fixed queries: variants of source clips (not in the table).
q "SELECT setseed(0.5)" "INSERT INTO clips (id, name, poses) SELECT g, 'initial', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 60) g" \
  && q "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" \
  && q "CREATE TABLE queries AS SELECT g AS qid, stress_variant(1 + ((g * 7) % $NSRC)::int) AS poses FROM generate_series(1, 8) g" \
  && q "CHECKPOINT" \
  || { bad "initial clips and index"; finish; }
ok "setup: $NSRC source clips, 60 initial clips, vocabtree index built"

# worker W: inserts until $WORK/stop exists; ids W*1000000 + i. One in 7 is
# rolled back; one in 5 goes through the trigger (BVH text) when the source
# has it. Logs ids after the server acknowledged COMMIT / ROLLBACK.
worker() {
  local w=$1 round=$2 i=0 id k
  while [ ! -e "$WORK/stop" ]; do
    i=$((i+1)); id=$((round*10000000 + w*1000000 + i)); k=$((RANDOM % NSRC + 1))
    if [ $((i % 7)) -eq 0 ]; then
      psql -X -q -d "$DB" -c "BEGIN" -c "INSERT INTO clips (id, name, poses) VALUES ($id, 'rolled back', stress_variant($k))" -c "ROLLBACK" \
        >/dev/null 2>>"$WORK/worker.err" && echo "$id" >>"$WORK/rolled.$w"
    elif [ $((i % 5)) -eq 0 ]; then
      psql -X -q -v ON_ERROR_STOP=1 -d "$DB" -c "INSERT INTO clips (id, name, bvh, poses) SELECT $id, name, bvh, CASE WHEN bvh IS NULL THEN poses END FROM src WHERE id = $k" \
        >/dev/null 2>>"$WORK/worker.err" && echo "$id" >>"$WORK/acked.$w"
    else
      psql -X -q -v ON_ERROR_STOP=1 -d "$DB" -c "INSERT INTO clips (id, name, poses) VALUES ($id, 'variant', stress_variant($k))" \
        >/dev/null 2>>"$WORK/worker.err" && echo "$id" >>"$WORK/acked.$w"
    fi
  done
}
start_workers() {
  rm -f "$WORK/stop"; BG_PIDS=()
  for w in $(seq 1 $WORKERS); do worker "$w" "$1" & BG_PIDS+=($!); done
}
# deleter: deletes random clips until $WORK/stop exists; logs an id after
# the server acknowledged its DELETE's commit.
deleter() {
  local id
  while [ ! -e "$WORK/stop" ]; do
    id=$(psql -X -A -t -q -v ON_ERROR_STOP=1 -d "$DB" -c "DELETE FROM clips WHERE id = (SELECT id FROM clips ORDER BY random() LIMIT 1) RETURNING id" 2>>"$WORK/worker.err") \
      && [ -n "$id" ] && echo "$id" >>"$WORK/deleted.d"
  done
}
vacuumer() {
  while [ ! -e "$WORK/stop" ]; do psql -X -q -d "$DB" -c "VACUUM clips" >/dev/null 2>>"$WORK/worker.err"; sleep 0.2; done
}
stop_workers() { touch "$WORK/stop"; for p in "${BG_PIDS[@]}"; do wait "$p" 2>/dev/null; done; BG_PIDS=(); }

# The checks after a crash (label $1).
after_crash_checks() {
  local label=$1 acked rolled n out
  local deleted
  sort -u "$WORK"/deleted.* >"$WORK/deleted.all" 2>/dev/null; deleted=$(wc -l <"$WORK/deleted.all")
  # committed inserts minus committed deletes must be there
  sort -u "$WORK"/acked.* 2>/dev/null | comm -23 - "$WORK/deleted.all" >"$WORK/acked.all"; sort -u "$WORK"/rolled.* >"$WORK/rolled.all" 2>/dev/null
  acked=$(wc -l <"$WORK/acked.all"); rolled=$(wc -l <"$WORK/rolled.all")
  echo "$label: $acked inserts acknowledged (and not deleted), $rolled rolled back, $deleted deletes acknowledged, $(q "SELECT count(*) FROM clips") rows in the table"
  [ "$acked" -gt 20 ] && ok "$label: inserts were running ($acked acknowledged)" || bad "$label: too few acknowledged inserts ($acked; see $WORK/worker.err)"
  out=$(q "SELECT motion_index_check('clips_motion')" 2>&1) && ok "$label: motion_index_check after recovery ($out)" || bad "$label: motion_index_check after recovery: $out"
  q "DROP TABLE IF EXISTS acked, rolled, deleted" "CREATE TABLE acked (id bigint)" "CREATE TABLE rolled (id bigint)" "CREATE TABLE deleted (id bigint)" >/dev/null
  psql -X -q -d "$DB" -c "\\copy acked FROM '$WORK/acked.all'" -c "\\copy rolled FROM '$WORK/rolled.all'" -c "\\copy deleted FROM '$WORK/deleted.all'" || bad "$label: load the id logs"
  out=$(q "SELECT string_agg(id::text, ' ' ORDER BY id) FROM (SELECT id FROM acked EXCEPT SELECT id FROM clips) x")
  check_empty "$label: every acknowledged id is in the table" "${out:+missing: $out}"
  out=$(q "SELECT string_agg(id::text, ' ' ORDER BY id) FROM (SELECT id FROM rolled INTERSECT SELECT id FROM clips) x")
  check_empty "$label: no rolled-back id is in the table" "${out:+present: $out}"
  if [ "$deleted" -gt 0 ]; then
    out=$(q "SELECT string_agg(id::text, ' ' ORDER BY id) FROM (SELECT id FROM deleted INTERSECT SELECT id FROM clips) x")
    check_empty "$label: no id whose delete was acknowledged is in the table ($deleted deletes)" "${out:+present: $out}"
    out=$(q "SELECT DISTINCT s.clip_id FROM queries, motion_similar(queries.poses, 'clips_motion') s WHERE s.clip_id IN (SELECT id FROM deleted)" 2>&1)
    check_empty "$label: no deleted clip in the results" "$out"
  fi
  # motion_similar(id) as users write it: the database's one vocabtree index (index argument NULL)
  out=$(q "SELECT * FROM stress_not_self_found(NULL, (SELECT array_agg(id ORDER BY id) FROM acked), true)" 2>&1)
  check_empty "$label: motion_similar(id) finds each of the $acked acknowledged clips at score 0, first or tied" "$out"
  out=$(q "SELECT DISTINCT s.clip_id FROM queries, motion_similar(queries.poses, 'clips_motion') s WHERE s.clip_id IN (SELECT id FROM rolled) OR s.clip_id NOT IN (SELECT id FROM clips)" 2>&1)
  check_empty "$label: results hold table rows only (no rolled-back or lost clip)" "$out"
  n=$(q "SELECT count(*) FROM clips")
  out=$(q "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 1), 'clips_motion')" 2>&1)
  check "$label: a query returns every row of the table" "$out" "$n"
}
# VACUUM, then the index counts exactly the rows and equals the oracle.
vacuum_oracle_checks() {
  local label=$1 n out all="" qid
  # INDEX_CLEANUP ON: with only a few dead rows VACUUM may otherwise skip
  # the index pass (PostgreSQL's bypass), leaving their entries for later
  q "VACUUM (INDEX_CLEANUP ON) clips" || bad "$label: VACUUM"
  n=$(q "SELECT count(*) FROM clips")
  out=$(q "SELECT motion_index_check('clips_motion')" 2>&1)
  if [[ "$out" == *" $n clips ($n live, 0 dead"* ]]; then ok "$label: after VACUUM motion_index_check counts the table's $n rows ($out)"
  else bad "$label: after VACUUM motion_index_check, expected '$n clips ($n live, 0 dead': $out"; fi
  for qid in $(seq 1 8); do
    out=$(q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM queries WHERE qid = $qid))" 2>&1)
    [ -n "$out" ] && all+="query $qid:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
  done
  for id in $(q "SELECT id FROM clips ORDER BY hashint8(id) LIMIT 8"); do
    out=$(q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM clips WHERE id = $id))" 2>&1)
    [ -n "$out" ] && all+="clip $id:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
  done
  check_empty "$label: motion_similar equals the motion_score oracle for 16 queries (full rankings)" "$all"
}

# Round 1: kill -9 of the postmaster during concurrent inserts.
say "round 1: kill -9 of the postmaster during $WORKERS concurrent insert sessions"
start_workers 1
sleep 2; q "CHECKPOINT" >/dev/null 2>&1
sleep $((INSERT_SECONDS - 2))
pm=$(head -1 "$RUN/$NAME/data/postmaster.pid")
# Stop the postmaster first so that it forks no new child, then kill it and
# every child: the whole server dies at once, as in a power loss of the
# server processes (the kernel keeps what they wrote).
kill -STOP "$pm"; children=$(pgrep -P "$pm" | tr '\n' ' ')
kill -9 "$pm" && ok "round 1: kill -9 postmaster $pm (and its children: $children)" || bad "round 1: kill -9 postmaster $pm"
for c in $children; do kill -9 "$c" 2>/dev/null; done
stop_workers
# (until reaped, a killed postmaster is a zombie that pg_ctl takes for a running server)
gone() { [ ! -e "/proc/$1" ]; }
for i in $(seq 1 300); do
  alive=""; for p in $pm $children; do gone "$p" || alive+="$p "; done
  [ -z "$alive" ] && break; sleep 0.1
done
[ -z "$alive" ] || bad "round 1: server processes still there 30 s after kill -9: $alive"
cluster start "$NAME" "$PORT" && ok "round 1: the server restarts (crash recovery)" || { bad "round 1: restart"; finish; }
after_crash_checks "round 1"
vacuum_oracle_checks "round 1"

# Round 2: kill -9 of one inserting backend; the postmaster resets and
# recovers by itself while the sessions keep inserting.
say "round 2: kill -9 of one inserting backend (crash restart by the postmaster)"
rm -f "$WORK"/acked.* "$WORK"/rolled.*
start_workers 2
sleep 3
# The victim is a session of its own, certainly alive and busy when it is
# killed: inside one transaction it inserts 3 clips (index entries written,
# uncommitted), then runs an INSERT whose SELECT sleeps (pg_stat_activity
# shows it active, waiting in PgSleep). It is killed only while it shows so
# and its process is not a zombie (a backend that has just exited still
# accepts a signal: nothing would crash), and the kill counts only when the
# server log says that this PID was terminated by signal 9. Its clips were
# never committed: they must not be in the table after recovery.
alive_pid() { # alive_pid PID: the process exists and is not a zombie
  local st; st=$(awk '{print $3}' "/proc/$1/stat" 2>/dev/null); [ -n "$st" ] && [ "$st" != Z ] && [ "$st" != X ]
}
victim=""; why=""
for attempt in 1 2 3 4 5; do
  app="crash-victim-$attempt"; base=$((29000000 + attempt * 10))
  PGAPPNAME=$app psql -X -q -d "$DB" -c "BEGIN" \
    -c "INSERT INTO clips (id, name, poses) SELECT $base + g, 'victim', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 3) g" \
    -c "INSERT INTO clips (id, name, poses) SELECT $base + 9, 'victim', stress_variant(1) FROM pg_sleep(300)" \
    -c "COMMIT" >/dev/null 2>&1 &
  vjob=$!
  for g in 1 2 3 9; do echo $((base + g)) >>"$WORK/rolled.victim"; done
  v=""
  for i in $(seq 1 300); do
    v=$(q "SELECT pid FROM pg_stat_activity WHERE application_name = '$app' AND state = 'active'
             AND wait_event = 'PgSleep' AND query LIKE 'INSERT%'" 2>/dev/null)
    [ -n "$v" ] && break; sleep 0.05
  done
  if [ -z "$v" ]; then why="attempt $attempt: the victim session never showed as sleeping inside its INSERT"; kill "$vjob" 2>/dev/null; wait "$vjob" 2>/dev/null; continue; fi
  if ! alive_pid "$v"; then why="attempt $attempt: backend $v was no longer alive before the kill"; wait "$vjob" 2>/dev/null; continue; fi
  kill -9 "$v" 2>/dev/null || { why="attempt $attempt: kill -9 $v failed"; wait "$vjob" 2>/dev/null; continue; }
  wait "$vjob" 2>/dev/null
  for i in $(seq 1 200); do
    grep -q "server process (PID $v) was terminated by signal 9" "$RUN/$NAME/server.log" && { victim=$v; break; }
    sleep 0.1
  done
  [ -n "$victim" ] && break
  why="attempt $attempt: the server log never said that backend $v was terminated by signal 9"
done
if [ -n "$victim" ]; then ok "round 2: kill -9 backend $victim inside an INSERT transaction (confirmed by the server log, attempt $attempt)"
else bad "round 2: could not kill a live inserting backend ($why)"; fi
# wait for the crash restart, let the sessions insert a while longer
for i in $(seq 1 60); do sleep 0.5; q "SELECT 1" >/dev/null 2>&1 && break; done
sleep 3
stop_workers
q "SELECT 1" >/dev/null 2>&1 && ok "round 2: the server recovered by itself" || { bad "round 2: the server did not recover"; finish; }
grep -q "all server processes terminated; reinitializing" "$RUN/$NAME/server.log" \
  && ok "round 2: the postmaster went through a crash restart" || bad "round 2: no crash restart in the server log"
after_crash_checks "round 2"
vacuum_oracle_checks "round 2"

# Round 3: kill -9 of the postmaster while 2 sessions insert, one deletes
# and one runs VACUUM in a loop (bulk deletes from the index pages).
say "round 3: kill -9 of the postmaster during inserts, deletes and VACUUM"
rm -f "$WORK"/acked.* "$WORK"/rolled.* "$WORK"/deleted.*
rm -f "$WORK/stop"; BG_PIDS=()
for w in 1 2; do worker "$w" 3 & BG_PIDS+=($!); done
deleter & BG_PIDS+=($!)
vacuumer & BG_PIDS+=($!)
sleep "$INSERT_SECONDS"
vac=$(q "SELECT count(*) FROM pg_stat_activity WHERE query LIKE 'VACUUM%' AND state = 'active'")
pm=$(head -1 "$RUN/$NAME/data/postmaster.pid")
kill -STOP "$pm"; children=$(pgrep -P "$pm" | tr '\n' ' ')
kill -9 "$pm" && ok "round 3: kill -9 postmaster $pm and its children (a VACUUM was running: ${vac:-?})" || bad "round 3: kill -9 postmaster $pm"
for c in $children; do kill -9 "$c" 2>/dev/null; done
stop_workers
for i in $(seq 1 300); do
  alive=""; for p in $pm $children; do gone "$p" || alive+="$p "; done
  [ -z "$alive" ] && break; sleep 0.1
done
[ -z "$alive" ] || bad "round 3: server processes still there 30 s after kill -9: $alive"
cluster start "$NAME" "$PORT" && ok "round 3: the server restarts (crash recovery)" || { bad "round 3: restart"; finish; }
after_crash_checks "round 3"
vacuum_oracle_checks "round 3"

# Round 4: kill -9 of the postmaster while VACUUM merges a large pending
# list into a new generation of posting lists (writing its pages, switching
# the metapage, freeing the old pages); after recovery every clip is found
# and the next VACUUM frees what the interrupted merge left behind.
say "round 4: kill -9 of the postmaster while VACUUM merges the pending list"
# The wait for the index phase runs in the server, polling every 0.2 ms.
q "CREATE OR REPLACE FUNCTION stress_wait_index_phase() RETURNS text LANGUAGE plpgsql AS \$\$
DECLARE p text; vp int;
BEGIN
  FOR i IN 1..50000 LOOP
    PERFORM pg_stat_clear_snapshot();
    SELECT phase, pid INTO p, vp FROM pg_stat_progress_vacuum WHERE relid = 'clips'::regclass;
    IF p IN ('vacuuming indexes', 'cleaning up indexes') THEN RETURN vp || ' ' || p; END IF;
    PERFORM pg_sleep(0.0002);
  END LOOP;
  RETURN NULL;
END \$\$" >/dev/null
caught=""
max_before=$(q "SELECT max(id) FROM clips")
for attempt in 1 2 3; do
  q "INSERT INTO clips (id, name, poses) SELECT (SELECT max(id) FROM clips) + row_number() OVER (), name, poses
     FROM clips, generate_series(1, 3) k" \
    || bad "round 4: bulk insert"
  rows_before=$(q "SELECT count(*) FROM clips")
  psql -X -q -d "$DB" -c "VACUUM clips" >/dev/null 2>&1 & vpid=$!
  phase=$(q "SELECT stress_wait_index_phase()" 2>/dev/null)
  if [ -n "$phase" ]; then
    # Freeze the postmaster (no new child) and every child, then kill only
    # if the VACUUM backend is still alive (not a zombie): the kill -9
    # lands while it is inside its index phase, not after it returned.
    vacpid=${phase%% *}; pm=$(head -1 "$RUN/$NAME/data/postmaster.pid")
    kill -STOP "$pm"; children=$(pgrep -P "$pm" | tr '\n' ' ')
    for c in $children; do kill -STOP "$c" 2>/dev/null; done
    if alive_pid "$vacpid"; then caught="${phase#* } (backend $vacpid, attempt $attempt)"; break; fi
    for c in $children; do kill -CONT "$c" 2>/dev/null; done
    kill -CONT "$pm"
  fi
  wait "$vpid"
done
[ -n "$caught" ] || { pm=$(head -1 "$RUN/$NAME/data/postmaster.pid"); kill -STOP "$pm"; children=$(pgrep -P "$pm" | tr '\n' ' '); }
kill -9 "$pm"; for c in $children; do kill -9 "$c" 2>/dev/null; done
wait "$vpid" 2>/dev/null
n_before=$rows_before
if [ -n "$caught" ]; then ok "round 4: kill -9 postmaster $pm while VACUUM was $caught"
else bad "round 4: VACUUM finished each time before it could be killed in its index phase"; fi
for i in $(seq 1 300); do
  alive=""; for p in $pm $children; do gone "$p" || alive+="$p "; done
  [ -z "$alive" ] && break; sleep 0.1
done
cluster start "$NAME" "$PORT" && ok "round 4: the server restarts (crash recovery)" || { bad "round 4: restart"; finish; }
# (whether the crash left a merge half done shows as pending clips or leftover pages)
out=$(q "SELECT motion_index_check('clips_motion')" 2>&1) && ok "round 4: motion_index_check after recovery ($out)" || bad "round 4: motion_index_check after recovery: $out"
check "round 4: every row is still there" "$(q "SELECT count(*) FROM clips")" "$n_before"
out=$(q "SELECT * FROM stress_not_self_found(NULL, (SELECT array_agg(id ORDER BY id) FROM (SELECT id FROM clips ORDER BY hashint8(id) LIMIT 300) x), true)" 2>&1)
check_empty "round 4: motion_similar(id) finds 300 sampled clips at score 0, first or tied" "$out"
vacuum_oracle_checks "round 4"
out=$(q "SELECT motion_index_check('clips_motion')" 2>&1)
if [[ "$out" == *"$n_before in posting lists, 0 pending)"* && "$out" != *leftover* ]]; then
  ok "round 4: after VACUUM every clip is in the posting lists and no page is left over ($out)"
else bad "round 4: after VACUUM expected '$n_before in posting lists, 0 pending)' and no leftover pages: $out"; fi
# back to the table of round 3 (deleting the copies from the posting lists)
q "DELETE FROM clips WHERE id > $max_before" >/dev/null || bad "round 4: delete the copies"
vacuum_oracle_checks "round 4, copies deleted"

say "REINDEX"
q "REINDEX INDEX clips_motion" && ok "REINDEX INDEX clips_motion" || bad "REINDEX INDEX clips_motion"
vacuum_oracle_checks "after REINDEX"
out=$(q "SELECT * FROM stress_not_self_found('clips_motion', (SELECT array_agg(id ORDER BY id) FROM clips), true)" 2>&1)
check_empty "after REINDEX: motion_similar(id) finds every clip at score 0, first or tied" "$out"
check_server_log "server log: no PANIC, assertion or unexpected crash" 1
finish
