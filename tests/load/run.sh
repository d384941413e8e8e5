#!/usr/bin/env bash
# Integration test of `pgmotion load` against a real PostgreSQL 15 with the
# pgmotion extension installed (scripts/install-deps.sh / the extension's
# install). Starts a private cluster (scripts/pg-cluster.sh, name loadtest,
# port 54331 unless PGMOTION_LOAD_PORT says otherwise), then:
#   1. writes the synthetic corpus (`pgmotion synth`) and loads it;
#      checks row count, labels, frame counts, cardinality(poses), and that
#      one clip's poses equal `pgmotion features` output; loads it again and
#      checks that nothing was duplicated;
#   2. bad files: a folder with a good and a broken clip loads the good one,
#      reports the bad one (escaping binary garbage) and exits non-zero;
#      with --keep-going it exits 0; a folder of only bad files fails even
#      with --keep-going;
#   3. a rig whose joint names no rule knows (tests/rigs/custom_names.bvh):
#      refused without a mapping (non-zero exit, nothing loaded, the error
#      names the file and the missing joints), loaded with --mapping
#      tests/rigs/custom_names.mapping.json (its poses equal `pgmotion
#      features --mapping`);
#   4. if ../shared/data/bandai-namco-1/labels.csv exists: loads it and
#      checks the same things.
# Exits non-zero on any failure; prints "N passed, N failed". The cluster
# is stopped at the end (PGMOTION_KEEP_CLUSTER=1 keeps it).
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_LOAD_PORT:-54331}
DB=pgmotion_loadtest
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}

pass=0; fail=0
ok()   { pass=$((pass+1)); echo "ok   - $*"; }
bad()  { fail=$((fail+1)); echo "FAIL - $*"; }
check() { # check DESCRIPTION ACTUAL EXPECTED
  if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi
}
finish() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; exit $?; }

cargo build -q -p pgmotion-cli || { bad "build pgmotion-cli"; finish; }
PGM="$CARGO_TARGET_DIR/debug/pgmotion"

if [ ! -f "$(pg_config --sharedir 2>/dev/null || echo /usr/share/postgresql/15)/extension/pgmotion.control" ] \
   && [ ! -f /usr/share/postgresql/15/extension/pgmotion.control ]; then
  bad "the pgmotion extension is not installed into PostgreSQL (pgmotion.control missing)"; finish
fi
bash scripts/pg-cluster.sh start loadtest "$PORT" || { bad "start cluster"; finish; }
eval "$(bash scripts/pg-cluster.sh env loadtest "$PORT")"
dropdb --if-exists "$DB" >/dev/null 2>&1
createdb "$DB" || { bad "createdb"; finish; }
psql -q -d "$DB" -c "CREATE EXTENSION pgmotion" || { bad "CREATE EXTENSION pgmotion"; finish; }
URL="host=$PGHOST port=$PGPORT user=$PGUSER dbname=$DB"
q() { psql -X -A -t -d "$DB" -c "$1"; }

TMP=$(mktemp -d)
# The cluster is stopped at the end unless PGMOTION_KEEP_CLUSTER=1.
cleanup() {
  rm -rf "$TMP"
  [ "${PGMOTION_KEEP_CLUSTER:-0}" = 1 ] || bash scripts/pg-cluster.sh stop loadtest >/dev/null 2>&1
}
trap cleanup EXIT

# Compares the poses of one row with `pgmotion features` of its file.
same_poses() { # TABLE FILE [--skeleton ASF]
  local table=$1 file=$2; shift 2
  local src; src=$(realpath "$file")
  "$PGM" features --format csv "$@" "$file" | tail -n +2 | cut -d, -f4 >"$TMP/want.txt"
  q "SELECT unnest(poses)::text FROM $table WHERE source_path = '$src'" >"$TMP/got.txt"
  [ -s "$TMP/want.txt" ] && cmp -s "$TMP/want.txt" "$TMP/got.txt"
}

# 1. The synthetic corpus.
"$PGM" synth --out "$TMP/synth" --seed 3 --per-action 4 2>/dev/null || bad "pgmotion synth"
n_clips=$(($(wc -l <"$TMP/synth/labels.csv") - 1))
n_frames=$(tail -n +2 "$TMP/synth/meta.csv" | awk -F, '{s += $10} END {print s}')
if "$PGM" load --quiet --db "$URL" --table synth "$TMP/synth" 2>"$TMP/load1.err"; then ok "load synthetic corpus"; else bad "load synthetic corpus: $(cat "$TMP/load1.err")"; fi
check "synth: one row per clip" "$(q 'SELECT count(*) FROM synth')" "$n_clips"
check "synth: every row labelled" "$(q 'SELECT count(*) FROM synth WHERE label IS NULL')" "0"
check "synth: labels as in labels.csv" \
  "$(q "SELECT string_agg(name || '.bvh,' || label, ' ' ORDER BY name) FROM synth")" \
  "$(tail -n +2 "$TMP/synth/labels.csv" | sort | tr '\n' ' ' | sed 's/ $//')"
check "synth: total frames" "$(q 'SELECT sum(frame_count) FROM synth')" "$n_frames"
check "synth: cardinality(poses) = frame_count" "$(q 'SELECT count(*) FROM synth WHERE cardinality(poses) <> frame_count')" "0"
check "synth: frame counts per clip match meta.csv" \
  "$(q "SELECT string_agg(name || '=' || frame_count || '@' || frame_rate, ' ' ORDER BY name) FROM synth")" \
  "$(tail -n +2 "$TMP/synth/meta.csv" | awk -F, '{sub(/\.bvh$/, "", $1); print $1 "=" $10 "@" $9}' | sort | tr '\n' ' ' | sed 's/ $//')"
for f in walk_000 squat_003 wave_left_002; do
  if same_poses synth "$TMP/synth/$f.bvh"; then ok "synth: poses of $f equal pgmotion features"; else bad "synth: poses of $f differ from pgmotion features"; fi
done
"$PGM" load --quiet --db "$URL" --table synth "$TMP/synth" 2>"$TMP/load2.err" && ok "reload runs" || bad "reload: $(cat "$TMP/load2.err")"
check "synth: reload adds no rows" "$(q 'SELECT count(*) FROM synth')" "$n_clips"
grep -q "skipped $n_clips clips already in synth" "$TMP/load2.err" && ok "reload reports the skipped clips" || bad "reload report: $(cat "$TMP/load2.err")"

# Render: one clip, and a query beside its results. With the vocabtree
# access method installed this goes through the real motion_similar;
# without it, through a stand-in with the documented signature (ranking by
# frame-count difference), so the client side is tested either way.
"$PGM" render "$TMP/synth/jumping_jack_000.bvh" --out "$TMP/jj.png" 2>/dev/null \
  && [ "$(head -c 4 "$TMP/jj.png" | od -An -c | tr -d ' ')" = "211PNG" ] && ok "render a clip to PNG" || bad "render a clip"
if [ "$(q "SELECT count(*) FROM pg_am WHERE amname = 'vocabtree'")" = "1" ]; then
  psql -q -d "$DB" -c "CREATE INDEX synth_motion ON synth USING vocabtree (poses)" && ok "CREATE INDEX … USING vocabtree" || bad "CREATE INDEX … USING vocabtree"
  mode="motion_similar"
else
  psql -q -d "$DB" <<'SQL'
CREATE INDEX synth_motion ON synth (id);
CREATE FUNCTION motion_similar(q pose[], idx regclass) RETURNS TABLE (clip_id bigint, score double precision)
LANGUAGE sql AS $$ SELECT id, abs(cardinality(poses) - cardinality(q))::float8 FROM synth ORDER BY 2, 1 $$;
SQL
  mode="a stand-in motion_similar"
fi
if "$PGM" render --query "$TMP/synth/walk_000.bvh" --db "$URL" --index synth_motion --top 3 --out "$TMP/q.png" 2>"$TMP/q.err" \
   && grep -q "(3 results)" "$TMP/q.err" && [ -s "$TMP/q.png" ]; then
  ok "render --query through $mode"
else
  bad "render --query through $mode: $(cat "$TMP/q.err")"
fi

# 2. Bad files.
mkdir -p "$TMP/mixed/sub" "$TMP/allbad"
cp "$TMP/synth/bow_000.bvh" "$TMP/mixed/good.bvh"
head -c 3000 "$TMP/synth/run_001.bvh" >"$TMP/mixed/sub/truncated.bvh"
printf 'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0.03\n0 0 0 0 nan 0\n' >"$TMP/allbad/nan.bvh"
head -c 4096 /bin/ls >"$TMP/mixed/binary.bvh"
if "$PGM" load --quiet --keep-going --db "$URL" --table mixed "$TMP/mixed" 2>"$TMP/mixed.err"; then ok "--keep-going: a bad file does not stop the load, exit 0"; else bad "--keep-going: mixed folder exited non-zero: $(cat "$TMP/mixed.err")"; fi
check "mixed: the good clip is loaded" "$(q 'SELECT count(*) FROM mixed')" "1"
grep -q "truncated.bvh" "$TMP/mixed.err" && grep -q "binary.bvh" "$TMP/mixed.err" && ok "the bad files are reported" || bad "bad files not reported: $(cat "$TMP/mixed.err")"
grep -q "loaded 1 clip (" "$TMP/mixed.err" && grep -q ", 2 bad files:" "$TMP/mixed.err" && ok "singular and plural in the summary" || bad "summary: $(head -1 "$TMP/mixed.err")"
if ! python3 -c 'import sys; t = open(sys.argv[1], "rb").read().decode("utf-8"); sys.exit(any(ord(c) < 32 and c not in "\n\t" or 127 <= ord(c) < 160 for c in t))' "$TMP/mixed.err" 2>/dev/null; then bad "raw bytes in the report: $(grep -a binary.bvh "$TMP/mixed.err" | cat -v)"; else ok "no raw bytes in the report"; fi
"$PGM" load --quiet --db "$URL" --table mixed2 "$TMP/mixed" 2>"$TMP/mixed2.err" && bad "a bad file without --keep-going exits 0" || ok "a bad file without --keep-going exits non-zero"
grep -q "2 files could not be loaded" "$TMP/mixed2.err" && ok "the exit message counts the bad files" || bad "exit message: $(tail -1 "$TMP/mixed2.err")"
check "mixed2: the good clip is still loaded" "$(q 'SELECT count(*) FROM mixed2')" "1"
"$PGM" load --quiet --keep-going --db "$URL" --table allbad "$TMP/allbad" 2>"$TMP/allbad.err" && bad "a folder of only bad files exits 0" || ok "a folder of only bad files exits non-zero (even with --keep-going)"
"$PGM" load --quiet --db "host=127.0.0.1 port=1 dbname=none user=nobody" --table x "$TMP/mixed" 2>"$TMP/conn.err" && bad "loading into a closed port exits 0" || ok "a closed port exits non-zero"
grep -qi "refused" "$TMP/conn.err" && ok "the connection error names its cause" || bad "connection error: $(cat "$TMP/conn.err")"
grep -q "nan.bvh" "$TMP/allbad.err" && ok "its bad file is reported" || bad "not reported: $(cat "$TMP/allbad.err")"
"$PGM" load --dry-run --quiet "$TMP/synth" 2>"$TMP/dry.err" && grep -q "parsed $n_clips clips" "$TMP/dry.err" && ok "--dry-run parses without a database" || bad "--dry-run: $(cat "$TMP/dry.err")"

# 3. A rig that needs a mapping: refused without one, loaded with it.
mkdir -p "$TMP/custom"
cp "$ROOT/tests/rigs/custom_names.bvh" "$TMP/custom/"
MAP="$ROOT/tests/rigs/custom_names.mapping.json"
"$PGM" load --quiet --db "$URL" --table custom "$TMP/custom" 2>"$TMP/custom1.err" \
  && bad "a rig no rule knows, without --mapping, exits 0" || ok "a rig no rule knows, without --mapping, exits non-zero"
grep -q "custom_names.bvh" "$TMP/custom1.err" && grep -q "could not find canonical joints" "$TMP/custom1.err" \
  && ok "the refusal names the file and the missing joints" || bad "refusal: $(cat "$TMP/custom1.err")"
check "custom: nothing loaded without the mapping" "$(q 'SELECT count(*) FROM custom')" "0"
if "$PGM" load --quiet --db "$URL" --table custom --mapping "$MAP" "$TMP/custom" 2>"$TMP/custom2.err"; then ok "load --mapping FILE.json"; else bad "load --mapping: $(cat "$TMP/custom2.err")"; fi
check "custom: one row with the mapping" "$(q 'SELECT count(*) FROM custom')" "1"
check "custom: cardinality(poses) = frame_count = 24" "$(q "SELECT cardinality(poses) || ',' || frame_count FROM custom")" "24,24"
if same_poses custom "$TMP/custom/custom_names.bvh" --mapping "$MAP"; then ok "custom: poses equal pgmotion features --mapping"; else bad "custom: poses differ from pgmotion features --mapping"; fi

# 4. Real data, when present.
BANDAI="$ROOT/../shared/data/bandai-namco-1/labels.csv"
if [ -f "$BANDAI" ]; then
  n=$(tail -n +2 "$BANDAI" | grep -c .)
  if "$PGM" load --quiet --db "$URL" --table bandai "$BANDAI" 2>"$TMP/bandai.err"; then ok "load bandai-namco-1"; else bad "load bandai-namco-1: $(cat "$TMP/bandai.err")"; fi
  check "bandai: one row per labels.csv entry" "$(q 'SELECT count(*) FROM bandai')" "$n"
  check "bandai: cardinality(poses) = frame_count" "$(q 'SELECT count(*) FROM bandai WHERE cardinality(poses) <> frame_count OR frame_count < 1')" "0"
  check "bandai: 30 fps" "$(q "SELECT string_agg(DISTINCT frame_rate::text, ',') FROM bandai")" "30"
  f=$(dirname "$BANDAI")/$(tail -n +2 "$BANDAI" | head -1 | cut -d, -f1)
  want_frames=$(sed -n 's/^Frames:[[:space:]]*\([0-9]*\).*/\1/p' "$f" | head -1)
  check "bandai: frame count of $(basename "$f") as in the file" "$(q "SELECT frame_count FROM bandai WHERE source_path = '$(realpath "$f")'")" "$want_frames"
  if same_poses bandai "$f"; then ok "bandai: poses of $(basename "$f") equal pgmotion features"; else bad "bandai: poses of $(basename "$f") differ"; fi
else
  echo "skip - ../shared/data/bandai-namco-1 not present"
fi
finish
