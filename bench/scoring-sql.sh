#!/usr/bin/env bash
# Thesis and enhanced scoring through SQL, side by side (issue 15): on each
# data set of ../shared/data loaded with its motion cues (pgmotion load
# --cues), one vocabtree index per mode — thesis; enhanced with the fixed
# default; enhanced with the weights learned on all of hdm05-train (the
# heaviest setting: four channels and the alignment) — and for each:
#   index size (pg_relation_size), the first search in a new session,
#   warm p50 / p95 of motion_similar(q, index, k => 20) over every clip of
#   the table as the query (one session, after a first search),
#   warm p50 of the operator ORDER BY poses <=> q LIMIT 20.
# Writes a Markdown table to bench/results/scoring-sql.md (or $1).
# Private cluster "bench-scoring", port ${PGMOTION_SCORING_PORT:-54374}; the
# extension must be installed. Timings are reported, never asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-bench/results/scoring-sql.md}
PORT=${PGMOTION_SCORING_PORT:-54374}
D=../shared/data
cargo build --release -q -p pgmotion-cli
PGM=${CARGO_TARGET_DIR:-target}/release/pgmotion
trap 'bash scripts/pg-cluster.sh stop bench-scoring >/dev/null 2>&1 || true' EXIT
bash scripts/pg-cluster.sh start bench-scoring "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env bench-scoring "$PORT")"
q() { psql -X -q -A -t -v ON_ERROR_STOP=1 -d scoring_bench "$@"; }
dropdb --if-exists scoring_bench >/dev/null 2>&1; createdb scoring_bench
q -c "CREATE EXTENSION pgmotion"
{
  echo "# Thesis and enhanced scoring through SQL: k = 20"
  echo
  echo "Command: \`bash bench/scoring-sql.sh\`, $(date -u '+%Y-%m-%d %H:%M UTC'), git $(git rev-parse --short HEAD)."
  echo "Machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB, $(uname -r); shared with other sessions"
  echo "(load average at start: $(cut -d' ' -f1-3 /proc/loadavg)). PostgreSQL $(q -c 'SHOW server_version')."
  echo "Every clip of the table queries motion_similar(id, index, k => 20) once (warm: one session, after a"
  echo "first search); 'first' is one search in a new session (thesis: reads the index in place; enhanced: reads"
  echo "every clip's row and computes its words). The operator column: ORDER BY poses <=> q LIMIT 20, every 4th clip."
  echo
  echo "| data set | clips | frames | mode | index KB | first search ms | k => 20 p50 ms | p95 ms | <=> LIMIT 20 p50 ms |"
  echo "|---|---:|---:|---|---:|---:|---:|---:|---:|"
} > "$OUT.tmp"
for ds in hdm05-train bandai-namco-1 cmu-iclone-subset; do
  [ -e "$D/$ds/labels.csv" ] || { echo "| $ds | (absent) | | | | | | | |" >> "$OUT.tmp"; continue; }
  tbl=$(echo "$ds" | tr -c 'a-z0-9\n' '_')
  "$PGM" load --quiet --cues --db "host=$PGHOST port=$PGPORT user=$PGUSER dbname=scoring_bench" --table "$tbl" "$D/$ds/labels.csv"
  q -c "VACUUM ANALYZE $tbl"
  read -r clips frames < <(q -F ' ' -c "SELECT count(*), sum(cardinality(poses)) FROM $tbl")
  for mode in "thesis:" "enhanced, default:WITH (scoring = 'enhanced')" \
              "enhanced, hdm05 weights:WITH (scoring = 'enhanced', weights = '1,0.5,0.25,0.5', dtw_weight = 20)"; do
    name=${mode%%:*}; with=${mode#*:}
    q -c "DROP INDEX IF EXISTS ${tbl}_motion" -c "CREATE INDEX ${tbl}_motion ON $tbl USING vocabtree (poses) $with"
    kb=$(q -c "SELECT pg_relation_size('${tbl}_motion') / 1024")
    first=$(q -c "\\timing on" -c "SELECT count(*) FROM motion_similar(1, '${tbl}_motion', k => 20)" | sed -n 's/^Time: \([0-9.]*\) ms.*/\1/p')
    stats=$(q <<SQL
CREATE TEMP TABLE t (how text, ms float8);
DO \$\$
DECLARE t0 timestamptz; qp pose[]; n bigint; r record;
BEGIN
  PERFORM count(*) FROM motion_similar(1, '${tbl}_motion', k => 20);
  FOR r IN SELECT id, poses FROM $tbl ORDER BY id LOOP
    t0 := clock_timestamp();
    SELECT count(*) INTO n FROM motion_similar(r.poses, '${tbl}_motion', k => 20);
    INSERT INTO t VALUES ('k', extract(epoch FROM clock_timestamp() - t0) * 1000);
    IF r.id % 4 = 0 THEN
      t0 := clock_timestamp();
      SELECT count(*) INTO n FROM (SELECT id FROM $tbl ORDER BY poses <=> r.poses LIMIT 20) x;
      INSERT INTO t VALUES ('op', extract(epoch FROM clock_timestamp() - t0) * 1000);
    END IF;
  END LOOP;
END \$\$;
SELECT (SELECT round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 3) FROM t WHERE how = 'k') || ' | ' ||
       (SELECT round(percentile_cont(0.95) WITHIN GROUP (ORDER BY ms)::numeric, 3) FROM t WHERE how = 'k') || ' | ' ||
       (SELECT round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 3) FROM t WHERE how = 'op');
SQL
)
    echo "| $ds | $clips | $frames | $name | $kb | $first | $stats |" >> "$OUT.tmp"
    echo "$ds $name: $kb KB, first $first ms, $stats"
  done
done
mv "$OUT.tmp" "$OUT"
cat "$OUT"
