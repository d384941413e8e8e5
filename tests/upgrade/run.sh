#!/usr/bin/env bash
# Packaging of the extension: upgrades and who may install it.
#
# 1. Upgrades. For every frozen install script sql/versions/pgmotion--V.sql
#    (what release V installed; 0.1.0 is main's script before 0.2.0): copy
#    it into the system extension directory (removed again at exit),
#    CREATE EXTENSION pgmotion VERSION 'V', create a table of clips with a
#    vocabtree index, ALTER EXTENSION pgmotion UPDATE, and check that
#      * the version is the control file's default_version;
#      * the extension's objects (tests/upgrade/catalog.sql: every member
#        object with its definition and comment) equal a fresh install's,
#        else it prints which objects are missing, extra or different
#        (tests/upgrade/compare.py);
#      * the clips, poses and search results are unchanged.
#    The upgrade scripts sql/pgmotion--A--B.sql must have been installed by
#    `cargo pgrx install` (it copies them into the extension directory).
# 2. The control file. A non-superuser who owns the database can or cannot
#    CREATE EXTENSION pgmotion exactly as pgmotion.control says
#    (superuser / trusted); a superuser can. Then, installed, what the
#    README's Privileges section says: a non-superuser creates tables,
#    triggers and vocabtree indexes on them and searches; motion_similar
#    needs SELECT on the table; pg_read_file needs pg_read_server_files.
# Private cluster "upgrade", port ${PGMOTION_UPGRADE_PORT:-54392}. Run as
# root or as the owner of the extension directory. Prints "N passed, N failed".
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_UPGRADE_PORT:-54392}
EXTDIR="$(/usr/bin/pg_config --sharedir)/extension"

pass=0; fail=0
ok()   { pass=$((pass+1)); echo "ok   - $*"; }
bad()  { fail=$((fail+1)); echo "FAIL - $*"; }
check() { if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi; }
finish() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; exit $?; }

control="$EXTDIR/pgmotion.control"
[ -f "$control" ] || { bad "pgmotion.control is not installed in $EXTDIR (cargo pgrx install)"; finish; }
ctl() { sed -n "s/^[[:space:]]*$1[[:space:]]*=[[:space:]]*'\{0,1\}\([^']*\)'\{0,1\}[[:space:]]*$/\1/p" "$control" | head -n 1; }
current=$(ctl default_version)
cargo_version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
check "the installed control file's default_version is Cargo.toml's version" "$current" "$cargo_version"
[ -f "$EXTDIR/pgmotion--$current.sql" ] && ok "pgmotion--$current.sql is installed" || bad "pgmotion--$current.sql is not installed in $EXTDIR"

installed=(); saved=()
tmp=$(mktemp -d /tmp/pgmotion-upgrade.XXXXXX); chmod 755 "$tmp"
cleanup() {
  bash scripts/pg-cluster.sh stop upgrade >/dev/null 2>&1 || true
  for f in "${installed[@]}"; do rm -f "$f"; done
  for v in "${saved[@]}"; do cp -p "$tmp/saved--$v.sql" "$EXTDIR/pgmotion--$v.sql"; done
  rm -rf "$tmp"
}
trap cleanup EXIT

bash scripts/pg-cluster.sh destroy upgrade >/dev/null 2>&1 || true
bash scripts/pg-cluster.sh start upgrade "$PORT" >/dev/null || { bad "start the cluster"; finish; }
eval "$(bash scripts/pg-cluster.sh env upgrade "$PORT")"
q() { local db=$1; shift; local args=(); for s in "$@"; do args+=(-c "$s"); done; psql -X -q -d "$db" -v ON_ERROR_STOP=1 -tA "${args[@]}"; }

# ---------------------------------------------------------------------------
# 1. Upgrades
q postgres "CREATE DATABASE fresh" && q fresh "CREATE EXTENSION pgmotion" || { bad "fresh install"; finish; }
psql -X -q -d fresh -tA -v ON_ERROR_STOP=1 -f tests/upgrade/catalog.sql >"$tmp/fresh.txt" || bad "catalog of the fresh install"
echo "   the fresh $current install has $(cut -f1 "$tmp/fresh.txt" | sort -u | wc -l) member objects"

shopt -s nullglob
frozen=(sql/versions/pgmotion--*.sql)
[ ${#frozen[@]} -gt 0 ] || bad "no frozen install script in sql/versions"
for f in "${frozen[@]}"; do
  v=$(basename "$f" .sql); v=${v#pgmotion--}
  [ "$v" == "$current" ] && { bad "sql/versions/pgmotion--$v.sql is the current version: freeze a version only once it is released"; continue; }
  # Every release adds one upgrade script: there is a path from v to current.
  path=$(q fresh "SELECT path FROM pg_extension_update_paths('pgmotion') WHERE source = '$v' AND target = '$current'")
  [ -n "$path" ] || { bad "no upgrade path from $v to $current: add sql/pgmotion--$v--$current.sql (and cargo pgrx install)"; continue; }
  ok "upgrade path $path"
  # The frozen script, over whatever is there (another build, e.g. cargo pgrx
  # test's, may have left its own); the old file comes back at exit.
  [ -f "$EXTDIR/pgmotion--$v.sql" ] && cp -p "$EXTDIR/pgmotion--$v.sql" "$tmp/saved--$v.sql" && saved+=("$v")
  cp "$f" "$EXTDIR/" && chmod 644 "$EXTDIR/pgmotion--$v.sql" && installed+=("$EXTDIR/pgmotion--$v.sql")
  db="from_${v//./_}"
  q postgres "CREATE DATABASE $db" && q "$db" "CREATE EXTENSION pgmotion VERSION '$v'" || { bad "CREATE EXTENSION pgmotion VERSION '$v'"; continue; }
  check "$v: installed" "$(q "$db" "SELECT extversion FROM pg_extension WHERE extname = 'pgmotion'")" "$v"
  # Clips made under v: 60 clips of 40 frames (random walks over poses), indexed.
  q "$db" "CREATE TABLE clips (id bigint PRIMARY KEY, name text, poses pose[])" \
    "INSERT INTO clips SELECT c, 'clip ' || c, (SELECT array_agg(((c * 2654435761 + n * 40503) % 549755813888)::bigint::pose ORDER BY n) FROM generate_series(1, 40) n) FROM generate_series(1, 60) c" \
    "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" || bad "$v: clips and index"
  query="SELECT string_agg(clip_id || ':' || round(score::numeric, 9), ' ') FROM (SELECT * FROM motion_similar(7::bigint, 'clips_motion') LIMIT 15) s"
  poses="SELECT md5(string_agg(poses::text, ';' ORDER BY id)) FROM clips"
  before=$(q "$db" "$query"); poses_before=$(q "$db" "$poses")
  if out=$(q "$db" "ALTER EXTENSION pgmotion UPDATE" 2>&1); then ok "$v: ALTER EXTENSION pgmotion UPDATE"; else bad "$v: ALTER EXTENSION pgmotion UPDATE: $out"; continue; fi
  check "$v: version after the update" "$(q "$db" "SELECT extversion FROM pg_extension WHERE extname = 'pgmotion'")" "$current"
  psql -X -q -d "$db" -tA -v ON_ERROR_STOP=1 -f tests/upgrade/catalog.sql >"$tmp/$db.txt" || bad "$v: catalog after the update"
  if python3 tests/upgrade/compare.py "$tmp/$db.txt" "$tmp/fresh.txt" "sql/pgmotion--$v--$current.sql" >"$tmp/$db.diff"; then
    ok "$v -> $current: $(tail -n 1 "$tmp/$db.diff")"
  else
    sed 's/^/   /' "$tmp/$db.diff"
    bad "$v -> $current: the upgraded extension differs from a fresh install (above)"
  fi
  check "$v: poses unchanged by the update" "$(q "$db" "$poses")" "$poses_before"
  check "$v: the index answers as before the update" "$(q "$db" "$query")" "$before"
  check "$v: motion_index_check after the update" "$(q "$db" "SELECT motion_index_check('clips_motion') LIKE 'ok%'")" "t"
done

# ---------------------------------------------------------------------------
# 2. Who may install it, and what a non-superuser may do once it is installed
superuser=$(ctl superuser); trusted=$(ctl trusted)
echo "   pgmotion.control: superuser = ${superuser:-(unset: true)}, trusted = ${trusted:-(unset: false)}"
q postgres "CREATE ROLE app LOGIN" "CREATE ROLE reader LOGIN" "CREATE DATABASE appdb OWNER app" || bad "roles"
out=$(psql -X -q -U app -d appdb -v ON_ERROR_STOP=1 -c "CREATE EXTENSION pgmotion" 2>&1); status=$?
if [ "${superuser:-true}" == false ] || [ "${trusted:-false}" == true ]; then
  [ $status -eq 0 ] && ok "a non-superuser database owner can CREATE EXTENSION pgmotion, as the control file says" \
    || bad "the control file lets non-superusers install it, but CREATE EXTENSION failed: $out"
else
  [ $status -ne 0 ] && [[ "$out" == *'permission denied to create extension "pgmotion"'* ]] \
    && ok "a non-superuser database owner cannot CREATE EXTENSION pgmotion (superuser = true): ${out//$'\n'/ }" \
    || bad "the control file says superuser = true, but a non-superuser got: ${out:-success}"
  q appdb "CREATE EXTENSION pgmotion" && ok "a superuser can CREATE EXTENSION pgmotion" || bad "a superuser cannot CREATE EXTENSION pgmotion"
fi
corpus="$tmp/corpus"
cargo run -q --release -p pgmotion-cli -- synth --out "$corpus" --seed 5 --per-action 2 --actions walk,run >/dev/null 2>&1 \
  && chmod -R a+rX "$tmp" || bad "pgmotion synth"
bvh="$corpus/walk_000.bvh"
out=$(psql -X -q -U app -d appdb -v ON_ERROR_STOP=1 -tA -v file="$bvh" <<'SQL' 2>&1
\set bvh `cat :'file'`
CREATE TABLE clips (id bigint PRIMARY KEY, bvh text, poses pose[]);
CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
INSERT INTO clips (id, bvh) VALUES (1, :'bvh'), (2, :'bvh');
CREATE INDEX clips_motion ON clips USING vocabtree (poses);
SELECT count(*) FROM motion_similar(1::bigint);
SQL
)
check "a non-superuser creates a table, the trigger and a vocabtree index, and searches" "$out" "2"
out=$(psql -X -q -U reader -d appdb -tA -c "SELECT count(*) FROM motion_similar(1::bigint, 'clips_motion')" 2>&1)
[[ "$out" == *"permission denied for table clips"* ]] && ok "motion_similar without SELECT on the table: permission denied" || bad "motion_similar without SELECT: $out"
psql -X -q -U app -d appdb -c "GRANT SELECT ON clips TO reader" || bad "GRANT SELECT"
check "motion_similar with SELECT on the table" "$(psql -X -q -U reader -d appdb -tA -c "SELECT count(*) FROM motion_similar(1::bigint, 'clips_motion')" 2>&1)" "2"
read_sql="SELECT cardinality(motion_poses_from_bvh(pg_read_file('$bvh')))"
out=$(psql -X -q -U app -d appdb -tA -c "$read_sql" 2>&1)
[[ "$out" == *"permission denied for function pg_read_file"* ]] && ok "pg_read_file without pg_read_server_files: permission denied" || bad "pg_read_file as a plain user: $out"
q appdb "GRANT pg_read_server_files TO app" || bad "GRANT pg_read_server_files"
out=$(psql -X -q -U app -d appdb -tA -c "$read_sql" 2>&1)
[[ "$out" == *"permission denied for function pg_read_file"* ]] && ok "pg_read_server_files alone is not enough: pg_read_file needs EXECUTE too" || bad "pg_read_file with only pg_read_server_files: $out"
q appdb "GRANT EXECUTE ON FUNCTION pg_read_file(text) TO app" || bad "GRANT EXECUTE ON FUNCTION pg_read_file(text)"
check "pg_read_file with pg_read_server_files and EXECUTE on it" "$(psql -X -q -U app -d appdb -tA -c "$read_sql" 2>&1)" \
  "$(psql -X -q -U app -d appdb -tA -c "SELECT cardinality(poses) FROM clips WHERE id = 1")"
# No member function is SECURITY DEFINER, none reads files or runs SQL as another role.
check "no SECURITY DEFINER function in the extension" "$(q appdb "SELECT count(*) FROM pg_depend d JOIN pg_proc p ON p.oid = d.objid WHERE d.classid = 'pg_proc'::regclass AND d.refclassid = 'pg_extension'::regclass AND d.deptype = 'e' AND p.prosecdef")" "0"
finish
