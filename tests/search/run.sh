#!/usr/bin/env bash
# `pgmotion search` and `pgmotion index` against a live cluster (private
# cluster "search", port ${PGMOTION_SEARCH_PORT:-54393}; the extension must
# be installed into the system PostgreSQL):
#   * `pgmotion index` builds the index and reports its phases from
#     pg_stat_progress_create_index (on a table big enough for the
#     clustering phase to be seen);
#   * search by a file and by a clip key give motion_similar's ranking as
#     SQL gives it, in table, JSON and CSV, with the named columns of the
#     index's table or of another table (--table, --join-on);
#   * errors: no index, several indexes, an unknown key, a binary file as the
#     query (escaped, never raw), a closed port (the cause is named).
# Prints "N passed, N failed"; exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_SEARCH_PORT:-54393}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
DB=pgmotion_search

pass=0; fail=0
ok()   { pass=$((pass+1)); echo "ok   - $*"; }
bad()  { fail=$((fail+1)); echo "FAIL - $*"; }
check() { if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi; }
finish() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; exit $?; }
# True when FILE is not valid UTF-8 or holds control characters other than newline and tab.
raw_bytes() { ! python3 -c 'import sys; t = open(sys.argv[1], "rb").read().decode("utf-8"); sys.exit(any(ord(c) < 32 and c not in "\n\t" or 127 <= ord(c) < 160 for c in t))' "$1" 2>/dev/null; }

cargo build -q --release -p pgmotion-cli || { bad "build pgmotion-cli"; finish; }
PGM="$CARGO_TARGET_DIR/release/pgmotion"
TMP=$(mktemp -d /tmp/pgmotion-search.XXXXXX)
bash scripts/pg-cluster.sh start search "$PORT" >/dev/null || { bad "start cluster"; finish; }
trap 'bash scripts/pg-cluster.sh stop search >/dev/null 2>&1 || true; rm -rf "$TMP"' EXIT
eval "$(bash scripts/pg-cluster.sh env search "$PORT")"
psql -X -q -d postgres -c "DROP DATABASE IF EXISTS $DB" -c "CREATE DATABASE $DB"
URL="host=$PGHOST port=$PORT user=$PGUSER dbname=$DB"
q() { psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -tA "$@"; }

"$PGM" synth --out "$TMP/corpus" --seed 11 --per-action 4 >/dev/null || bad "synth"
"$PGM" load --quiet --db "$URL" --table clips "$TMP/corpus" 2>"$TMP/load.err" || bad "load: $(cat "$TMP/load.err")"
n=$(q -c "SELECT count(*) FROM clips")

# Errors before there is an index.
"$PGM" search --db "$URL" --key 1 2>"$TMP/e1" && bad "search without an index exits 0" \
  || { grep -q "no vocabtree index in the database" "$TMP/e1" && ok "no index: a clear error" || bad "no index: $(cat "$TMP/e1")"; }

# pgmotion index, with its progress lines (not a terminal: one per phase).
if "$PGM" index --db "$URL" --table clips 2>"$TMP/index.err"; then ok "pgmotion index"; else bad "pgmotion index: $(cat "$TMP/index.err")"; fi
grep -q "^built index clips_motion in .* s (" "$TMP/index.err" && ok "index: its summary line" || bad "index summary: $(cat "$TMP/index.err")"
check "index: motion_index_check" "$(q -c "SELECT motion_index_check('clips_motion') LIKE 'ok%'")" "t"

# Big enough for the clustering phase to last a few polls (tests/progress uses 1,500 clips).
q -c "CREATE TABLE big (id bigint PRIMARY KEY, poses pose[])" \
  -c "INSERT INTO big SELECT c, (SELECT array_agg(p ORDER BY n) FROM (
        SELECT n, ((c * 2654435761) % 549755813888)::bigint::pose #
                  bit_or((1::bigint << ((c * 7 + n * 13 + n * n) % 39)::int)) OVER (ORDER BY n)::pose AS p
        FROM generate_series(1, 200) n) w) FROM generate_series(1, 400) c" >/dev/null || bad "table big"
"$PGM" index --db "$URL" --table big 2>"$TMP/big.err" || bad "index big: $(cat "$TMP/big.err")"
sed 's/^/   /' "$TMP/big.err"
grep -Eq "building index: clustering(, [0-9,]+ of [0-9,]+ frames)?, [0-9]+ s" "$TMP/big.err" && ok "index: the clustering phase is shown" || bad "index: no clustering line"
grep -q "^built index big_motion" "$TMP/big.err" && ok "index big: built" || bad "index big: not built"

# Two vocabtree indexes now: --index is needed.
"$PGM" search --db "$URL" --key 1 2>"$TMP/e2" && bad "two indexes without --index exits 0" \
  || { grep -q "several vocabtree indexes over the whole body (big_motion, clips_motion): choose one with --index" "$TMP/e2" && ok "several indexes: a clear error" || bad "several indexes: $(cat "$TMP/e2")"; }
q -c "DROP INDEX big_motion"

# By file: the poses computed by the CLI equal the loaded clip's, so the
# ranking is motion_similar's for that clip's poses.
f="$TMP/corpus/walk_002.bvh"
key=$(q -c "SELECT id FROM clips WHERE name = 'walk_002'")
q -c "COPY (SELECT clip_id, score FROM motion_similar((SELECT poses FROM clips WHERE id = $key)) ORDER BY score, clip_id) TO STDOUT WITH (FORMAT csv)" >"$TMP/sql.csv"
"$PGM" search --db "$URL" "$f" --top 0 --format csv --columns name,label >"$TMP/file.csv" 2>"$TMP/file.err" || bad "search by file: $(cat "$TMP/file.err")"
"$PGM" search --db "$URL" --key "$key" --top 0 --format json --columns name,label >"$TMP/key.json" 2>"$TMP/key.err" || bad "search by key: $(cat "$TMP/key.err")"
q -c "COPY (SELECT id, name, label FROM clips) TO STDOUT WITH (FORMAT csv)" >"$TMP/meta.csv"
out=$(python3 - "$TMP" "$n" <<'PY'
import csv, json, sys
tmp, n = sys.argv[1], int(sys.argv[2])
sql = [(int(a), float(b)) for a, b in csv.reader(open(f"{tmp}/sql.csv"))]
meta = {int(r[0]): (r[1], r[2] or None) for r in csv.reader(open(f"{tmp}/meta.csv"))}
rows = list(csv.DictReader(open(f"{tmp}/file.csv")))
by_key = json.load(open(f"{tmp}/key.json"))
problems = []
if len(sql) != n: problems.append(f"SQL returned {len(sql)} of {n} clips")
if [(int(r["clip_id"]), float(r["score"])) for r in rows] != sql: problems.append("by file: not motion_similar's ranking")
if [int(r["rank"]) for r in rows] != list(range(1, n + 1)): problems.append("by file: ranks")
if [(o["clip_id"], o["score"]) for o in by_key] != sql: problems.append("by key: not motion_similar's ranking")
for r in rows:
    if (r["name"], r["label"] or None) != meta[int(r["clip_id"])]: problems.append(f"by file: columns of {r['clip_id']}")
for o in by_key:
    if (o["name"], o["label"]) != meta[o["clip_id"]]: problems.append(f"by key: columns of {o['clip_id']}")
print("; ".join(problems) or "same")
PY
)
check "search by file (CSV) and by key (JSON) rank as motion_similar does, with the named columns" "$out" "same"

"$PGM" search --db "$URL" --key "$key" --columns name >"$TMP/top.txt" 2>"$TMP/top.err" || bad "table output: $(cat "$TMP/top.err")"
check "table output: a header, a rule and the top 10" "$(wc -l <"$TMP/top.txt" | tr -d ' ')" "12"
check "table output: the header" "$(head -n 1 "$TMP/top.txt" | tr -s ' ')" "rank clip_id score name"
check "table output: the best is the query clip itself" "$(sed -n 3p "$TMP/top.txt" | awk '{print $1, $2, $4}')" "1 $key walk_002"

# --locate with --range: frames 20..60 of the file are located as SQL's
# motion_locate locates the stored clip's poses[20:60]; the best interval
# is the excerpt's own place (score 0), frames 1-based as pose[] subscripts.
q -c "COPY (SELECT clip_id, start_frame, end_frame, score FROM motion_locate((SELECT poses[20:60] FROM clips WHERE id = $key), k => 25)) TO STDOUT WITH (FORMAT csv)" >"$TMP/loc-sql.csv"
"$PGM" search --db "$URL" "$f" --range 20:60 --locate --top 25 --format csv --columns name >"$TMP/loc.csv" 2>"$TMP/loc.err" || bad "search --locate: $(cat "$TMP/loc.err")"
out=$(python3 - "$TMP" "$key" <<'PY'
import csv, sys
tmp, key = sys.argv[1], int(sys.argv[2])
sql = [(int(a), int(b), int(c), float(d)) for a, b, c, d in csv.reader(open(f"{tmp}/loc-sql.csv"))]
rows = list(csv.DictReader(open(f"{tmp}/loc.csv")))
got = [(int(r["clip_id"]), int(r["start_frame"]), int(r["end_frame"]), float(r["score"])) for r in rows]
problems = []
if not sql: problems.append("SQL located nothing")
if got != sql: problems.append(f"not motion_locate's intervals: {got[:3]} vs {sql[:3]}")
if not any(c == key and a <= 60 and b >= 20 and s == 0.0 for c, a, b, s in got): problems.append("the excerpt's own place is missing")
if any(not (21 <= b - a + 1 <= 82) for _, a, b, _ in got): problems.append("an interval outside 0.5..2 times 41 frames")
print("; ".join(problems) or "same")
PY
)
check "search --locate --range: motion_locate's intervals, the excerpt found at its place" "$out" "same"
"$PGM" search --db "$URL" "$f" --range 20:60 --locate --top 3 >"$TMP/loc.txt" 2>/dev/null || bad "search --locate (table)"
check "search --locate: the table shows the frames" "$(head -n 1 "$TMP/loc.txt" | tr -s ' ')" "rank clip_id start_frame end_frame score"
"$PGM" search --db "$URL" "$f" --range 0:5 2>"$TMP/e7" && bad "--range 0:5 exits 0" \
  || { grep -q "expected A:B, frames 1-based" "$TMP/e7" && ok "--range 0:5: a clear error" || bad "--range 0:5: $(cat "$TMP/e7")"; }
"$PGM" search --db "$URL" "$f" --range 1:999999 2>"$TMP/e8" && bad "--range past the end exits 0" \
  || { grep -q "is outside its frames 1.." "$TMP/e8" && ok "--range past the end: a clear error" || bad "--range past the end: $(cat "$TMP/e8")"; }
grep -q "^10 results from clips_motion$" "$TMP/top.err" && ok "table output: the count on stderr" || bad "count line: $(cat "$TMP/top.err")"

# Another table, joined on a named column.
q -c "CREATE TABLE notes (clip bigint, note text)" -c "INSERT INTO notes SELECT id, 'note, \"' || name || '\"' FROM clips WHERE id % 2 = 0"
"$PGM" search --db "$URL" --key "$key" --top 0 --table notes --join-on clip --columns note --format csv >"$TMP/notes.csv" 2>&1 || bad "search --table notes: $(cat "$TMP/notes.csv")"
check "--table/--join-on: one row per clip with a note" "$(($(wc -l <"$TMP/notes.csv") - 1))" "$(q -c "SELECT count(*) FROM notes")"
check "--table/--join-on: the note, CSV-quoted" "$(grep -c '^[0-9]*,[0-9]*,[0-9.e-]*,"note, ""[a-z_0-9]*"""$' "$TMP/notes.csv")" "$(q -c "SELECT count(*) FROM notes")"

# --features: the table's index over a feature set, as motion_similar's
# features => picks it; the table alone still means its whole-body index.
q -c "CREATE INDEX clips_upper ON clips USING vocabtree (poses) WITH (features = 'upper_body')" >/dev/null
q -c "COPY (SELECT clip_id, score FROM motion_similar($key::bigint, 'clips_upper') ORDER BY score, clip_id) TO STDOUT WITH (FORMAT csv)" >"$TMP/upper-sql.csv"
"$PGM" search --db "$URL" --key "$key" --index clips --features upper_body --top 0 --format csv >"$TMP/upper.csv" 2>"$TMP/upper.err" \
  || bad "search --features: $(cat "$TMP/upper.err")"
# same_ranking CLI.csv SQL.csv: the CLI's (clip_id, score) rows are SQL's.
same_ranking() {
  python3 - "$1" "$2" <<'PY'
import csv, sys
cli = [(int(r["clip_id"]), float(r["score"])) for r in csv.DictReader(open(sys.argv[1]))]
sql = [(int(a), float(b)) for a, b in csv.reader(open(sys.argv[2]))]
print("same" if cli == sql and cli else f"{len(cli)} CLI rows vs {len(sql)} SQL rows, first {cli[:2]} vs {sql[:2]}")
PY
}
check "--features upper_body: motion_similar's ranking over clips_upper" "$(same_ranking "$TMP/upper.csv" "$TMP/upper-sql.csv")" same
"$PGM" search --db "$URL" --key "$key" --index clips --features upper_body >/dev/null 2>"$TMP/upper.err" || bad "search --features (table)"
grep -q "^10 results from clips_upper$" "$TMP/upper.err" && ok "--features: the index used is named" || bad "--features: $(cat "$TMP/upper.err")"
"$PGM" search --db "$URL" --key "$key" --top 0 --format csv >"$TMP/whole.csv" 2>/dev/null || bad "search with two indexes on clips"
check "two indexes on the table, no --features: the whole-body one" "$(same_ranking "$TMP/whole.csv" "$TMP/sql.csv")" same
"$PGM" search --db "$URL" --key "$key" --index clips --features legs 2>"$TMP/e9" && bad "--features legs exits 0" \
  || { grep -q "no vocabtree index over features legs among clips_motion, clips_upper" "$TMP/e9" && ok "--features with no such index: a clear error" || bad "--features legs: $(cat "$TMP/e9")"; }
q -c "DROP INDEX clips_upper"

# Errors.
"$PGM" search --db "$URL" --key 999999 2>"$TMP/e3" && bad "an unknown key exits 0" \
  || { grep -q "no clip with key 999999" "$TMP/e3" && ok "unknown key: the server's error" || bad "unknown key: $(cat "$TMP/e3")"; }
head -c 2048 /bin/ls >"$TMP/binary.bvh"
"$PGM" search --db "$URL" "$TMP/binary.bvh" 2>"$TMP/e4" && bad "a binary query file exits 0" || ok "a binary query file exits non-zero"
if raw_bytes "$TMP/e4"; then bad "raw bytes in the error: $(cat -v "$TMP/e4")"; else ok "no raw bytes in the error: $(head -c 160 "$TMP/e4")"; fi
"$PGM" search --db "host=127.0.0.1 port=1 user=x dbname=y" --key 1 2>"$TMP/e5" && bad "a closed port exits 0" \
  || { grep -qi "connecting to 127.0.0.1:1/y: error connecting to server: .*refused" "$TMP/e5" && ok "a closed port: the cause is named" || bad "closed port: $(cat "$TMP/e5")"; }
"$PGM" search --db "$URL" --key "$key" --columns no_such_column 2>"$TMP/e6" && bad "an unknown column exits 0" \
  || { grep -q 'column t.no_such_column does not exist' "$TMP/e6" && ok "unknown column: the server's error" || bad "unknown column: $(cat "$TMP/e6")"; }
finish
