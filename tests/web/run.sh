#!/usr/bin/env bash
# Browser test of `pgmotion serve` against a real PostgreSQL 15 with the
# pgmotion extension installed. Starts a private cluster
# (scripts/pg-cluster.sh, name webtest, port 54380 unless PGMOTION_WEB_PORT
# says otherwise), loads the synthetic corpus (`pgmotion synth`, 3 clips of
# each of the 12 actions) into table `clips` with a metadata column `take`,
# builds the vocabtree index, starts `pgmotion serve` on 127.0.0.1 (a free
# port), then
#   1. HTTP checks with curl: the Host check, the upload size limit, a bad
#      parameter, a filter value that looks like SQL (it is a parameter: no
#      rows, the table intact), the CSV export against psql;
#   2. drives the page in headless Chromium (Debian's chromium, Playwright's
#      playwright-core as pinned in tests/web/package-lock.json; test.mjs):
#      load, filter, query by a clip with results in psql's order and
#      labels, play/pause/scrub/orbit, frames numbered from 1, a result
#      and the trimmed query exported as BVH (against motion_bvh_excerpt),
#      a trimmed query, a shared link keeping its range, "inside takes"
#      (motion_locate: intervals with their frames, highlighted, played
#      alone, exported as their BVH), a dropped BVH (exported as BVH too),
#      a dropped ASF+AMC pair, a bad file and a lone AMC with clear
#      messages.
# The expected results come from psql (motion_similar joined with the
# labels). Screenshots go to $PGMOTION_RUN/web/ (default /tmp/pgmotion/web).
# Exits non-zero on any failure; prints "N passed, N failed". The cluster
# and the server are stopped at the end (PGMOTION_KEEP_CLUSTER=1 keeps the
# cluster).
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_WEB_PORT:-54380}
DB=pgmotion_webtest
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
ART=$RUN/web
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}

pass=0; fail=0
ok()   { pass=$((pass+1)); echo "ok   - $*"; }
bad()  { fail=$((fail+1)); echo "FAIL - $*"; }
check() { # check DESCRIPTION ACTUAL EXPECTED
  if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi
}
finish() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; exit $?; }

[ -x "$CHROMIUM" ] || { bad "$CHROMIUM is missing (apt-get install chromium; scripts/install-deps.sh does it)"; finish; }
command -v node >/dev/null || { bad "node is missing"; finish; }
if [ ! -d tests/web/node_modules/playwright-core ]; then
  (cd tests/web && npm ci --no-audit --no-fund --loglevel=error) || { bad "npm ci in tests/web"; finish; }
fi
cargo build -q -p pgmotion-cli || { bad "build pgmotion-cli"; finish; }
PGM="$CARGO_TARGET_DIR/debug/pgmotion"
[ -f /usr/share/postgresql/15/extension/pgmotion.control ] \
  || { bad "the pgmotion extension is not installed into PostgreSQL (pgmotion.control missing)"; finish; }

TMP=$(mktemp -d)
SERVE_PID=""
cleanup() {
  [ -n "$SERVE_PID" ] && kill "$SERVE_PID" 2>/dev/null && wait "$SERVE_PID" 2>/dev/null
  rm -rf "$TMP"
  [ "${PGMOTION_KEEP_CLUSTER:-0}" = 1 ] || bash scripts/pg-cluster.sh stop webtest >/dev/null 2>&1
}
trap cleanup EXIT

bash scripts/pg-cluster.sh start webtest "$PORT" || { bad "start cluster"; finish; }
eval "$(bash scripts/pg-cluster.sh env webtest "$PORT")"
dropdb --if-exists "$DB" >/dev/null 2>&1
createdb "$DB" || { bad "createdb"; finish; }
psql -q -d "$DB" -c "CREATE EXTENSION pgmotion" || { bad "CREATE EXTENSION pgmotion"; finish; }
URL="host=$PGHOST port=$PGPORT user=$PGUSER dbname=$DB"
q() { psql -X -A -t -v ON_ERROR_STOP=1 -d "$DB" "$@"; }

# The corpus, a metadata column and the index.
"$PGM" synth --out "$TMP/corpus" --seed 5 --per-action 3 2>/dev/null || { bad "pgmotion synth"; finish; }
"$PGM" load --quiet --db "$URL" --table clips "$TMP/corpus" 2>"$TMP/load.err" || { bad "load: $(cat "$TMP/load.err")"; finish; }
q -c "ALTER TABLE clips ADD COLUMN take text; UPDATE clips SET take = 'take-' || (id % 3)" >/dev/null || bad "add take column"
q -c "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" >/dev/null 2>&1 || { bad "CREATE INDEX"; finish; }
n_clips=$(q -c "SELECT count(*) FROM clips")
check "corpus: 36 clips loaded" "$n_clips" "36"

# Files to drop: a BVH of another seed, a broken BVH, the ASF+AMC seed pair.
"$PGM" synth --out "$TMP/drop" --seed 11 --per-action 1 --actions hop 2>/dev/null || bad "synth drop clip"
DROP_BVH=$TMP/drop/hop_000.bvh
head -c 600 "$DROP_BVH" >"$TMP/broken.bvh"
cp fuzz/seeds/asf_amc/skeleton.asf fuzz/seeds/asf_amc/motion.amc "$TMP/"

# Expected results, from psql. Query clip: the first squat; trimmed: frames 6..41 of it (1-based).
QID=$(q -c "SELECT id FROM clips WHERE label = 'squat' ORDER BY name LIMIT 1")
expect() { # [PSQL_META_COMMANDS]: $QUERY is the query argument → JSON [[id, label, score], …] of the top 6
  q <<SQL
${1:-}
SELECT coalesce(json_agg(json_build_array(r.clip_id, c.label, r.score) ORDER BY r.n), '[]')
FROM (SELECT * FROM motion_similar($QUERY, 'clips_motion') WITH ORDINALITY AS o(clip_id, score, n) LIMIT 6) r
JOIN clips c ON c.id = r.clip_id
SQL
}
QUERY="$QID::bigint" expect >"$TMP/by-clip.json" || bad "psql: expected results by clip"
QUERY="(SELECT poses[6:41] FROM clips WHERE id = $QID)" expect >"$TMP/trimmed.json" || bad "psql: expected trimmed results"
QPATH=$(q -c "SELECT source_path FROM clips WHERE id = $QID")
q >"$TMP/trimmed-excerpt.json" <<SQL || bad "psql: motion_bvh_excerpt of the query"
\\set f \`cat $QPATH\`
SELECT to_json(motion_bvh_excerpt(:'f', 6, 41));
SQL
QUERY="motion_poses_from_bvh(:'f')" expect "\\set f \`cat $DROP_BVH\`" >"$TMP/dropped.json" || bad "psql: expected results of the dropped BVH"
QUERY="motion_poses_from_amc(:'asf', :'amc')" expect "\\set asf \`cat $TMP/skeleton.asf\`
\\set amc \`cat $TMP/motion.amc\`" >"$TMP/dropped-amc.json" || bad "psql: expected results of the dropped ASF+AMC"
# motion_locate's intervals (the page's "inside takes"): the whole query
# clip, and frames 6..41 of it, k = 6 as the page's default top.
located() { # QUERY_POSES → JSON [[id, from, to, score], …]
  q -c "SELECT coalesce(json_agg(json_build_array(l.clip_id, l.start_frame, l.end_frame, l.score) ORDER BY l.n), '[]')
        FROM motion_locate($1, 'clips_motion', k => 6) WITH ORDINALITY AS l(clip_id, start_frame, end_frame, score, n)"
}
located "(SELECT poses FROM clips WHERE id = $QID)" >"$TMP/located.json" || bad "psql: expected located intervals"
located "(SELECT poses[6:41] FROM clips WHERE id = $QID)" >"$TMP/located-trimmed.json" || bad "psql: expected located intervals (trimmed)"
q >"$TMP/dropped-excerpt.json" <<SQL || bad "psql: motion_bvh_excerpt of the dropped file"
\\set f \`cat $DROP_BVH\`
SELECT to_json(motion_bvh_excerpt(:'f', 2, 9));
SQL
labels_squat=$(q -c "SELECT count(*) FROM clips WHERE label = 'squat'")
take1=$(q -c "SELECT count(*) FROM clips WHERE take = 'take-1'")

# The server on a free loopback port, with a 1 MiB upload limit.
"$PGM" serve --db "$URL" --table clips --port 0 --columns take --max-upload-mb 1 >"$TMP/serve.out" 2>"$TMP/serve.err" &
SERVE_PID=$!
BASE=""
for _ in $(seq 1 100); do
  BASE=$(sed -n 's|^open \(http://[^ ]*\)/$|\1|p' "$TMP/serve.out")
  [ -n "$BASE" ] && break
  kill -0 "$SERVE_PID" 2>/dev/null || break
  sleep 0.1
done
[ -n "$BASE" ] || { bad "pgmotion serve did not start: $(cat "$TMP/serve.err")"; finish; }
ok "pgmotion serve listens on $BASE"
case "$BASE" in http://127.0.0.1:*) ok "serve binds to loopback by default" ;; *) bad "serve address $BASE is not loopback" ;; esac

# 1. HTTP checks.
code() { curl -s -o "$TMP/body" -w '%{http_code}' "$@"; }
check "GET / is the page" "$(code "$BASE/")" "200"
check "a foreign Host header is refused" "$(code -H 'Host: evil.example' "$BASE/api/info")" "403"
head -c $((1024 * 1024 + 1)) /dev/zero >"$TMP/big.bvh"
check "an upload over --max-upload-mb is refused" "$(code --data-binary @"$TMP/big.bvh" "$BASE/api/upload?name=big.bvh")" "413"
grep -q "over the limit of 1 MiB" "$TMP/body" && ok "the size limit is explained" || bad "413 body: $(cat "$TMP/body")"
check "upload from another origin is refused" \
  "$(code -H 'Origin: http://evil.example' --data-binary @"$DROP_BVH" "$BASE/api/upload?name=x.bvh")" "403"
check "a bad top is a 400" "$(code "$BASE/api/search?clip=$QID&top=abc")" "400"
check "an unknown clip is a 404" "$(code "$BASE/api/motion?clip=999999")" "404"
inj="x' OR 1=1; DROP TABLE clips; --"
check "a filter that looks like SQL is only a value" \
  "$(curl -s -G --data-urlencode "name=$inj" "$BASE/api/clips" | node -e 'let s="";process.stdin.on("data",d=>s+=d).on("end",()=>console.log(JSON.parse(s).total))')" "0"
check "the table is intact" "$(q -c 'SELECT count(*) FROM clips')" "$n_clips"
curl -s "$BASE/api/search?clip=$QID&top=6&format=csv" >"$TMP/export.csv"
check "CSV export equals psql (ids, labels)" \
  "$(tail -n +2 "$TMP/export.csv" | cut -d, -f2,4 | tr '\n' ' ')" \
  "$(node -e 'for (const [i, l] of JSON.parse(require("fs").readFileSync(process.argv[1]))) console.log(`${i},${l}`)' "$TMP/by-clip.json" | tr '\n' ' ')"
check "CSV header" "$(head -1 "$TMP/export.csv")" "rank,clip_id,name,label,score,take"
check "frame 0 is refused: frames are numbered from 1" "$(code "$BASE/api/search?clip=$QID&from=0&to=5")" "400"
grep -q "start at 1" "$TMP/body" && ok "the 1-based numbering is explained" || bad "from=0 body: $(cat "$TMP/body")"
check "an excerpt past the end is a 400" "$(code "$BASE/api/excerpt?clip=$QID&from=1&to=999999")" "400"
check "an excerpt of an unknown clip is a 404" "$(code "$BASE/api/excerpt?clip=999999")" "404"
check "an excerpt of frames 6-41 is 36 frames" "$(curl -s "$BASE/api/excerpt?clip=$QID&from=6&to=41" | sed -n 's/^Frames:[[:space:]]*//p')" "36"

# locate=1: motion_locate's intervals, with their frames, in its order.
json_rows() { node -e 'let s="";process.stdin.on("data",d=>s+=d).on("end",()=>{const r=JSON.parse(s);console.log(JSON.stringify(r.results?r.results.map(x=>[x.id,x.from,x.to]):r.map(x=>[x[0],x[1],x[2]])))})'; }
check "locate=1: motion_locate's intervals (ids and frames)" \
  "$(curl -s "$BASE/api/search?clip=$QID&top=6&locate=1" | json_rows)" "$(json_rows <"$TMP/located.json")"
check "locate=1 on frames 6-41: motion_locate's intervals of the trimmed query" \
  "$(curl -s "$BASE/api/search?clip=$QID&from=6&to=41&top=6&locate=1" | json_rows)" "$(json_rows <"$TMP/located-trimmed.json")"
check "locate=2 is a 400" "$(code "$BASE/api/search?clip=$QID&locate=2")" "400"
curl -s "$BASE/api/search?clip=$QID&top=6&locate=1&format=csv" >"$TMP/located.csv"
check "located CSV header: the frames of each interval" "$(head -1 "$TMP/located.csv")" "rank,clip_id,name,label,score,from,to,take"
# A dropped BVH exports as a BVH excerpt, as motion_bvh_excerpt cuts it.
up=$(curl -s -H "Origin: $BASE" --data-binary @"$DROP_BVH" "$BASE/api/upload?name=hop_000.bvh" | node -e 'let s="";process.stdin.on("data",d=>s+=d).on("end",()=>console.log(JSON.parse(s).upload))')
curl -s "$BASE/api/excerpt?upload=$up&from=2&to=9" >"$TMP/up-excerpt.bvh"
check "an uploaded BVH's frames 2-9 as a BVH equal motion_bvh_excerpt(file, 2, 9)" \
  "$(md5sum <"$TMP/up-excerpt.bvh")" "$(node -e 'process.stdout.write(JSON.parse(require("fs").readFileSync(process.argv[1])))' "$TMP/dropped-excerpt.json" | md5sum)"
amc_up=$(cat "$TMP/skeleton.asf" "$TMP/motion.amc" | curl -s -H "Origin: $BASE" --data-binary @- "$BASE/api/upload?name=motion.amc&asf=$(stat -c %s "$TMP/skeleton.asf")" \
  | node -e 'let s="";process.stdin.on("data",d=>s+=d).on("end",()=>console.log(JSON.parse(s).upload))')
check "an uploaded ASF+AMC has no BVH excerpt: a 400" "$(code "$BASE/api/excerpt?upload=$amc_up")" "400"
grep -q "only BVH files can be exported" "$TMP/body" && ok "… that says why" || bad "AMC excerpt body: $(cat "$TMP/body")"

# 2. The page in headless Chromium.
mkdir -p "$ART"
node tests/web/test.mjs "$BASE" "$CHROMIUM" "$ART" "$TMP" "$QID" "$n_clips" "$labels_squat" "$take1" "$DROP_BVH" \
  >"$TMP/browser.out" 2>&1
browser_rc=$?
cat "$TMP/browser.out"
pass=$((pass + $(grep -c '^ok   - ' "$TMP/browser.out")))
fail=$((fail + $(grep -c '^FAIL - ' "$TMP/browser.out")))
if [ "$browser_rc" -ne 0 ] && ! grep -q '^FAIL - ' "$TMP/browser.out"; then bad "the browser test exited with $browser_rc"; fi
kill -0 "$SERVE_PID" 2>/dev/null && ok "the server survived everything" || bad "the server died: $(tail -5 "$TMP/serve.err")"
echo "screenshots: $ART"
finish
