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
# another session. Exits non-zero on any failure.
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

# --- common helpers (the same block in every tests/*/run.sh of the stress suite)
pass=0; fail=0
ok()  { pass=$((pass+1)); echo "PASS: $*"; }
bad() { fail=$((fail+1)); echo "FAIL: $*"; }
say() { printf "\n== %s (at %ss)\n" "$*" "$SECONDS"; }
check() { # check DESCRIPTION ACTUAL EXPECTED
  if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi
}
# check_empty DESCRIPTION OUTPUT: passes when OUTPUT is empty, else shows its start.
check_empty() {
  if [ -z "$2" ]; then ok "$1"; else bad "$1:"; printf '%s\n' "$2" | head -15 | sed 's/^/      /'; fi
}
finish() {
  echo; echo "$NAME: $pass passed, $fail failed"
  [ "$fail" -eq 0 ] || echo "(server log: $RUN/$NAME/server.log, work files: $WORK)"
  [ "$fail" -eq 0 ]; exit $?
}
cluster() { bash "$ROOT/scripts/pg-cluster.sh" "$@"; }
as_pg() { if [ "$(id -u)" -eq 0 ]; then sudo -u postgres -- "$@"; else "$@"; fi; }
PGBIN=$(pg_config --bindir 2>/dev/null || echo /usr/lib/postgresql/15/bin)
export PATH="$PGBIN:$PATH"
export PGOPTIONS="-c client_min_messages=warning"
# q SQL...: runs each SQL (in database $DB) and prints the rows unaligned,
# without headers; stops at the first error (exit status non-zero).
q() { local a=(); for s in "$@"; do a+=(-c "$s"); done; psql -X -A -t -q -v ON_ERROR_STOP=1 -d "$DB" "${a[@]}"; }

# Loads the source clips into table src(id, name, bvh, poses) of database $1.
load_source() {
  local db=$1 data=${PGMOTION_STRESS_DATA:-$ROOT/../shared/data} src=${PGMOTION_STRESS_SOURCE:-auto} max=${PGMOTION_STRESS_CLIPS:-120}
  local bvhdir="" pgm=""
  psql -X -q -v ON_ERROR_STOP=1 -d "$db" <<'SQL' || return 1
CREATE TABLE src (id int PRIMARY KEY, name text NOT NULL, bvh text, poses pose[]);
CREATE TRIGGER src_poses BEFORE INSERT OR UPDATE ON src
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
-- A random variant of source clip k: a slice of at least 8 frames (the whole
-- clip when shorter), with a few poses changed in one feature.
CREATE FUNCTION stress_variant(k int) RETURNS pose[] LANGUAGE sql VOLATILE AS $$
  SELECT array_agg(CASE WHEN random() < 0.03 THEN p # (1::bigint << floor(random() * 39)::int)::pose ELSE p END ORDER BY o)
  FROM (SELECT poses, cardinality(poses) n FROM src WHERE id = k) s,
       LATERAL (SELECT 1 + floor(random() * s.n / 4)::int lo) a,
       LATERAL (SELECT greatest(8, s.n / 2 + floor(random() * s.n / 4)::int) len) b,
       LATERAL unnest(CASE WHEN s.n <= 8 THEN s.poses ELSE s.poses[a.lo : a.lo + b.len - 1] END) WITH ORDINALITY u(p, o)
$$;
-- Random walks of poses: clips of one "action" start from the same pose.
CREATE FUNCTION stress_walk(start bigint, len int) RETURNS pose[] LANGUAGE plpgsql VOLATILE AS $$
DECLARE p pose := start::pose; r pose[] := '{}';
BEGIN
  FOR i IN 1..len LOOP
    IF random() < 0.25 THEN p := p # (1::bigint << floor(random() * 39)::int)::pose; END IF;
    r := r || p;
  END LOOP;
  RETURN r;
END $$;
SQL
  if [ "$src" = auto ] || [ "$src" = bvh ]; then
    [ -d "$data/bandai-namco-1/bvh" ] && bvhdir=$(realpath "$data/bandai-namco-1/bvh")
    if [ -n "$bvhdir" ]; then src=bvh; elif [ "$src" = bvh ]; then echo "no BVH data under $data" >&2; return 1; else src=auto; fi
  fi
  if [ "$src" = auto ] || [ "$src" = synth ]; then
    for pgm in "${CARGO_TARGET_DIR:-/nonexistent}/release/pgmotion" /tmp/target-stress/release/pgmotion \
               "$ROOT/target/release/pgmotion" "$ROOT/target/debug/pgmotion" ""; do
      [ -n "$pgm" ] && [ -x "$pgm" ] && break
    done
    if [ -n "$pgm" ] && mkdir -p "$WORK/synth" && chmod 755 "$WORK" "$WORK/synth" \
       && "$pgm" synth --out "$WORK/synth" --seed 11 --per-action 10 >/dev/null 2>&1; then
      bvhdir="$WORK/synth"; chmod -R a+rX "$WORK/synth"; src=synth
    elif [ "$src" = synth ]; then echo "pgmotion synth is not available" >&2; return 1
    else src=sql; fi
  fi
  if [ "$src" = sql ]; then
    echo "source: $max random walks of poses generated in SQL"
    psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "SELECT setseed(0.42)" -o /dev/null -c "
      INSERT INTO src (id, name, poses)
      SELECT g, 'walk_' || (g % 12) || '_' || g, stress_walk(a.start, 40 + floor(random() * 200)::int)
      FROM generate_series(1, $max) g
      JOIN (SELECT a, floor(random() * 2^39)::bigint start FROM generate_series(0, 11) a) a ON a.a = g % 12" || return 1
  else
    echo "source: $src clips from $bvhdir (at most $max)"
    psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "
      INSERT INTO src (id, name, bvh)
      SELECT row_number() OVER (ORDER BY f), f, pg_read_file('$bvhdir/' || f)
      FROM (SELECT f FROM pg_ls_dir('$bvhdir') f WHERE f LIKE '%.bvh' ORDER BY f LIMIT $max) x" || return 1
  fi
  psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "DELETE FROM src WHERE cardinality(poses) IS NULL OR cardinality(poses) = 0" -c "ANALYZE src" || return 1
  NSRC=$(psql -X -A -t -d "$db" -c "SELECT count(*) FROM src")
  [ "$NSRC" -gt 0 ] && [ "$(psql -X -A -t -d "$db" -c "SELECT max(id) FROM src")" = "$NSRC" ] || { echo "source ids are not 1..n" >&2; return 1; }
  echo "source: $NSRC clips, $(psql -X -A -t -d "$db" -c "SELECT sum(cardinality(poses)) FROM src") frames"
}

# The clips table, its trigger, the check functions (database $1).
create_clips() {
  psql -X -q -v ON_ERROR_STOP=1 -d "$1" <<'SQL'
CREATE TABLE clips (id bigint PRIMARY KEY, name text, bvh text, poses pose[]);
CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
-- Rows where motion_similar(query, idx) disagrees with the oracle
-- (motion_score over the table). Scores agree to rounding (1e-9, as the
-- core's fast and reference scorers do), so the ranking is compared the
-- same way: motion_similar returns every row once, each with the oracle's
-- score (within 1e-9), sorted by its own scores on the core's 1e-12 grid
-- then by id, and never ranks a clip above one the oracle scores lower by
-- more than 1e-9.
CREATE FUNCTION stress_oracle_diff(idx regclass, q pose[]) RETURNS SETOF text LANGUAGE sql VOLATILE AS $$
  WITH a AS (SELECT s.clip_id, s.score, s.rn FROM motion_similar(q, idx) WITH ORDINALITY s(clip_id, score, rn)),
       b AS (SELECT id, motion_score(idx, q, poses) sc FROM clips),
       j AS (SELECT a.clip_id, a.score, a.rn, b.id, b.sc,
                    count(*) OVER (PARTITION BY a.clip_id) dup,
                    lag(a.clip_id) OVER w prev_id, lag(a.score) OVER w prev_score,
                    max(b.sc) OVER (ORDER BY a.rn ROWS BETWEEN UNBOUNDED PRECEDING AND 1 PRECEDING) max_before
             FROM a FULL JOIN b ON a.clip_id = b.id
             WINDOW w AS (ORDER BY a.rn))
  SELECT CASE
           WHEN clip_id IS NULL THEN 'clip ' || id || ' (oracle ' || sc || ') is missing from motion_similar'
           WHEN id IS NULL THEN 'rank ' || rn || ': clip ' || clip_id || ' is not a row of the table'
           WHEN clip_id IS NOT NULL AND dup > 1 THEN 'rank ' || rn || ': clip ' || clip_id || ' returned ' || dup || ' times'
           WHEN abs(score - sc) > 1e-9 THEN 'rank ' || rn || ': clip ' || clip_id || ' scored ' || score || ', oracle ' || sc
           WHEN round(prev_score * 1e12) > round(score * 1e12)
             OR (round(prev_score * 1e12) = round(score * 1e12) AND prev_id > clip_id)
             THEN 'rank ' || rn || ': clip ' || clip_id || ' @ ' || score || ' after clip ' || prev_id || ' @ ' || prev_score || ' (not sorted)'
           ELSE 'rank ' || rn || ': clip ' || clip_id || ' (oracle ' || sc || ') ranked after a clip the oracle scores ' || max_before
         END
  FROM j
  WHERE clip_id IS NULL OR id IS NULL OR dup > 1 OR abs(score - sc) > 1e-9
     OR round(prev_score * 1e12) > round(score * 1e12)
     OR (round(prev_score * 1e12) = round(score * 1e12) AND prev_id > clip_id)
     OR max_before > sc + 1e-9
  ORDER BY coalesce(rn, 0)
$$;
-- Clips of `ids` that motion_similar does not find at score 0 ranked first
-- or tied at 0: by key (by_key) or by their own poses; with the top 3.
CREATE FUNCTION stress_not_self_found(idx regclass, ids bigint[], by_key bool) RETURNS SETOF text LANGUAGE sql VOLATILE AS $$
  WITH r AS (
    SELECT k.id, s.clip_id, s.score, s.rn
    FROM unnest(ids) k(id)
    LEFT JOIN clips c ON c.id = k.id,
    LATERAL (SELECT * FROM motion_similar(k.id, idx) WITH ORDINALITY WHERE by_key
             UNION ALL
             SELECT * FROM motion_similar(c.poses, idx) WITH ORDINALITY WHERE NOT by_key) s(clip_id, score, rn)
  ), w AS (
    SELECT r.*, max(score) OVER (PARTITION BY id ORDER BY rn ROWS BETWEEN UNBOUNDED PRECEDING AND 1 PRECEDING) before FROM r
  )
  SELECT k.id || ': top ' || coalesce((SELECT string_agg(w.clip_id || ' @ ' || w.score, ', ' ORDER BY w.rn) FROM w WHERE w.id = k.id AND w.rn <= 3), 'none')
         || coalesce(' ... own at rank ' || (SELECT w.rn || ' @ ' || w.score FROM w WHERE w.id = k.id AND w.clip_id = k.id), ', own clip not in the results')
  FROM unnest(ids) k(id)
  WHERE NOT EXISTS (SELECT 1 FROM w WHERE w.id = k.id AND w.clip_id = k.id AND abs(w.score) < 1e-9 AND coalesce(w.before, 0) < 1e-9)
$$;
SQL
}

# The server log has no PANIC, assertion failure, WAL consistency failure
# (wal_consistency_checking) or crash but the expected ones.
check_server_log() { # DESCRIPTION EXPECTED_SIGNAL9_CRASHES [LOG]
  local log=${3:-$RUN/$NAME/server.log} n9 other
  n9=$(grep -c "was terminated by signal 9" "$log")
  other=$(grep -E "PANIC|TRAP:|terminated by (signal|exception)|inconsistent page found" "$log" | grep -v "terminated by signal 9:" | head -5)
  if [ -z "$other" ] && [ "$n9" -le "$2" ]; then ok "$1"; else bad "$1: $other (signal-9 terminations: $n9, expected at most $2)"; fi
}
# --- end of common helpers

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
  q "VACUUM clips" || bad "$label: VACUUM"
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

check_server_log "server log: no PANIC, assertion or crash" 0
finish
