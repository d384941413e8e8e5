#!/usr/bin/env bash
# pg_dump / restore, privileges and row-level security with the vocabtree
# index (issue 5).
#
# A private cluster (scripts/pg-cluster.sh, name stress-dump, port
# PGMOTION_DUMP_PORT or 54344). Database dumpsrc: the clips table with the
# motion_extract_poses trigger, a vocabtree index with reloptions, inserts
# (some through the trigger), deletes, updates, VACUUM, REINDEX (so that
# the tree is built from the rows a restore loads); grants and an RLS
# policy. It is dumped in custom format (restored with pg_restore into
# dumpc) and as plain SQL (restored with psql into dumpp). Checks:
#   * motion_similar gives identical full results (as text) in the three
#     databases for 12 pose queries, 10 key queries and the default-index
#     form, also after the same inserts in each; motion_index_check passes
#     in each; the index's reloptions survive; oracle equality in the copies;
#     a second index over the upper body (WITH (features = 'upper_body'))
#     keeps its set and gives the same results through features =>; a row
#     of motion_mapping (an extension table marked for pg_dump) survives, and
#     so does the named vocabulary the upper-body index is built on (WITH
#     (tree = ...)), which the restored index takes again;
#   * in each database: a role without SELECT on the table gets a
#     permission-denied error from motion_similar (by poses and by key), as
#     does a role with SELECT on other columns only; a role with SELECT on
#     the key and pose columns gets the owner's results; a role with SELECT
#     under the policy USING (id % 2 = 0) gets exactly the owner's results
#     filtered by the policy, and no result for an odd (hidden) key; a role
#     with SELECT but no policy (RLS default deny) gets no result;
#   * a non-superuser table owner bypasses RLS, but not with FORCE ROW
#     LEVEL SECURITY (database forcedb).
# Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_DUMP_PORT:-54344}
NAME=stress-dump
DB=dumpsrc
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"

source "$ROOT/tests/stress-lib.sh"  # ok/bad/check, cluster, q, data loading, oracle checks
cleanup() { cluster stop "$NAME" >/dev/null 2>&1; }
trap cleanup EXIT
trap 'exit 130' INT TERM

say "setup: cluster $NAME on port $PORT, database $DB"
cluster destroy "$NAME" >/dev/null 2>&1
rm -rf "$WORK"; mkdir -p "$WORK"
cluster start "$NAME" "$PORT" || { bad "start the cluster"; finish; }
eval "$(cluster env "$NAME" "$PORT")"
createdb "$DB" && q "CREATE EXTENSION pgmotion" || { bad "create the database and the extension"; finish; }
load_source "$DB" || { bad "load the source clips"; finish; }
create_clips "$DB" || { bad "create the clips table"; finish; }
q "SELECT setseed(0.125)" \
  "INSERT INTO clips (id, name, poses) SELECT g, 'variant', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(1, 120) g WHERE g % 5 <> 0" \
  "INSERT INTO clips (id, name, bvh, poses) SELECT g, s.name, s.bvh, CASE WHEN s.bvh IS NULL THEN s.poses END FROM generate_series(1, 120) g JOIN src s ON s.id = 1 + (g % $NSRC) WHERE g % 5 = 0" \
  "CREATE INDEX clips_motion ON clips USING vocabtree (poses) WITH (sample_stride = 5, max_points = 800)" \
  "INSERT INTO clips (id, name, poses) SELECT g, 'later', stress_variant(1 + (g % $NSRC)::int) FROM generate_series(121, 170) g" \
  "DELETE FROM clips WHERE id % 9 = 4" \
  "UPDATE clips SET poses = poses[3:cardinality(poses)], name = 'trimmed' WHERE id % 11 = 5 AND cardinality(poses) > 12" \
  "VACUUM clips" \
  "REINDEX INDEX clips_motion" \
  "SELECT motion_tree_build('studio_upper', 'SELECT poses FROM clips', features => 'upper_body', sample_stride => 5)" \
  "CREATE INDEX clips_upper ON clips USING vocabtree (poses) WITH (features = 'upper_body', sample_stride = 5, tree = 'studio_upper')" \
  "INSERT INTO motion_mapping (name, mapping) VALUES ('studio_rig', '{\"head\": \"Kopf\", \"lknee\": \"KnieL\"}')" \
  "CREATE TABLE queries AS SELECT g AS qid, stress_variant(1 + ((g * 7) % $NSRC)::int) AS poses FROM generate_series(1, 12) g" \
  >/dev/null || { bad "load, index, modify"; finish; }
ok "setup: $(q "SELECT count(*) FROM clips") clips, index with reloptions, after inserts, deletes, updates, VACUUM and REINDEX"
psql -X -q -v ON_ERROR_STOP=1 -d "$DB" <<'SQL' || { bad "roles, grants and the policy"; finish; }
DO $$ BEGIN
  CREATE ROLE stress_noaccess; CREATE ROLE stress_reader; CREATE ROLE stress_colreader; CREATE ROLE stress_colbad; CREATE ROLE stress_nopolicy;
EXCEPTION WHEN duplicate_object THEN NULL; END $$;
GRANT SELECT ON queries, src TO PUBLIC;
GRANT SELECT ON clips TO stress_reader, stress_nopolicy;
GRANT SELECT (id, poses) ON clips TO stress_colreader;
GRANT SELECT (id, name) ON clips TO stress_colbad;
ALTER TABLE clips ENABLE ROW LEVEL SECURITY;
CREATE POLICY even_ids ON clips FOR SELECT TO stress_reader USING (id % 2 = 0);
CREATE POLICY all_ids ON clips FOR SELECT TO stress_colreader, stress_colbad USING (true);
SQL
ok "setup: roles, grants and the RLS policy USING (id % 2 = 0)"

# results DB FILE: full result sets of every query (as the owner), as text.
results() {
  DB=$1 q "SELECT 'q' || qid, s.rn, s.clip_id, s.score FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) ORDER BY qid, s.rn" \
    "SELECT 'k' || k.id, s.rn, s.clip_id, s.score FROM (SELECT id FROM clips ORDER BY hashint8(id) LIMIT 10) k, motion_similar(k.id, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) ORDER BY k.id, s.rn" \
    "SELECT 'd' || qid, s.rn, s.clip_id, s.score FROM queries, motion_similar(queries.poses) WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 3 ORDER BY qid, s.rn" \
    "SELECT 'u' || qid, s.rn, s.clip_id, s.score FROM queries, motion_similar(queries.poses, 'clips', features => 'upper_body') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 6 ORDER BY qid, s.rn" \
    >"$2" 2>&1
}
# same_results LABEL DB...: results in each DB equal those in the first.
same_results() {
  local label=$1 first=$2 db n; shift
  for db in "$@"; do results "$db" "$WORK/$label.$db.txt"; done
  n=$(wc -l <"$WORK/$label.$first.txt")
  if grep -q ERROR "$WORK/$label".*.txt; then bad "$label: motion_similar failed: $(grep -h ERROR "$WORK/$label".*.txt | head -3)"; return; fi
  [ "$n" -ge 100 ] || { bad "$label: only $n result rows in $first"; return; }
  shift
  for db in "$@"; do
    if cmp -s "$WORK/$label.$first.txt" "$WORK/$label.$db.txt"; then ok "$label: motion_similar in $db equals $first (25 queries, $n result rows)"
    else bad "$label: motion_similar in $db differs from $first:"; diff "$WORK/$label.$first.txt" "$WORK/$label.$db.txt" | head -8 | sed 's/^/      /'; fi
  done
}
index_check() { # LABEL DB
  local out n
  n=$(DB=$2 q "SELECT count(*) FROM clips")
  out=$(DB=$2 q "SELECT motion_index_check('clips_motion')" 2>&1)
  [[ "$out" == "ok: $n clips ($n live, 0 dead"* ]] && ok "$1: motion_index_check in $2 ($out)" || bad "$1: motion_index_check in $2 (table: $n rows): $out"
  out=$(DB=$2 q "SELECT motion_index_check('clips_upper')" 2>&1)
  [[ "$out" == "ok: $n clips ($n live, 0 dead"*"features upper_body"* ]] && ok "$1: motion_index_check(clips_upper) in $2" || bad "$1: motion_index_check(clips_upper) in $2 (table: $n rows): $out"
}

# privileges DB: the privilege and RLS checks in DB.
privileges() {
  local db=$1 out own mine key
  for role in stress_noaccess stress_colbad; do
    for form in "motion_similar((SELECT poses FROM queries WHERE qid = 1))" "motion_similar((SELECT poses FROM queries WHERE qid = 1), 'clips_motion')" "motion_similar(2::bigint)"; do
      out=$(DB=$db q "SET ROLE $role" "SELECT count(*) FROM $form" 2>&1)
      if [[ "$out" == *"permission denied"* ]]; then ok "$db: $role: $form is denied (${out#*ERROR:  })"
      else bad "$db: $role: $form should fail with permission denied, gave: $out"; fi
    done
  done
  own=$(DB=$db q "SELECT string_agg(qid || ':' || s.clip_id || '@' || s.score, ' ' ORDER BY qid, s.rn) FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 4" 2>&1)
  mine=$(DB=$db q "SET ROLE stress_colreader" "SELECT string_agg(qid || ':' || s.clip_id || '@' || s.score, ' ' ORDER BY qid, s.rn) FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 4" 2>&1)
  [ -n "$own" ] && [ "$own" = "$mine" ] && ok "$db: a role with SELECT (id, poses) gets the owner's results" || bad "$db: stress_colreader: ${mine:0:300}"
  own=$(DB=$db q "SELECT string_agg(qid || ':' || s.clip_id || '@' || s.score, ' ' ORDER BY qid, s.rn) FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 6 AND s.clip_id % 2 = 0" 2>&1)
  mine=$(DB=$db q "SET ROLE stress_reader" "SELECT string_agg(qid || ':' || s.clip_id || '@' || s.score, ' ' ORDER BY qid, s.rn) FROM queries, motion_similar(queries.poses, 'clips_motion') WITH ORDINALITY s(clip_id, score, rn) WHERE qid <= 6" 2>&1)
  [ -n "$own" ] && [ "$own" = "$mine" ] && ok "$db: under RLS (id % 2 = 0) the results are the owner's filtered by the policy (6 queries)" \
    || bad "$db: under RLS: expected ${own:0:200}..., got ${mine:0:300}"
  out=$(DB=$db q "SET ROLE stress_reader" "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 7)) WHERE clip_id % 2 <> 0" 2>&1)
  check "$db: under RLS no odd id in the results (default index)" "$out" "0"
  key=$(DB=$db q "SELECT min(id) FROM clips WHERE id % 2 = 0")
  own=$(DB=$db q "SELECT string_agg(clip_id || '@' || score, ' ' ORDER BY rn) FROM motion_similar($key::bigint) WITH ORDINALITY s(clip_id, score, rn) WHERE clip_id % 2 = 0" 2>&1)
  mine=$(DB=$db q "SET ROLE stress_reader" "SELECT string_agg(clip_id || '@' || score, ' ' ORDER BY rn) FROM motion_similar($key::bigint) WITH ORDINALITY s(clip_id, score, rn)" 2>&1)
  [ -n "$own" ] && [ "$own" = "$mine" ] && ok "$db: under RLS motion_similar(visible key $key) is the owner's filtered by the policy" \
    || bad "$db: under RLS motion_similar($key): expected ${own:0:200}..., got ${mine:0:300}"
  out=$(DB=$db q "SET ROLE stress_nopolicy" "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE qid = 3))" 2>&1)
  check "$db: under RLS with no policy for the role (default deny) motion_similar returns nothing" "$out" "0"
  key=$(DB=$db q "SELECT min(id) FROM clips WHERE id % 2 = 1")
  out=$(DB=$db q "SET ROLE stress_reader" "SELECT count(*) FROM motion_similar($key::bigint)" 2>&1)
  if [ "$out" = 0 ] || [[ "$out" == *ERROR* ]]; then ok "$db: under RLS motion_similar(hidden key $key) returns nothing (${out#*ERROR:  })"
  else bad "$db: under RLS motion_similar(hidden key $key) returned $out rows: a hidden clip's poses served as the query"; fi
}

say "pg_dump and restore"
if pg_dump -Fc -f "$WORK/dumpsrc.dump" "$DB" 2>"$WORK/dump.err" && pg_dump -f "$WORK/dumpsrc.sql" "$DB" 2>>"$WORK/dump.err"; then
  ok "pg_dump (custom format and plain SQL)"
else bad "pg_dump: $(cat "$WORK/dump.err")"; finish; fi
createdb dumpc && pg_restore --exit-on-error -d dumpc "$WORK/dumpsrc.dump" >"$WORK/restore.log" 2>&1 \
  && ok "pg_restore into dumpc" || bad "pg_restore into dumpc: $(tail -5 "$WORK/restore.log")"
createdb dumpp && psql -X -q -v ON_ERROR_STOP=1 -d dumpp -f "$WORK/dumpsrc.sql" >"$WORK/restore-plain.log" 2>&1 \
  && ok "psql -f plain dump into dumpp" || bad "plain restore into dumpp: $(tail -5 "$WORK/restore-plain.log")"
for db in dumpc dumpp; do
  check "$db: same rows" "$(DB=$db q "SELECT count(*), sum(id), sum(cardinality(poses)) FROM clips")" "$(q "SELECT count(*), sum(id), sum(cardinality(poses)) FROM clips")"
  check "$db: the index's reloptions survive" "$(DB=$db q "SELECT reloptions FROM pg_class WHERE relname = 'clips_motion'")" "$(q "SELECT reloptions FROM pg_class WHERE relname = 'clips_motion'")"
  check "$db: the upper_body index keeps its features" "$(DB=$db q "SELECT reloptions FROM pg_class WHERE relname = 'clips_upper'" "SELECT substring(motion_index_check('clips_upper') FROM ', features [a-z_]*')")" "{features=upper_body,sample_stride=5,tree=studio_upper}
, features upper_body"
  check "$db: a named vocabulary (motion_vocabulary) survives" "$(DB=$db q "SELECT name || ' ' || md5(motion_tree_export(name)) FROM motion_vocabulary ORDER BY name")" "$(q "SELECT name || ' ' || md5(motion_tree_export(name)) FROM motion_vocabulary ORDER BY name")"
  check "$db: … and the index restored on it has its tree" "$(DB=$db q "SELECT motion_index_vocabulary('clips_upper') = motion_tree_export('studio_upper')")" "t"
  check "$db: a stored mapping (motion_mapping) survives" "$(DB=$db q "SELECT name || ' ' || mapping::text FROM motion_mapping ORDER BY name")" "$(q "SELECT name || ' ' || mapping::text FROM motion_mapping ORDER BY name")"
  check "$db: … and is the one stored" "$(DB=$db q "SELECT motion_mapping('studio_rig')->>'head'")" "Kopf"
  check "$db: the index is a vocabtree index" "$(DB=$db q "SELECT amname FROM pg_class c JOIN pg_am a ON a.oid = c.relam WHERE relname = 'clips_motion'")" "vocabtree"
done

say "results after restore"
same_results "restored" dumpsrc dumpc dumpp
for db in dumpsrc dumpc dumpp; do index_check "restored" "$db"; done
for db in dumpc dumpp; do
  all=""
  for qid in 1 5 9; do
    out=$(DB=$db q "SELECT * FROM stress_oracle_diff('clips_motion', (SELECT poses FROM queries WHERE qid = $qid))" 2>&1)
    [ -n "$out" ] && all+="query $qid:"$'\n'"$(printf '%s\n' "$out" | head -4)"$'\n'
  done
  check_empty "$db: motion_similar equals the motion_score oracle (3 queries)" "$all"
done

say "the same inserts into each database"
for db in dumpsrc dumpc dumpp; do
  DB=$db q "INSERT INTO clips (id, name, poses) SELECT 100000 + qid, 'query copy', poses FROM queries" \
    "INSERT INTO clips (id, name, bvh, poses) SELECT 100100 + s.id, s.name, s.bvh, CASE WHEN s.bvh IS NULL THEN s.poses END FROM src s WHERE s.id <= 5" \
    || bad "inserts into $db"
done
same_results "after inserts" dumpsrc dumpc dumpp
for db in dumpsrc dumpc dumpp; do index_check "after inserts" "$db"; done

say "privileges and row-level security"
for db in dumpsrc dumpc dumpp; do privileges "$db"; done
say "row-level security for a table owner that is not a superuser"
# Database forcedb: table owned by stress_owner with an RLS policy id <= 10.
# The owner bypasses RLS unless FORCE ROW LEVEL SECURITY.
createdb forcedb && DB=forcedb q "CREATE EXTENSION pgmotion" \
  "DO \$\$ BEGIN CREATE ROLE stress_owner; EXCEPTION WHEN duplicate_object THEN NULL; END \$\$" \
  "CREATE TABLE owned (id bigint PRIMARY KEY, poses pose[])" \
  "INSERT INTO owned SELECT g, ARRAY(SELECT ((g * 7919 + h * 104729 + (h / 5) * 15485863) % 549755813888)::bigint::pose FROM generate_series(1, 25) h) FROM generate_series(1, 40) g" \
  "ALTER TABLE owned OWNER TO stress_owner" \
  "CREATE INDEX owned_motion ON owned USING vocabtree (poses)" \
  "ALTER TABLE owned ENABLE ROW LEVEL SECURITY" \
  "CREATE POLICY small_ids ON owned USING (id <= 10)" >/dev/null || bad "forcedb setup"
FQ="SELECT count(*) || ' rows, max id ' || coalesce(max(clip_id), 0) FROM motion_similar((SELECT poses FROM owned WHERE id = 3), 'owned_motion')"
check "forcedb: the owner without FORCE ROW LEVEL SECURITY sees every clip" "$(DB=forcedb q "SET ROLE stress_owner" "$FQ" 2>&1)" "40 rows, max id 40"
DB=forcedb q "ALTER TABLE owned FORCE ROW LEVEL SECURITY" >/dev/null
check "forcedb: the owner with FORCE ROW LEVEL SECURITY sees only the policy's clips" "$(DB=forcedb q "SET ROLE stress_owner" "$FQ" 2>&1)" "10 rows, max id 10"
check "forcedb: a superuser still sees every clip" "$(DB=forcedb q "$FQ" 2>&1)" "40 rows, max id 40"

check_server_log "server log: no PANIC, assertion or crash" 0
finish
