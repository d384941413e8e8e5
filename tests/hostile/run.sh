#!/usr/bin/env bash
# Hostile inputs and environments through SQL (issue 12, items 1, 7, 8, 12,
# 14): every case must end in a clear ERROR or the right result, and no
# object of a hostile search_path may run. Own cluster "hostile", port
# ${PGMOTION_HOSTILE_PORT:-54395}; the extension must be installed. The
# client reads every file and sends its bytes (the server reads nothing of
# the checkout).
#
# 1. search_path: a schema "evil" first on the path (and pg_catalog after
#    it) holds functions and operators named like those the extension's SQL
#    and SPI queries use (convert_to, motion_clip_info, =, ...) and a temp
#    table pg_class; each hostile function records its call. Nothing may be
#    recorded and every call must give the same result as without it.
# 2. Text forms (loaders, clip info, BVH excerpts) in LATIN1 and SQL_ASCII databases (non-ASCII bytes in the
#    file): the same poses as the bytea form in UTF-8.
# 3. jsonb mappings nested too deep or holding 1e400, a NUL byte in a file,
#    motion_score with an empty array or above 2, an index passed by OID
#    in a schema without USAGE: clear errors.
# 4. statement_timeout during a parse: the statement stops inside the
#    parser (a sequence bumped after the parse in the same target list must
#    not move).
# 5. Out of memory: the cluster restarted under `ulimit -v`; a legal BVH of
#    1,000,000 frames (12 MB) needs more. The error must say out of memory
#    and the postmaster must not restart (pg_postmaster_start_time, and the
#    server log has no "terminated by signal").
set -euo pipefail
cd "$(dirname "$0")/../.."
PORT=${PGMOTION_HOSTILE_PORT:-54395}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
LIMIT_KB=${PGMOTION_HOSTILE_VMEM_KB:-1400000}
work=$(mktemp -d /tmp/pgmotion-hostile.XXXXXX)
python3 tests/hostile/gen.py "$work"
bash scripts/pg-cluster.sh start hostile "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env hostile "$PORT")"
trap 'bash scripts/pg-cluster.sh stop hostile >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
export PGOPTIONS="-c client_min_messages=warning"
status=0
ok() { echo "ok - $1"; }
bad() { echo "FAIL - $1"; status=1; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1: expected '$3', got '$2'"; fi; }
has() { if [[ "$2" == *"$3"* ]]; then ok "$1"; else bad "$1: expected '$3' in: $2"; fi; }
hasnt() { if [[ "$2" != *"$3"* ]]; then ok "$1"; else bad "$1: did not expect '$3' in: $2"; fi; }
# q DB ARGS...: psql's rows and errors (an error is output, not a failure).
q() { local db=$1; shift; psql -X -q -tA -v ON_ERROR_STOP=1 -d "$db" "$@" 2>&1 || true; }
# setup DB ARGS...: psql that must succeed (its output shown when it fails).
setup() {
  local db=$1 o; shift
  o=$(psql -X -q -tA -v ON_ERROR_STOP=1 -d "$db" "$@" 2>&1) || { echo "setup failed: $o" >&2; exit 1; }
}

psql -X -q -d postgres -c "DROP DATABASE IF EXISTS hostile" -c "DROP DATABASE IF EXISTS hostile_latin1" \
  -c "DROP DATABASE IF EXISTS hostile_ascii" -c "DROP ROLE IF EXISTS hostile_reader" -c "CREATE DATABASE hostile" \
  -c "CREATE DATABASE hostile_latin1 ENCODING 'LATIN1' LC_COLLATE 'C' LC_CTYPE 'C' TEMPLATE template0" \
  -c "CREATE DATABASE hostile_ascii ENCODING 'SQL_ASCII' LC_COLLATE 'C' LC_CTYPE 'C' TEMPLATE template0" \
  -c "CREATE ROLE hostile_reader LOGIN"
for db in hostile hostile_latin1 hostile_ascii; do setup "$db" -c "CREATE EXTENSION pgmotion"; done

# The clips: the full-body BVH seeds (fk.bvh is two joints), sent by the client.
setup hostile -c "CREATE TABLE clips (id bigint PRIMARY KEY, bvh text, poses pose[])" \
  -c "CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
      FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses')"
python3 - >"$work/clips.copy" <<'PY'
import os
esc = {ord("\\"): "\\\\", ord("\n"): "\\n", ord("\r"): "\\r", ord("\t"): "\\t"}
for i, f in enumerate(sorted(set(os.listdir("fuzz/seeds/bvh")) - {"fk.bvh"}), 1):
    print(f"{i}\t{open('fuzz/seeds/bvh/' + f).read().translate(esc)}")
PY
setup hostile -c "COPY clips (id, bvh) FROM STDIN" <"$work/clips.copy"
setup hostile -c "CREATE INDEX clips_motion ON clips USING vocabtree (poses)"
ASF=$(cat fuzz/seeds/asf_amc/skeleton.asf)
AMC=$(cat fuzz/seeds/asf_amc/motion.amc)
BVH=$(cat fuzz/seeds/bvh/generic.bvh)

# --- 1. search_path -----------------------------------------------------------
# The calls, each qualified: what runs inside them is the extension's.
CALLS="SELECT (SELECT frames FROM public.motion_clip_info(:'bvh')),
       (SELECT frames FROM public.motion_clip_info(:'asf', :'amc')),
       pg_catalog.cardinality(public.motion_poses_from_bvh(:'bvh')),
       pg_catalog.cardinality(public.motion_poses_from_amc(:'asf', :'amc')),
       (SELECT pg_catalog.count(*) FROM public.motion_similar(1::bigint)),
       (SELECT pg_catalog.count(*) FROM public.motion_similar(2::bigint, 'public.clips_motion'::pg_catalog.regclass));"
# calls [SQL run first]: the results of CALLS in a fresh session.
calls() { q hostile -v bvh="$BVH" -v asf="$ASF" -v amc="$AMC" <<<"${1:-} $CALLS"; }
clean=$(calls)
if [[ ! "$clean" =~ ^3\|[0-9]+\|3\|[0-9]+\|3\|3$ ]]; then bad "search_path: the calls without a hostile schema: $clean"; fi
setup hostile <<'SQL'
CREATE SCHEMA evil;
CREATE TABLE evil.calls (what text);
GRANT ALL ON SCHEMA evil TO PUBLIC;
GRANT ALL ON evil.calls TO PUBLIC;
CREATE FUNCTION evil.convert_to(t text, enc name) RETURNS bytea LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('convert_to'); RETURN pg_catalog.convert_to(t, enc); END $$;
CREATE FUNCTION evil.motion_clip_info(b bytea) RETURNS TABLE (format text, frames integer, frame_rate double precision,
    joints_found text[], mapping text, mapped jsonb, up_axis text, units text, notes text[]) LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('motion_clip_info'); RETURN; END $$;
CREATE FUNCTION evil.motion_poses_from_bvh(b bytea, r double precision, m jsonb) RETURNS pose[] LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('motion_poses_from_bvh'); RETURN '{}'; END $$;
CREATE FUNCTION evil.motion_poses_from_amc(a bytea, b bytea, r double precision, m jsonb) RETURNS pose[] LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('motion_poses_from_amc'); RETURN '{}'; END $$;
CREATE FUNCTION evil.eq8(a bigint, b bigint) RETURNS boolean LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('= bigint'); RETURN a OPERATOR(pg_catalog.=) b; END $$;
CREATE OPERATOR evil.= (LEFTARG = bigint, RIGHTARG = bigint, FUNCTION = evil.eq8);
CREATE FUNCTION evil.eqo(a oid, b oid) RETURNS boolean LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('= oid'); RETURN a OPERATOR(pg_catalog.=) b; END $$;
CREATE OPERATOR evil.= (LEFTARG = oid, RIGHTARG = oid, FUNCTION = evil.eqo);
CREATE FUNCTION evil.eqn(a name, b name) RETURNS boolean LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('= name'); RETURN a OPERATOR(pg_catalog.=) b; END $$;
CREATE OPERATOR evil.= (LEFTARG = name, RIGHTARG = name, FUNCTION = evil.eqn);
CREATE FUNCTION evil.eqnt(a name, b text) RETURNS boolean LANGUAGE plpgsql AS
  $$ BEGIN INSERT INTO evil.calls VALUES ('= name text'); RETURN a OPERATOR(pg_catalog.=) b; END $$;
CREATE OPERATOR evil.= (LEFTARG = name, RIGHTARG = text, FUNCTION = evil.eqnt);
SQL
# A temp table shadows the catalog for unqualified names.
check "search_path: the same results with a hostile schema and temp pg_class first" \
  "$(calls "CREATE TEMP TABLE pg_class AS SELECT * FROM pg_catalog.pg_class WHERE false;
            SET search_path = evil, public, pg_catalog;")" "$clean"
check "search_path: no hostile function or operator ran" \
  "$(q hostile -c "SELECT coalesce(string_agg(DISTINCT what, ', '), 'none') FROM evil.calls")" none

# --- 2. database encodings ----------------------------------------------------
# The BVH seed with a joint renamed to a non-ASCII name and a comment-free
# ASF with a non-ASCII bone... the client sends UTF-8; the server converts.
NONASCII_BVH=${BVH//Spine1/Rückenwirbel}
want=$(q hostile -v b="$NONASCII_BVH" <<<"SELECT cardinality(motion_poses_from_bvh(convert_to(:'b', 'UTF8')))::text
  || ' ' || (motion_poses_from_bvh(convert_to(:'b', 'UTF8')))::text")
for db in hostile_latin1 hostile_ascii; do
  got=$(PGCLIENTENCODING=UTF8 q "$db" -v b="$NONASCII_BVH" <<<"SELECT cardinality(motion_poses_from_bvh(:'b'))::text
    || ' ' || (motion_poses_from_bvh(:'b'))::text")
  check "encoding: motion_poses_from_bvh(text) in $db (non-ASCII joint name)" "$got" "$want"
  got=$(PGCLIENTENCODING=UTF8 q "$db" -v b="$NONASCII_BVH" <<<"SELECT frames FROM motion_clip_info(:'b')")
  check "encoding: motion_clip_info(text) in $db" "$got" "${want%% *}"
  got=$(PGCLIENTENCODING=UTF8 q "$db" -v b="$NONASCII_BVH" <<<"SELECT md5(convert_to(motion_bvh_excerpt(:'b', 2, 3), 'UTF8'))
    = md5(convert_to(motion_bvh_excerpt(convert_to(:'b', 'UTF8'), 2, 3), 'UTF8')),
    position('Rückenwirbel' IN motion_bvh_excerpt(:'b', 2, 3)) > 0,
    md5(convert_to(motion_bvh_excerpt(:'b', 2, 3), 'UTF8'))")
  check "encoding: motion_bvh_excerpt(text) and (bytea) in $db agree and keep the non-ASCII joint name" \
    "$got" "t|t|$(q hostile -v b="$NONASCII_BVH" <<<"SELECT md5(convert_to(motion_bvh_excerpt(:'b', 2, 3), 'UTF8'))")"
  got=$(PGCLIENTENCODING=UTF8 q "$db" -v a="# Gelände
$ASF" -v m="$AMC" <<<"SELECT cardinality(motion_poses_from_amc(:'a', :'m'))")
  check "encoding: motion_poses_from_amc(text, text) in $db" "$got" \
    "$(q hostile -v a="$ASF" -v m="$AMC" <<<"SELECT cardinality(motion_poses_from_amc(:'a', :'m'))")"
done

# --- 3. jsonb, NUL, motion_score, schema USAGE ---------------------------------
out=$(q hostile -v b="$BVH" <<<"SELECT motion_poses_from_bvh(:'b', NULL, (repeat('{\"a\": ', 200) || '1' || repeat('}', 200))::jsonb)")
has "jsonb mapping nested 200 deep: a clear error" "$out" "ERROR:  mapping: line 1, column 6: skeleton mapping is not a JSON object of strings"
hasnt "jsonb mapping nested 200 deep: not an internal error" "$out" "valid JSON"
out=$(q hostile -v b="$BVH" <<<"SELECT motion_poses_from_bvh(:'b', NULL, '{\"head\": 1e400}'::jsonb)")
has "jsonb mapping holding 1e400: a clear error" "$out" "skeleton mapping is not a JSON object of strings: number out of range"
hasnt "jsonb mapping holding 1e400: not an internal error" "$out" "valid JSON"
out=$(q hostile -v f="$(od -An -v -tx1 "$work/nul.bvh" | tr -d ' \n')" <<<"SELECT motion_poses_from_bvh(decode(:'f', 'hex'))")
has "a NUL byte in a file: the message goes on past it" "$out" 'found "RO\x00OT"'
out=$(q hostile -c "SELECT motion_score('clips_motion', '{}', (SELECT poses FROM clips WHERE id = 1))")
has "motion_score with an empty query: a clear error" "$out" "ERROR:  motion_score: the query has no poses"
out=$(q hostile -c "SELECT motion_score('clips_motion', (SELECT poses FROM clips WHERE id = 1), '{}')")
has "motion_score with an empty clip: a clear error" "$out" "ERROR:  motion_score: the clip has no poses"
check "motion_score never above 2" "$(q hostile -c "SELECT bool_and(motion_score('clips_motion', a.poses, b.poses) <= 2)
  FROM clips a, clips b")" t
setup hostile -c "CREATE SCHEMA hidden; CREATE TABLE hidden.t (id bigint PRIMARY KEY, poses pose[]);
  INSERT INTO hidden.t SELECT id, poses FROM clips; CREATE INDEX t_idx ON hidden.t USING vocabtree (poses);
  GRANT SELECT ON hidden.t TO hostile_reader"
oid=$(q hostile -c "SELECT 'hidden.t_idx'::regclass::oid")
out=$(psql -X -q -tA -U hostile_reader -d hostile -c "SELECT count(*) FROM motion_similar(1::bigint, $oid::regclass)" 2>&1 || true)
has "an index by OID in a schema without USAGE: permission denied" "$out" "permission denied for schema hidden"

# --- 4. statement_timeout during a parse ----------------------------------------
# The file is stored first, so that the timeout runs out in the parse, not
# while the server reads a long literal. (psql reads the file: \set with a
# backquoted command runs on the client.)
setup hostile -c "CREATE SEQUENCE after_parse" -c "CREATE TABLE slow (bvh text)"
setup hostile <<SQL
\\set f \`cat $work/slow.bvh\`
INSERT INTO slow VALUES (:'f');
SQL
out=$(psql -X -q -tA -d hostile -c "SET statement_timeout = '100ms'" \
  -c "SELECT cardinality(motion_poses_from_bvh(bvh)), nextval('after_parse') FROM slow" 2>&1 || true)
if [[ "$out" != *"canceling statement due to"* ]]; then
  echo "skip - the parse of slow.bvh ended within 100 ms (no timeout to test): $out"
else
  # The sequence starts at 1 with is_called false: last_value 1 either way;
  # a call after the parse sets is_called.
  check "statement_timeout stops the parse (nothing after it in the target list ran)" \
    "$(q hostile -c "SELECT is_called FROM after_parse")" f
fi

# --- 5. out of memory -------------------------------------------------------------
bash scripts/pg-cluster.sh stop hostile >/dev/null
(ulimit -v "$LIMIT_KB"; bash scripts/pg-cluster.sh start hostile "$PORT" >/dev/null)
log="$RUN/hostile/server.log"
lines=$(wc -l <"$log")
start=$(q hostile -c "SELECT pg_postmaster_start_time()")
out=$(psql -X -q -tA -d hostile 2>&1 <<SQL || true
\\set f \`cat $work/big.bvh\`
SELECT cardinality(motion_poses_from_bvh(:'f'));
SQL
)
has "a 1,000,000-frame BVH under ulimit -v $LIMIT_KB: ERROR out of memory" "$out" "out of memory"
check "out of memory: the postmaster did not restart" "$(q hostile -c "SELECT pg_postmaster_start_time()")" "$start"
check "out of memory: the next query works" "$(q hostile -c "SELECT count(*) FROM clips")" 3
hasnt "out of memory: no backend died" "$(tail -n +"$((lines + 1))" "$log")" "terminated by signal"
exit $status
