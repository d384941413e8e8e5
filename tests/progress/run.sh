#!/usr/bin/env bash
# CREATE INDEX ... USING vocabtree reports its phases in
# pg_stat_progress_create_index: a second session polls while the build
# runs and must see the access method's sub-phases (sampling, clustering,
# populating) by name; at this size the clustering one is long enough to catch,
# and during it a counter: tuples_done of tuples_total build frames that
# have reached their leaf (both above 0 at some poll, done never above
# total, never decreasing). Own cluster "progress" on port 54339.
set -euo pipefail
cd "$(dirname "$0")/../.."
PORT=${PGMOTION_PROGRESS_PORT:-54339}
bash scripts/pg-cluster.sh start progress "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env progress "$PORT")"
trap 'bash scripts/pg-cluster.sh stop progress >/dev/null 2>&1 || true' EXIT
psql -X -q -d postgres -tAc "SELECT 1 FROM pg_database WHERE datname = 'progress'" | grep -q 1 || createdb progress
psql -X -q -d progress -v ON_ERROR_STOP=1 <<'SQL'
SET client_min_messages = warning;
DROP EXTENSION IF EXISTS pgmotion CASCADE;
CREATE EXTENSION pgmotion;
DROP TABLE IF EXISTS clips;
CREATE TABLE clips (id bigint PRIMARY KEY, poses pose[]);
-- 1,500 clips of 200 frames: random walks over poses (one feature flips per frame)
INSERT INTO clips
SELECT c, (SELECT array_agg(p ORDER BY n) FROM (
          SELECT n, ((c * 2654435761) % 549755813888)::bigint::pose #
                    bit_or((1::bigint << ((c * 7 + n * 13 + n * n) % 39)::int)) OVER (ORDER BY n)::pose AS p
          FROM generate_series(1, 200) n) w)
FROM generate_series(1, 1500) c;
SQL
log=$(mktemp)
( psql -X -q -d progress -c "CREATE INDEX clips_motion ON clips USING vocabtree (poses)" ) &
build=$!
phases=""
while kill -0 $build 2>/dev/null; do
  p=$(psql -X -q -d progress -tAc "SELECT phase || '|' || tuples_done || '|' || tuples_total FROM pg_stat_progress_create_index" 2>/dev/null || true)
  [ -n "$p" ] && echo "$p" >> "$log"
  sleep 0.05
done
wait $build
seen=$(cut -d'|' -f1 "$log" | sort -u | tr '\n' ';')
counted=$(grep -c '^building index: clustering|[1-9][0-9]*|[1-9]' "$log" || true)
# during clustering: done <= total, and done never decreases
counter_bad=$(awk -F'|' '$1 == "building index: clustering" { if ($2 + 0 > $3 + 0 || $2 + 0 < last) bad++; last = $2 + 0 } END { print bad + 0 }' "$log")
echo "clustering polls with a counter: $counted (last: $(grep '^building index: clustering' "$log" | tail -1))"
rm -f "$log"
echo "phases seen: $seen"
status=0
# Sampling (the heap scan) and populating (writing ~20 pages) are too quick
# to catch at this size; clustering (affinity propagation) is not.
for want in "building index: clustering"; do
  if [[ "$seen" == *"$want"* ]]; then echo "PASS: saw '$want'"; else echo "FAIL: never saw '$want'"; status=1; fi
done
if [ "$counted" -gt 0 ] && [ "$counter_bad" -eq 0 ]; then echo "PASS: clustering reports tuples_done of tuples_total build frames"
else echo "FAIL: clustering counter: $counted polls with done > 0 and total > 0, $counter_bad out of order"; status=1; fi
check=$(psql -X -q -d progress -tAc "SELECT motion_index_check('clips_motion')")
echo "motion_index_check: $check"
[[ "$check" == ok:* ]] || status=1
exit $status
