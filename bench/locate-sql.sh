#!/usr/bin/env bash
# motion_locate through SQL (issue 13): a 2 s query (240 frames at 120 Hz)
# inside ≈ 2 million frames of takes.
#
#   bash bench/locate-sql.sh [COPIES] [QUERIES] [STEP] [OUT]
#
# Data: `pgmotion takes` assembles hdm05-train's clips (120 Hz; every
# STEP-th frame, default 1) into takes of 8-15 clips, COPIES times with
# different seeds (default 64: 64 × 31,508 frames ≈ 2.02 M frames at STEP
# 1), leaving out actor HDM_dg_; the rows go to the server through the
# client (psql's \copy). STEP 4 (30 Hz) is the in-memory bench's rate
# (bench/locate.sh; then COPIES 254 gives ≈ 2 M frames).
# Queries (QUERIES of each kind, default 20), 2 s each (240 / STEP frames):
#   self      cut from a take (from the middle of a clip of ≥ 240 frames):
#             every copy of the clip holds it, the easy case;
#   held-out  the first 2 s of HDM_dg_'s clips of ≥ 2 s: another
#             actor, not in the takes.
# Measured:
#   * warm p50 / p95 of motion_locate(q, index, k => 10) and k => 50, every
#     query once, in one session after a first search;
#   * the first search in a new session (the backend reads every clip's
#     poses and builds its tables), 3 new sessions, median; and the first
#     search after an INSERT (the index changed: the same rebuild);
#   * the backend's resident memory before and after the first search;
#   * CREATE INDEX time, the index's size, and INSERT throughput into an
#     indexed table (rows/s, frames/s). Locating stores nothing in the
#     index: its size and insert path are the same with and without it.
# Writes Markdown to OUT (default bench/results/locate-sql.md).
# Private cluster "bench-locate" (scripts/pg-cluster.sh), port
# ${PGMOTION_LOCATE_PORT:-54378}, run from a snapshot of the system
# PostgreSQL 15 installation (bench/snapshot.sh), unless PGBIN names
# another installation's binaries (e.g. a private copy the extension was
# installed into with cargo pgrx install --pg-config). Timings are
# reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
COPIES=${1:-64}
NQ=${2:-20}
STEP=${3:-1}
OUT=${4:-bench/results/locate-sql.md}
QF=$((240 / STEP))
PORT=${PGMOTION_LOCATE_PORT:-54378}
D=../shared/data/hdm05-train
[ -e "$D/labels.csv" ] || { echo "note: $D not found, locate-sql bench skipped"; exit 0; }
cargo build --release -q -p pgmotion-cli
PGM=${CARGO_TARGET_DIR:-target}/release/pgmotion
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
if [ -z "${PGBIN:-}" ]; then
  source bench/snapshot.sh
  pg_snapshot bench-locate
fi
SOFILE="$("$PGBIN/pg_config" --pkglibdir)/pgmotion.so"
SONOTE="pgmotion.so sha256 $(sha256sum "$SOFILE" | cut -c1-16), installed $(date -u -r "$SOFILE" '+%F %T UTC')"
TMP=$(mktemp -d /tmp/pgmotion-locate-sql.XXXXXX)
trap 'bash scripts/pg-cluster.sh stop bench-locate >/dev/null 2>&1 || true; rm -rf "$TMP"' EXIT
bash scripts/pg-cluster.sh start bench-locate "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env bench-locate "$PORT")"
DB=locate_bench
q() { psql -X -q -A -t -v ON_ERROR_STOP=1 -d "$DB" "$@"; }
ms() { sed -n 's/^Time: \([0-9.]*\) ms.*/\1/p' | tail -1; }
dropdb --if-exists "$DB" >/dev/null 2>&1; createdb "$DB"
q -c "CREATE EXTENSION pgmotion"
LOAD0=$(cut -d' ' -f1-3 /proc/loadavg)

# The takes, without HDM_dg_ (its clips are the held-out queries).
head -1 "$D/labels.csv" >"$TMP/labels.csv"
grep -v 'HDM_dg_' "$D/labels.csv" | tail -n +2 >>"$TMP/labels.csv"
for s in $(seq 1 "$COPIES"); do
  "$PGM" takes --labels "$TMP/labels.csv" --poses-csv "$D/poses-reference.csv" --take-seed "$s" --frame-step "$STEP" --out "$TMP/t$s" >/dev/null 2>&1
  awk -F, -v s="$s" 'NR > 1 { print s "," $0 }' "$TMP/t$s/takes-poses.csv" >>"$TMP/poses.csv"
  awk -F, -v s="$s" 'NR > 1 { print s "," $0 }' "$TMP/t$s/takes-truth.csv" >>"$TMP/truth.csv"
  rm -rf "$TMP/t$s"
done
q -c "CREATE UNLOGGED TABLE stage (seed int, take text, frame int, pose bigint)" \
  -c "CREATE UNLOGGED TABLE truth (seed int, take text, label text, source text, start_frame int, end_frame int)" \
  -c "\\copy stage FROM '$TMP/poses.csv' CSV" -c "\\copy truth FROM '$TMP/truth.csv' CSV"
rm -f "$TMP/poses.csv" "$TMP/truth.csv"
q -v NQ="$NQ" -v QF="$QF" <<'SQL'
CREATE TABLE takes (id bigint PRIMARY KEY, name text, poses pose[]);
INSERT INTO takes
  SELECT row_number() OVER (ORDER BY seed, take), seed || '/' || take,
         array_agg(pose::pose ORDER BY frame)
    FROM stage GROUP BY seed, take;
-- Self queries: QF frames (2 s) from the middle of a clip of >= QF frames.
CREATE TABLE queries (n serial, kind text, poses pose[]);
INSERT INTO queries (kind, poses)
  SELECT 'self', (SELECT array_agg(k.pose::pose ORDER BY k.frame) FROM stage k
                   WHERE k.seed = t.seed AND k.take = t.take
                     AND k.frame BETWEEN (t.start_frame + t.end_frame) / 2 - :QF / 2 + 1 AND (t.start_frame + t.end_frame) / 2 + :QF / 2)
    FROM truth t
   WHERE t.seed = 1 AND t.end_frame - t.start_frame + 1 >= :QF
   ORDER BY hashtext(t.take || t.start_frame) LIMIT :NQ;
SQL
q -c "CREATE UNLOGGED TABLE ref (file text, frame int, pose bigint, bits text)" \
  -c "\\copy ref FROM '$D/poses-reference.csv' CSV HEADER"
q -v NQ="$NQ" -v STEP="$STEP" <<'SQL'
-- Every STEP-th frame from the first, as pgmotion takes --frame-step keeps them.
DELETE FROM ref WHERE (frame - 1) % :STEP <> 0;
INSERT INTO queries (kind, poses)
  SELECT 'held-out', (SELECT array_agg(r.pose::pose ORDER BY r.frame) FROM ref r WHERE r.file = f.file AND r.frame <= 240)
    FROM (SELECT file FROM ref WHERE file LIKE '%HDM_dg_%' GROUP BY file HAVING count(*) >= 240 / :STEP
           ORDER BY hashtext(file) LIMIT :NQ) f;
DROP TABLE ref; DROP TABLE stage;
SQL
read -r takes frames < <(q -F ' ' -c "SELECT count(*), sum(cardinality(poses)) FROM takes")
read -r nself nheld qlen < <(q -F ' ' -c "SELECT count(*) FILTER (WHERE kind = 'self'), count(*) FILTER (WHERE kind = 'held-out'), min(cardinality(poses)) || '-' || max(cardinality(poses)) FROM queries")
echo "takes: $takes rows, $frames frames; queries: $nself self, $nheld held-out ($qlen frames)"
q -c "VACUUM ANALYZE takes"

# CREATE INDEX, its size.
build_ms=$(q -c "\\timing on" -c "CREATE INDEX takes_motion ON takes USING vocabtree (poses)" | ms)
index_kb=$(q -c "SELECT pg_relation_size('takes_motion') / 1024")
heap_kb=$(q -c "SELECT pg_total_relation_size('takes') / 1024 - pg_relation_size('takes_motion') / 1024 - pg_relation_size('takes_pkey') / 1024")
echo "CREATE INDEX $build_ms ms, index $index_kb KB"

# First search in a new session (3 sessions), and the backend's memory.
firsts=()
for i in 1 2 3; do
  r=$(q <<SQL
\\timing on
SELECT count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = $i), 'takes_motion');
SQL
)
  firsts+=("$(echo "$r" | ms)")
done
first_ms=$(printf '%s\n' "${firsts[@]}" | sort -g | sed -n 2p)
# Memory: one session, RSS (VmRSS, kB) before and after the first search
# (after a motion_similar, which reads the index the same way).
rss() { awk '/^VmRSS/ {print $2}' "/proc/$1/status"; }
coproc PSQL { psql -X -q -A -t -d "$DB" 2>&1; }
echo "SELECT pg_backend_pid();" >&"${PSQL[1]}"; read -r bpid <&"${PSQL[0]}"
# motion_similar first: the index read (shared with it) is not counted.
echo "SELECT count(*) FROM motion_similar((SELECT poses FROM queries WHERE n = 1), 'takes_motion');" >&"${PSQL[1]}"; read -r _ <&"${PSQL[0]}"
rss0=$(rss "$bpid")
echo "SELECT count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = 1), 'takes_motion');" >&"${PSQL[1]}"; read -r _ <&"${PSQL[0]}"
rss1=$(rss "$bpid")
# The backend's CPU time (utime + stime, ms) over every query of a kind at
# a k, in this warm session: a mean less sensitive to the machine's load
# than the wall-clock p50 below.
cpu() { awk -v hz="$(getconf CLK_TCK)" '{ print ($14 + $15) * 1000 / hz }' "/proc/$1/stat"; }
declare -A CPU
for kind in self held-out; do
  for k in 10 50; do
    c0=$(cpu "$bpid")
    echo "DO \$\$ DECLARE r record; c bigint; BEGIN FOR r IN SELECT poses FROM queries WHERE kind = '$kind' LOOP
            SELECT count(*) INTO c FROM motion_locate(r.poses, 'takes_motion', k => $k); END LOOP; END \$\$;
          SELECT count(*) FROM queries WHERE kind = '$kind';" >&"${PSQL[1]}"
    read -r nk <&"${PSQL[0]}"
    c1=$(cpu "$bpid")
    CPU[$kind/$k]=$(awk -v a="$c0" -v b="$c1" -v n="$nk" 'BEGIN { printf "%.1f", (b - a) / n }')
  done
done
echo "\\q" >&"${PSQL[1]}"; wait "$PSQL_PID" 2>/dev/null || true
echo "first search: ${firsts[*]} ms; backend RSS $rss0 -> $rss1 kB"
for g in "${!CPU[@]}"; do echo "CPU $g: ${CPU[$g]} ms/query"; done

# Warm: every query once at k = 10 and k = 50, one session.
warm=$(q <<'SQL'
CREATE TEMP TABLE t (kind text, k int, ms float8, found int);
DO $$
DECLARE t0 timestamptz; cnt bigint; r record; kk int;
BEGIN
  PERFORM count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = 1), 'takes_motion');
  FOREACH kk IN ARRAY ARRAY[10, 50] LOOP
    FOR r IN SELECT kind, poses FROM queries ORDER BY n LOOP
      t0 := clock_timestamp();
      SELECT count(*) INTO cnt FROM motion_locate(r.poses, 'takes_motion', k => kk);
      INSERT INTO t VALUES (r.kind, kk, extract(epoch FROM clock_timestamp() - t0) * 1000, cnt);
    END LOOP;
  END LOOP;
END $$;
SELECT kind || ' | ' || k || ' | ' || count(*) || ' | ' ||
       round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 1) || ' | ' ||
       round(percentile_cont(0.95) WITHIN GROUP (ORDER BY ms)::numeric, 1) || ' | ' || min(found)
  FROM t GROUP BY kind, k ORDER BY kind DESC, k;
SQL
)
echo "$warm"

# The first search after an insert (the index changed: tables rebuilt).
after_insert=$(q <<'SQL'
INSERT INTO takes SELECT 1000000, 'copy', poses FROM takes WHERE id = 1;
SELECT count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = 1), 'takes_motion');
\timing on
SELECT count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = 2), 'takes_motion');
INSERT INTO takes SELECT 1000001, 'copy', poses FROM takes WHERE id = 2;
SELECT count(*) FROM motion_locate((SELECT poses FROM queries WHERE n = 2), 'takes_motion');
SQL
)
warm_one=$(echo "$after_insert" | sed -n 's/^Time: \([0-9.]*\) ms.*/\1/p' | sed -n 1p)
rebuild_ms=$(echo "$after_insert" | sed -n 's/^Time: \([0-9.]*\) ms.*/\1/p' | sed -n 3p)
q -c "DELETE FROM takes WHERE id >= 1000000"

# INSERT throughput into an indexed table: the index built over the first
# tenth of the takes, then the rest inserted in one statement.
n0=$((takes / 10))
q -c "CREATE TABLE ins (id bigint PRIMARY KEY, name text, poses pose[])" \
  -c "INSERT INTO ins SELECT * FROM takes WHERE id <= $n0" \
  -c "CREATE INDEX ins_motion ON ins USING vocabtree (poses)"
read -r nrows nframes < <(q -F ' ' -c "SELECT count(*), sum(cardinality(poses)) FROM takes WHERE id > $n0")
ins_ms=$(q -c "\\timing on" -c "INSERT INTO ins SELECT * FROM takes WHERE id > $n0" | ms)
# The same rows into the table without the index, for the index's share.
q -c "CREATE TABLE ins0 (id bigint PRIMARY KEY, name text, poses pose[])"
ins0_ms=$(q -c "\\timing on" -c "INSERT INTO ins0 SELECT * FROM takes WHERE id > $n0" | ms)
ins_kb=$(q -c "SELECT pg_relation_size('ins_motion') / 1024")
rows_s=$(awk -v n="$nrows" -v t="$ins_ms" 'BEGIN { printf "%.0f", n / (t / 1000) }')
frames_s=$(awk -v n="$nframes" -v t="$ins_ms" 'BEGIN { printf "%.0f", n / (t / 1000) }')
frames0_s=$(awk -v n="$nframes" -v t="$ins0_ms" 'BEGIN { printf "%.0f", n / (t / 1000) }')
echo "insert: $nrows rows ($nframes frames) in $ins_ms ms (no index: $ins0_ms ms)"
LOAD1=$(cut -d' ' -f1-3 /proc/loadavg)

{
  echo "# motion_locate through SQL: a 2 s query inside ≈ 2 M frames of takes"
  echo
  echo "Command: \`bash bench/locate-sql.sh $COPIES $NQ $STEP\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r); shared with other sessions"
  echo "(load average at start: $LOAD0; at the end: $LOAD1). PostgreSQL $(q -c 'SHOW server_version'), shared_buffers $(q -c 'SHOW shared_buffers'),"
  echo "binaries $PGBIN, $SONOTE."
  echo
  if [ "$STEP" = 1 ]; then rate="120 Hz, every frame"; else rate="every ${STEP}th frame: $((120 / STEP)) Hz"; fi
  echo "Data: hdm05-train's clips ($rate) assembled by \`pgmotion takes\` with seeds 1..$COPIES, actor HDM_dg_'s"
  echo "clips removed: **$takes takes, $frames frames** (≈ $(awk -v f="$frames" -v r=$((120 / STEP)) 'BEGIN { printf "%.1f", f / r / 3600 }') hours)."
  echo "Queries: $qlen frames (2 s); *self*: cut from the middle of a clip of seed 1's takes (every copy of the clip holds"
  echo "it); *held-out*: the first 2 s of HDM_dg_'s clips (another actor, in no take). Defaults: unit statistics,"
  echo "lengths 0.75-1.33 × the query."
  echo
  echo "## Search"
  echo
  echo "| queries | k | n | warm p50 ms | warm p95 ms | fewest rows | backend CPU ms / query (mean) |"
  echo "|---|---:|---:|---:|---:|---:|---:|"
  echo "$warm" | while IFS='|' read -r kind k rest; do
    kind=$(echo "$kind" | xargs); k=$(echo "$k" | xargs)
    echo "| $kind | $k |$rest | ${CPU[$kind/$k]} |"
  done
  echo
  echo "* First search in a new session (reads every take's poses, builds the tables): ${firsts[*]} ms"
  echo "  (median **$first_ms ms**); the first search after an INSERT (the index changed): $rebuild_ms ms;"
  echo "  a warm search just before it: $warm_one ms."
  echo "* Backend resident memory after a first motion_similar / after its first motion_locate: $rss0 / $rss1 kB"
  echo "  (+$(( (rss1 - rss0) / 1024 )) MB: the units and tables kept per backend and index, and allocator slack)."
  echo
  echo "## Index size and inserts"
  echo
  echo "| | |"
  echo "|---|---:|"
  echo "| CREATE INDEX over $frames frames | $(awk -v t="$build_ms" 'BEGIN { printf "%.1f s", t / 1000 }') |"
  echo "| index size | $index_kb KB ($(awk -v k="$index_kb" -v f="$frames" 'BEGIN { printf "%.0f", k * 1024 / (f / 1000) }') bytes / 1,000 frames) |"
  echo "| heap + TOAST size | $heap_kb KB |"
  echo "| INSERT of $nrows takes ($nframes frames) into the indexed table | $(awk -v t="$ins_ms" 'BEGIN { printf "%.1f s", t / 1000 }'): **$rows_s rows/s**, $frames_s frames/s |"
  echo "| the same INSERT, no vocabtree index | $(awk -v t="$ins0_ms" 'BEGIN { printf "%.1f s", t / 1000 }'): $frames0_s frames/s |"
  echo "| index size after the inserts | $ins_kb KB |"
  echo
  echo "Locating stores nothing in the index: the units of each take are read from its row and kept in the backend's"
  echo "memory, so the index's size and insert path are the same with and without motion_locate (there is no"
  echo "\"without\" build to measure); the inserts above are the index's ordinary insert throughput."
} >"$OUT"
cat "$OUT"
