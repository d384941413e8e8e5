#!/usr/bin/env bash
# Concurrency of the vocabtree index (issue 5).
#
# A private cluster (scripts/pg-cluster.sh, name stress-conc, port
# PGMOTION_CONC_PORT or 54343). For PGMOTION_CONC_SECONDS (default 20)
# seconds, at once, with pgbench and the scripts in this folder:
#   * 8 writer sessions: single inserts (some through the trigger), 3-clip
#     transactions, rolled-back inserts, deletes, updates (insert*.sql,
#     rollback.sql, delete.sql, update.sql);
#   * 4 reader sessions: query.sql (motion_similar returns exactly the rows
#     visible to its statement) and query_key.sql (a clip is found by its
#     key first at score 0) — a wrong answer aborts the client;
#   * one session running VACUUM every 2 s, one motion_index_check every
#     0.5 s (each outcome logged in table check_log, all must be ok).
# Every pgbench exits 0 with no client aborted and no error. Afterwards:
# motion_index_check passes; every committed clip (all of them, or a sample
# of 400) is found by its own poses at score 0, ranked first or tied; after
# VACUUM the index counts exactly the table's rows, and motion_similar
# equals the motion_score oracle for 12 queries.
# Phase 2 (PGMOTION_CONC_PHASE2_SECONDS, default 12): the same writers, 2
# readers naming the index (query.sql, query_key.sql), 2 through the
# default index (query_default.sql), and
# REINDEX INDEX CONCURRENTLY every 2 s (reindex.sql); then the same checks,
# and one valid vocabtree index remains.
# Phase 3: a session kept open gets the same results as a new session after
# inserts, deletes, VACUUM, REINDEX, updates, DROP/CREATE INDEX made by
# another session.
# Phase 4 (issue 12 item 3): a cursor over motion_similar in the select
# list, fetched once and left idle in its transaction, must not make
# VACUUM (which removes the entries of clips deleted before it) wait for it, nor the
# searches queued behind that VACUUM: VACUUM runs under lock_timeout 5 s,
# then a search. Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
HERE=$ROOT/tests/concurrency
PORT=${PGMOTION_CONC_PORT:-54343}
NAME=stress-conc
DB=conc
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"
SECONDS_RUN=${PGMOTION_CONC_SECONDS:-20}
WRITE_RATE=${PGMOTION_CONC_WRITE_TPS:-25}
READ_RATE=${PGMOTION_CONC_READ_TPS:-20}
PHASE2_SECONDS=${PGMOTION_CONC_PHASE2_SECONDS:-12}

source "$ROOT/tests/stress-lib.sh"  # ok/bad/check, cluster, q, data loading, oracle checks
BG_PIDS=()
cleanup() {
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
load_source "$DB" || { bad "load the source clips"; finish; }
create_clips "$DB" || { bad "create the clips table"; finish; }
q "SELECT setseed(0.75)" \
  "INSERT INTO clips (id, name, poses) SELECT g, 'initial', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 100) g" \
  "CREATE SEQUENCE clip_ids START 1000" \
  "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" \
  "CREATE TABLE queries AS SELECT g AS qid, stress_variant(1 + ((g * 11) % $NSRC)::int) AS poses FROM generate_series(1, 6) g" \
  "CREATE TABLE check_log (at timestamptz, outcome text)" \
  "VACUUM ANALYZE clips" >/dev/null || { bad "initial clips and index"; finish; }
ok "setup: $NSRC source clips, 100 initial clips, vocabtree index built"

pgb() { # NAME SECONDS pgbench-args...: pgbench in the background, output in $WORK/NAME.{out,err}
  local n=$1 t=$2; shift 2
  ( cd "$HERE" && pgbench -n -D nsrc="$NSRC" -T "$t" "$@" "$DB" >"$WORK/$n.out" 2>"$WORK/$n.err"; echo $? >"$WORK/$n.rc" ) &
  BG_PIDS+=($!)
}
# pgb_results LABEL NAME...: each pgbench exited 0, ran transactions, no session errored.
pgb_results() {
  local label=$1 n rc tx errs; shift
  for p in "${BG_PIDS[@]}"; do wait "$p"; done; BG_PIDS=()
  for n in "$@"; do
    rc=$(cat "$WORK/$n.rc" 2>/dev/null)
    tx=$(grep -m1 "number of transactions actually processed" "$WORK/$n.out" | sed 's/.*: //')
    errs=$(grep -iE "error|abort|fatal" "$WORK/$n.err" "$WORK/$n.out" | head -5)
    if [ "$rc" = 0 ] && [ -z "$errs" ] && [ -n "$tx" ] && [ "${tx%%/*}" -gt 0 ]; then
      ok "$label: pgbench $n: exit 0, $tx transactions, no session errored"
    else
      bad "$label: pgbench $n: exit status ${rc:-?}, transactions ${tx:-none}:"; printf '%s\n' "${errs:-$(tail -5 "$WORK/$n.err")}" | sed 's/^/      /'
    fi
  done
}
# after_checks LABEL: the checks once the sessions have finished.
after_checks() {
  local label=$1 n out all qid id sample
  n=$(q "SELECT count(*) FROM clips")
  echo "$label: $n clips in the table ($(q "SELECT count(*) FROM clips WHERE id >= 1000") inserted during the runs, $(q "SELECT count(*) FROM clips WHERE name = 'updated'") updated)"
  [ "$n" -gt 150 ] && ok "$label: the writers added clips ($n rows)" || bad "$label: too few clips: $n"
  out=$(q "SELECT motion_index_check('clips_motion')" 2>&1) && ok "$label: motion_index_check ($out)" || bad "$label: motion_index_check: $out"
  sample="SELECT array_agg(id ORDER BY id) FROM (SELECT id FROM clips ORDER BY hashint8(id) LIMIT 400) x"
  out=$(q "SELECT * FROM stress_not_self_found('clips_motion', ($sample), false)" 2>&1)
  check_empty "$label: every committed clip (sample of up to 400 of $n) is found by its own poses at score 0, first or tied" "$out"
  out=$(q "SELECT count(*) FROM clips c WHERE NOT EXISTS (SELECT 1 FROM motion_similar(c.poses, 'clips_motion') s WHERE s.clip_id = c.id AND s.score < 1e-9) AND c.id IN (SELECT unnest(($sample)))" 2>&1)
  check "$label: the same by the brief's query (count of clips not found at score < 1e-9)" "$out" "0"
  out=$(q "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 1), 'clips_motion') s WHERE s.clip_id NOT IN (SELECT id FROM clips)" 2>&1)
  check "$label: no deleted, replaced or rolled-back clip in the results" "$out" "0"
  check "$label: a query returns every row of the table" "$(q "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 2), 'clips_motion')" 2>&1)" "$n"
  # INDEX_CLEANUP ON: with only a few dead rows VACUUM may otherwise skip
  # the index pass (PostgreSQL's bypass), leaving their entries for later
  q "VACUUM (INDEX_CLEANUP ON) clips" || bad "$label: VACUUM"
  out=$(q "SELECT motion_index_check('clips_motion')" 2>&1)
  [[ "$out" == *" $n clips ($n live, 0 dead"* ]] && ok "$label: after VACUUM motion_index_check counts the table's $n rows ($out)" \
    || bad "$label: after VACUUM motion_index_check, expected '$n clips ($n live, 0 dead': $out"
  all=""
  for qid in $(seq 1 6); do
    out=$(q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM queries WHERE qid = $qid))" 2>&1)
    [ -n "$out" ] && all+="query $qid:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
  done
  for id in $(q "SELECT id FROM clips ORDER BY hashint8(id) LIMIT 6"); do
    out=$(q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM clips WHERE id = $id))" 2>&1)
    [ -n "$out" ] && all+="clip $id:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
  done
  check_empty "$label: after VACUUM motion_similar equals the motion_score oracle for 12 queries (full rankings)" "$all"
}

say "phase 1, $SECONDS_RUN s: 8 writers, 4 readers, VACUUM and motion_index_check at once"
WRITERS=(-c 8 -j 2 -R "$WRITE_RATE" -f insert.sql@6 -f insert_bvh.sql@1 -f insert_multi.sql@1 -f rollback.sql@1 -f delete.sql@1 -f update.sql@1)
pgb writers "$SECONDS_RUN" "${WRITERS[@]}"
pgb readers "$SECONDS_RUN" -c 4 -j 2 -R "$READ_RATE" -f query.sql@3 -f query_key.sql@1
pgb vacuum "$SECONDS_RUN" -c 1 -f vacuum.sql
pgb check "$SECONDS_RUN" -c 1 -f check.sql
pgb_results "phase 1" writers readers vacuum check
out=$(q "SELECT count(*) || ' of ' || (SELECT count(*) FROM check_log) || ' failed: ' || coalesce(string_agg(DISTINCT outcome, '; '), '') FROM check_log WHERE outcome <> 'ok'" 2>&1)
nchk=$(q "SELECT count(*) FROM check_log")
if [ "$nchk" -gt 0 ] && [[ "$out" == "0 of "* ]]; then ok "phase 1: motion_index_check during the run: $nchk checks, all ok"
else bad "phase 1: motion_index_check during the run: $out"; fi
after_checks "after phase 1"

say "phase 2, $PHASE2_SECONDS s: REINDEX CONCURRENTLY every 2 s while 8 write and 4 read (2 by the default index)"
pgb writers2 "$PHASE2_SECONDS" "${WRITERS[@]}"
pgb readers2 "$PHASE2_SECONDS" -c 2 -R "$((READ_RATE / 2))" -f query.sql@3 -f query_key.sql@1
pgb readers2-default "$PHASE2_SECONDS" -c 2 -R "$((READ_RATE / 2))" -f query_default.sql
pgb reindex "$PHASE2_SECONDS" -c 1 -f reindex.sql
pgb_results "phase 2" writers2 readers2 readers2-default reindex
check "phase 2: one valid vocabtree index left (no _ccnew/_ccold)" \
  "$(q "SELECT string_agg(c.relname || ':' || i.indisvalid, ' ') FROM pg_index i JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = c.relam WHERE a.amname = 'vocabtree'")" "clips_motion:true"
after_checks "after phase 2"
say "phase 3: a long-lived session sees the changes other sessions make"
# One psql session kept open (a coprocess); after each change made by
# another session, its full results must equal those of a new session
# (so no per-backend cache serves stale pages, trees or statistics).
coproc LONG { psql -X -A -t -q -d "$DB" 2>&1; }
long_query() { # SQL: runs it in the long-lived session, prints its rows
  printf '%s\n' "$1" "SELECT '@@end@@';" >&"${LONG[1]}"
  local line
  while IFS= read -r -t 60 line <&"${LONG[0]}"; do [ "$line" = "@@end@@" ] && break; printf '%s\n' "$line"; done
}
RES="SELECT string_agg(qid || ':' || s.clip_id || '@' || s.score, ' ' ORDER BY qid, s.rn) FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn);"
same_as_new_session() { # LABEL
  local mine fresh
  mine=$(long_query "$RES"); fresh=$(q "$RES" 2>&1)
  if [ -n "$fresh" ] && [ "$mine" = "$fresh" ]; then ok "phase 3: $1: the long-lived session's results equal a new session's"
  else bad "phase 3: $1: long-lived session ${mine:0:200} ... new session ${fresh:0:200}"; fi
}
same_as_new_session "at start"
q "INSERT INTO clips (id, name, poses) SELECT nextval('clip_ids'), 'phase 3', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 20) g" >/dev/null
same_as_new_session "after inserts"
q "DELETE FROM clips WHERE id IN (SELECT id FROM clips ORDER BY hashint8(id + 3) LIMIT 30)" >/dev/null
same_as_new_session "after deletes"
q "VACUUM clips" >/dev/null
same_as_new_session "after VACUUM"
q "REINDEX INDEX clips_motion" >/dev/null
same_as_new_session "after REINDEX"
q "UPDATE clips SET poses = poses[1:cardinality(poses) - 1] WHERE id IN (SELECT id FROM clips ORDER BY hashint8(id + 5) LIMIT 10) AND cardinality(poses) > 9" "VACUUM clips" >/dev/null
same_as_new_session "after updates and VACUUM"
q "DROP INDEX clips_motion" "CREATE INDEX clips_motion ON clips USING vocabtree (poses) WITH (max_children = 6)" >/dev/null
same_as_new_session "after DROP INDEX and CREATE INDEX with other options"
printf '\\q\n' >&"${LONG[1]}"

[ -n "${LONG_PID:-}" ] && wait "$LONG_PID" 2>/dev/null
say "phase 4: an idle cursor over motion_similar stalls neither VACUUM nor searches"
# Deleted before the cursor's snapshot, so VACUUM can remove them (and
# their index entries) while the cursor is open.
q "DELETE FROM clips WHERE id IN (SELECT id FROM clips ORDER BY hashint8(id + 7) LIMIT 10)" >/dev/null
coproc IDLE { psql -X -A -t -q -d "$DB" 2>&1; }
printf '%s\n' "BEGIN;" "DECLARE idle CURSOR FOR SELECT motion_similar(poses, 'clips_motion') FROM queries WHERE qid = 1;" \
  "FETCH 1 FROM idle;" "SELECT '@@end@@';" >&"${IDLE[1]}"
first=""
while IFS= read -r -t 60 line <&"${IDLE[0]}"; do [ "$line" = "@@end@@" ] && break; first+="$line"; done
[ -n "$first" ] && ok "phase 4: the cursor returned its first row ($first) and stays open" \
  || bad "phase 4: the cursor returned no first row"
out=$(q "SET lock_timeout = '5s'" "VACUUM clips" 2>&1) && ok "phase 4: VACUUM removing deleted clips does not wait for the idle cursor" \
  || bad "phase 4: VACUUM behind the idle cursor: ${out:0:200}"
check "phase 4: VACUUM removed the deleted clips from the index" \
  "$(q "SELECT split_part(motion_index_check('clips_motion'), ' ', 2) = (SELECT count(*)::text FROM clips)")" "t"
out=$(q "SET statement_timeout = '20s'" "SELECT count(*) FROM (SELECT * FROM motion_similar((SELECT poses FROM queries WHERE qid = 2), 'clips_motion') LIMIT 5) s" 2>&1)
check "phase 4: a new search while the cursor is idle" "$out" "5"
printf '%s\n' "FETCH 1 FROM idle;" "COMMIT;" "SELECT '@@end@@';" >&"${IDLE[1]}"
rest=""
while IFS= read -r -t 60 line <&"${IDLE[0]}"; do [ "$line" = "@@end@@" ] && break; rest+="$line"; done
[ -n "$rest" ] && ok "phase 4: the cursor goes on afterwards" || bad "phase 4: the cursor gave nothing more"
printf '\\q\n' >&"${IDLE[1]}"

check_server_log "server log: no PANIC, assertion or crash" 0
finish
