#!/usr/bin/env bash
# Streaming replication of the vocabtree index (issue 5).
#
# A primary (scripts/pg-cluster.sh, name stress-repl-primary, port
# PGMOTION_REPL_PORT or 54341) and a streaming standby made with
# pg_basebackup -R over 127.0.0.1 (stress-repl-standby, port + 1), before
# anything of pgmotion exists. Then, on the primary: CREATE EXTENSION, the
# clips table with the motion_extract_poses trigger, a vocabtree index built
# on data (clips_motion) and one built on an empty table (empty_motion, its
# tree written later by VACUUM); inserts (some through the trigger),
# deletes, updates, a rolled-back insert, VACUUM, REINDEX. After each stage,
# once the standby has replayed the primary's WAL position: for 12 pose
# queries and 10 clip-key queries, the full motion_similar result sets on
# the standby equal the primary's, as text; motion_index_check passes on
# both. The standby is queried (pgbench, standby_query.sql: each query must
# return exactly the visible rows) while the primary inserts. Finally the
# standby is promoted and takes inserts, deletes and VACUUM: index check,
# self-search at score 0 and the oracle there. Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_REPL_PORT:-54341}
SPORT=$((PORT + 1))
NAME=stress-repl-primary
SNAME=stress-repl-standby
DB=repl
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"

source "$ROOT/tests/stress-lib.sh"  # ok/bad/check, cluster, q, data loading, oracle checks
BG_PIDS=()
cleanup() {
  touch "$WORK/stop" 2>/dev/null
  for p in "${BG_PIDS[@]}"; do kill "$p" 2>/dev/null; done
  wait 2>/dev/null
  cluster stop "$SNAME" >/dev/null 2>&1
  cluster stop "$NAME" >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 130' INT TERM

SSOCK="$RUN/$SNAME/sock"
# qs SQL...: like q, on the standby.
qs() { PGHOST=$SSOCK PGPORT=$SPORT q "$@"; }

say "setup: primary $NAME on port $PORT, standby $SNAME on port $SPORT"
cluster destroy "$SNAME" >/dev/null 2>&1
cluster destroy "$NAME" >/dev/null 2>&1
rm -rf "$WORK"; mkdir -p "$WORK"
cluster start "$NAME" "$PORT" || { bad "start the primary"; finish; }
eval "$(cluster env "$NAME" "$PORT")"
createdb "$DB" || { bad "createdb on the primary"; finish; }
# Every GenericXLog record carries a full-page image that the standby compares
# with the page its redo produced ("inconsistent page found" otherwise).
psql -X -q -d postgres -c "ALTER SYSTEM SET wal_consistency_checking = 'generic'" -c "SELECT pg_reload_conf()" >/dev/null
check "wal_consistency_checking = generic" "$(psql -X -A -t -d postgres -c "SHOW wal_consistency_checking")" "generic"

mkdir -p "$RUN/$SNAME/sock" "$RUN/$SNAME/data"
[ "$(id -u)" -eq 0 ] && chown -R postgres:postgres "$RUN/$SNAME"
chmod 700 "$RUN/$SNAME/data"
if as_pg "$PGBIN/pg_basebackup" -h 127.0.0.1 -p "$PORT" -U "$PGUSER" -R -X stream -c fast -D "$RUN/$SNAME/data" >"$WORK/basebackup.log" 2>&1; then
  ok "pg_basebackup -R over 127.0.0.1"
else
  bad "pg_basebackup: $(cat "$WORK/basebackup.log")"; finish
fi
cluster start "$SNAME" "$SPORT" || { bad "start the standby"; finish; }
check "the standby is in recovery" "$(qs "SELECT pg_is_in_recovery()")" "t"
for i in $(seq 1 60); do
  st=$(q "SELECT state FROM pg_stat_replication LIMIT 1"); [ "$st" = streaming ] && break; sleep 0.5
done
check "the primary streams to the standby" "$st" "streaming"

# wait_replay LABEL: until the standby replayed the primary's current WAL position.
wait_replay() {
  local lsn r i
  lsn=$(q "SELECT pg_current_wal_lsn()")
  for i in $(seq 1 240); do
    r=$(qs "SELECT pg_last_wal_replay_lsn() >= '$lsn'::pg_lsn" 2>/dev/null)
    [ "$r" = t ] && { ok "$1: the standby replayed up to $lsn"; return 0; }
    sleep 0.25
  done
  bad "$1: the standby did not replay up to $lsn in 60 s (at $(qs "SELECT pg_last_wal_replay_lsn()" 2>&1))"
  return 1
}
# results FILE [PGHOST PGPORT]: full result sets of every query, as text.
results() {
  local f=$1
  q "SELECT 'q' || qid, s.rn, s.clip_id, s.score FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) ORDER BY qid, s.rn" \
    "SELECT 'k' || k.id, s.rn, s.clip_id, s.score FROM (SELECT id FROM clips ORDER BY hashint8(id) LIMIT 10) k, motion_similar(k.id, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) ORDER BY k.id, s.rn" \
    "SELECT 'e' || qid, s.rn, s.clip_id, s.score FROM queries, motion_similar(queries.poses, 'empty_motion') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 6 ORDER BY qid, s.rn" \
    >"$f" 2>&1
}
# compare LABEL: results on the standby equal the primary's; index checks on both.
compare() {
  local label=$1 out idx n
  wait_replay "$label" || return
  results "$WORK/primary.$label.txt"; PGHOST=$SSOCK PGPORT=$SPORT results "$WORK/standby.$label.txt"
  n=$(wc -l <"$WORK/primary.$label.txt")
  if grep -q ERROR "$WORK/primary.$label.txt" "$WORK/standby.$label.txt"; then
    bad "$label: motion_similar failed: $(grep -h ERROR "$WORK/primary.$label.txt" "$WORK/standby.$label.txt" | head -3)"
  elif [ "$n" -lt 100 ]; then
    bad "$label: only $n result rows on the primary"
  elif cmp -s "$WORK/primary.$label.txt" "$WORK/standby.$label.txt"; then
    ok "$label: motion_similar on the standby equals the primary (22 queries, $n result rows)"
  else
    bad "$label: motion_similar on the standby differs from the primary:"
    diff "$WORK/primary.$label.txt" "$WORK/standby.$label.txt" | head -10 | sed 's/^/      /'
  fi
  # one session per server for both checks (each check runs even if the other fails)
  for where in primary standby; do
    if [ $where = primary ]; then h=$PGHOST p=$PGPORT; else h=$SSOCK p=$SPORT; fi
    out=$(PGHOST=$h PGPORT=$p psql -X -A -t -q -d "$DB" -c "SELECT 'clips_motion: ' || motion_index_check('clips_motion')" \
            -c "SELECT 'empty_motion: ' || motion_index_check('empty_motion')" 2>&1)
    for idx in clips_motion empty_motion; do
      line=$(printf '%s\n' "$out" | grep "^$idx: ok")
      [ -n "$line" ] && ok "$label: motion_index_check on the $where: $line" \
        || bad "$label: motion_index_check('$idx') on the $where: $(printf '%s\n' "$out" | grep -v "^clips_motion: ok\|^empty_motion: ok")"
    done
  done
}

say "stage 1: extension, tables, trigger and indexes created on the primary"
q "CREATE EXTENSION pgmotion" || { bad "CREATE EXTENSION"; finish; }
load_source "$DB" || { bad "load the source clips"; finish; }
create_clips "$DB" || { bad "create the clips table"; finish; }
# 80 clips: every 4th through the trigger (BVH text when the source has it)
q "SELECT setseed(0.25)" \
  "INSERT INTO clips (id, name, poses) SELECT g, 'variant', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 80) g WHERE g % 4 <> 0" \
  "INSERT INTO clips (id, name, bvh, poses) SELECT g, s.name, s.bvh, CASE WHEN s.bvh IS NULL THEN s.poses END FROM generate_series(1, 80) g JOIN src s ON s.id = 1 + (g % $NSRC) WHERE g % 4 = 0" \
  "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" \
  "CREATE TABLE clips_empty (id int PRIMARY KEY, poses pose[])" \
  "CREATE INDEX empty_motion ON clips_empty USING vocabtree (poses)" \
  "CREATE TABLE queries AS SELECT g AS qid, stress_variant(1 + ((g * 5) % $NSRC)::int) AS poses FROM generate_series(1, 12) g" \
  >/dev/null || { bad "stage 1: load and index"; finish; }
ok "stage 1: 80 clips, index clips_motion built on them, empty_motion built empty"
check "stage 1: the trigger filled every clip's poses" "$(q "SELECT count(*) FROM clips WHERE poses IS NULL OR cardinality(poses) = 0")" "0"
check "stage 1: the standby has the access method" "$(wait_replay "stage 1 (catalog)" >/dev/null; qs "SELECT count(*) FROM pg_am WHERE amname = 'vocabtree'")" "1"
compare "stage 1"

say "stage 2: inserts on the primary while the standby is queried"
# standby readers: 2 persistent pgbench sessions (each query checks that
# motion_similar returns exactly the visible rows) while the primary inserts
( cd "$ROOT/tests/replication" && PGHOST=$SSOCK PGPORT=$SPORT pgbench -n -c 2 -T 8 -D nsrc="$NSRC" -f standby_query.sql "$DB" \
    >"$WORK/reader.out" 2>"$WORK/reader.err"; echo $? >"$WORK/reader.rc" ) & BG_PIDS+=($!)
sleep 1
for b in $(seq 0 9); do
  q "INSERT INTO clips (id, name, poses) SELECT g, 'variant', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1001 + $b * 10, 1000 + $b * 10 + 8) g" \
    "INSERT INTO clips (id, name, bvh, poses) SELECT 1010 + $b * 10, s.name, s.bvh, CASE WHEN s.bvh IS NULL THEN s.poses END FROM src s WHERE s.id = 1 + ($b * 13) % $NSRC" \
    "INSERT INTO clips_empty SELECT g, stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1 + $b * 6, 6 + $b * 6) g" \
    || bad "stage 2: insert batch $b"
  sleep 0.5
done
wait "${BG_PIDS[@]}" 2>/dev/null; BG_PIDS=()
tx=$(grep -m1 "number of transactions actually processed" "$WORK/reader.out" | sed 's/.*: //')
errs=$(grep -iE "error|abort|fatal" "$WORK/reader.err" | grep -v "conflict with recovery" | head -5)
conflicts=$(grep -c "conflict with recovery" "$WORK/reader.err")
if [ "$(cat "$WORK/reader.rc")" = 0 ] && [ -n "$tx" ] && [ "${tx%%/*}" -gt 0 ]; then
  ok "stage 2: pgbench on the standby during replay: $tx queries, each returned exactly the visible rows"
elif [ -z "$errs" ] && [ "$conflicts" -gt 0 ]; then
  ok "stage 2: pgbench on the standby during replay: $tx queries; $conflicts sessions cancelled by recovery conflicts (documented behaviour), no other error"
else
  bad "stage 2: pgbench on the standby during replay (exit $(cat "$WORK/reader.rc"), ${tx:-no} transactions):"; printf '%s\n' "${errs:-$(tail -3 "$WORK/reader.err")}" | sed 's/^/      /'
fi
compare "stage 2"

say "stage 3: deletes, updates and a rolled-back insert (dead entries, no VACUUM yet)"
q "DELETE FROM clips WHERE id % 5 = 2" \
  "UPDATE clips SET poses = poses[2:cardinality(poses)] WHERE id % 7 = 3 AND cardinality(poses) > 10" \
  "DELETE FROM clips_empty WHERE id % 4 = 1" \
  "BEGIN" "INSERT INTO clips (id, name, poses) SELECT g, 'rolled back', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(5001, 5010) g" "ROLLBACK" \
  || bad "stage 3: deletes and updates"
compare "stage 3"
out=$(qs "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 1), 'clips_motion') s WHERE s.clip_id NOT IN (SELECT id FROM clips)" 2>&1)
check "stage 3: the standby returns no deleted or rolled-back clip" "$out" "0"
check "stage 3: the standby returns every row" "$(qs "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 2), 'clips_motion')" 2>&1)" "$(qs "SELECT count(*) FROM clips")"

say "stage 4: VACUUM (and the empty-built index gets its tree)"
q "VACUUM (INDEX_CLEANUP ON) clips" "VACUUM clips_empty" || bad "stage 4: VACUUM"
compare "stage 4"
n=$(q "SELECT count(*) FROM clips")
out=$(qs "SELECT motion_index_check('clips_motion')" 2>&1)
[[ "$out" == *" $n clips ($n live, 0 dead"* ]] && ok "stage 4: on the standby the index counts the table's $n rows" || bad "stage 4: standby index check, expected '$n clips ($n live, 0 dead': $out"

say "stage 5: REINDEX and more inserts"
q "REINDEX INDEX clips_motion" \
  "INSERT INTO clips (id, name, poses) SELECT g, 'variant', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(2001, 2030) g" \
  "INSERT INTO clips_empty SELECT g, stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1001, 1020) g" \
  || bad "stage 5: REINDEX and inserts"
compare "stage 5"

say "stage 6: promote the standby; it takes writes on the replayed index"
if as_pg "$PGBIN/pg_ctl" -D "$RUN/$SNAME/data" -w -t 60 promote >/dev/null 2>"$WORK/promote.err"; then ok "stage 6: pg_ctl promote"
else bad "stage 6: pg_ctl promote: $(cat "$WORK/promote.err")"; fi
check "stage 6: the promoted standby is out of recovery" "$(qs "SELECT pg_is_in_recovery()")" "f"
qs "INSERT INTO clips (id, name, poses) SELECT g, 'after promotion', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(3001, 3040) g" \
   "INSERT INTO clips (id, name, bvh, poses) SELECT 3100 + s.id, s.name, s.bvh, CASE WHEN s.bvh IS NULL THEN s.poses END FROM src s WHERE s.id <= 5" \
   "DELETE FROM clips WHERE id % 13 = 0" "INSERT INTO clips_empty SELECT g, stress_variant(1 + (g % $NSRC)::int) FROM generate_series(2001, 2020) g" \
   "VACUUM (INDEX_CLEANUP ON) clips" "VACUUM clips_empty" \
  && ok "stage 6: inserts, deletes and VACUUM on the promoted standby" || bad "stage 6: writes on the promoted standby"
n=$(qs "SELECT count(*) FROM clips")
out=$(qs "SELECT motion_index_check('clips_motion')" 2>&1)
[[ "$out" == "ok: $n clips ($n live, 0 dead"* ]] && ok "stage 6: motion_index_check('clips_motion') on the promoted standby ($out)" || bad "stage 6: motion_index_check('clips_motion') on the promoted standby (table: $n rows): $out"
out=$(qs "SELECT motion_index_check('empty_motion')" 2>&1) && ok "stage 6: motion_index_check('empty_motion') on the promoted standby ($out)" || bad "stage 6: motion_index_check('empty_motion') on the promoted standby: $out"
out=$(PGHOST=$SSOCK PGPORT=$SPORT q "SELECT * FROM stress_not_self_found('clips_motion', (SELECT array_agg(id ORDER BY id) FROM clips), false)" 2>&1)
check_empty "stage 6: on the promoted standby every clip is found by its poses at score 0, first or tied" "$out"
all=""
for qid in 1 4 7 10; do
  out=$(PGHOST=$SSOCK PGPORT=$SPORT q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM queries WHERE qid = $qid))" 2>&1)
  [ -n "$out" ] && all+="query $qid:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
done
check_empty "stage 6: on the promoted standby motion_similar equals the motion_score oracle (4 queries)" "$all"

check_server_log "primary server log: no PANIC, assertion or crash" 0 "$RUN/$NAME/server.log"
check_server_log "standby server log: no PANIC, assertion or crash" 0 "$RUN/$SNAME/server.log"
finish
