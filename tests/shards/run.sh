#!/usr/bin/env bash
# One library over three partitions and over three postgres_fdw shards
# (issue 16): the merged top k equals one index over every row, built on the
# same vocabulary (ids and scores, as text).
#
# Four private clusters on loopback (scripts/pg-cluster.sh): a coordinator
# (port PGMOTION_SHARDS_PORT or 54360) and three shards (port + 1 .. + 3).
# The coordinator loads the clips (../shared/data's three sources with
# `pgmotion load`, or, without them, the project's synthetic corpus) into
# `allclips`, builds a named vocabulary from them and indexes `allclips` on
# it. Each shard gets the extension, the vocabulary by export/import (bytes
# through the client) and a table `clips` indexed WITH (tree = 'lib'). On
# the coordinator:
#   parts    PARTITION BY HASH (id), three local partitions (index on the parent);
#   sharded  PARTITION BY HASH (id), three postgres_fdw foreign partitions;
# both filled from allclips (the shards through postgres_fdw). For every
# query (clips of each source, by poses and by key), motion_similar's top 10
# and top 100 and motion_score on `parts` and `sharded` equal those of
# `allclips`; again after inserts and deletes through the parent and VACUUM
# on a shard. Then a shard is stopped: the search is an ERROR naming it (no
# ranking), and the same session searches again once the shard is back.
# Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_SHARDS_PORT:-54360}
NAME=shards-coordinator
DB=shards
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
WORK="$RUN/$NAME-work"
DATA=${PGMOTION_SHARDS_DATA:-../shared/data}
source "$ROOT/tests/stress-lib.sh"
NAME=stress-shards

SHARDS=(shards-1 shards-2 shards-3)
cleanup() {
  for s in "${SHARDS[@]}"; do cluster stop "$s" >/dev/null 2>&1; done
  cluster stop shards-coordinator >/dev/null 2>&1
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# on PORT SQL...: q on the cluster listening on PORT.
on() { local p=$1; shift; local n=$((p - PORT)); local name=shards-coordinator; [ $n -gt 0 ] && name=${SHARDS[$((n - 1))]}
  PGHOST="$RUN/$name/sock" PGPORT=$p q "$@"; }

say "setup: coordinator on port $PORT, shards on $((PORT + 1))-$((PORT + 3))"
rm -rf "$WORK"; mkdir -p "$WORK"
cluster destroy shards-coordinator >/dev/null 2>&1
cluster start shards-coordinator "$PORT" || { bad "start the coordinator"; finish; }
for i in 1 2 3; do
  cluster destroy "${SHARDS[$((i - 1))]}" >/dev/null 2>&1
  cluster start "${SHARDS[$((i - 1))]}" "$((PORT + i))" || { bad "start shard $i"; finish; }
done
eval "$(cluster env shards-coordinator "$PORT")"
for p in "$PORT" $((PORT + 1)) $((PORT + 2)) $((PORT + 3)); do
  PGHOST="$RUN/$( [ $p = "$PORT" ] && echo shards-coordinator || echo "${SHARDS[$((p - PORT - 1))]}")/sock" PGPORT=$p \
    psql -X -q -d postgres -c "CREATE DATABASE $DB" >/dev/null || { bad "create database on port $p"; finish; }
  on "$p" "CREATE EXTENSION pgmotion" || { bad "CREATE EXTENSION pgmotion on port $p"; finish; }
done

cargo build -q --release -p pgmotion-cli
PGM=${CARGO_TARGET_DIR:-target}/release/pgmotion
URL="host=$PGHOST port=$PORT user=$PGUSER dbname=$DB"
if [ -f "$DATA/hdm05-train/labels.csv" ] && [ -f "$DATA/bandai-namco-1/labels.csv" ]; then
  for d in hdm05-train bandai-namco-1 cmu-iclone-subset; do
    [ -f "$DATA/$d/labels.csv" ] || continue
    "$PGM" load --quiet --db "$URL" --table allclips "$DATA/$d/labels.csv" >"$WORK/load-$d.log" 2>&1 \
      || { bad "pgmotion load $d: $(tail -3 "$WORK/load-$d.log")"; finish; }
  done
  source_note="../shared/data"
else
  # The project's own corpus: synthetic BVH clips (`pgmotion synth`).
  "$PGM" synth --out "$WORK/synth" --seed 5 --per-action 20 >/dev/null 2>&1 || { bad "pgmotion synth"; finish; }
  "$PGM" load --quiet --db "$URL" --table allclips "$WORK/synth" >"$WORK/load.log" 2>&1 || { bad "pgmotion load synthetic"; finish; }
  source_note="the synthetic corpus"
fi
check "clips loaded from $source_note" "$(on "$PORT" "SELECT count(*) > 100 FROM allclips")" "t"

on "$PORT" "SELECT motion_tree_build('lib', 'SELECT poses FROM allclips')" >/dev/null || { bad "motion_tree_build"; finish; }
on "$PORT" "CREATE INDEX allclips_motion ON allclips USING vocabtree (poses) WITH (tree = 'lib')" || { bad "index allclips"; finish; }
on "$PORT" "SELECT encode(motion_tree_export('lib'), 'hex')" >"$WORK/lib.hex" || { bad "export the vocabulary"; finish; }
COLUMNS="id bigint, name text, label text, source_path text, frame_rate double precision, frame_count integer, poses pose[]"
for i in 1 2 3; do
  p=$((PORT + i))
  # The vocabulary's bytes through the client (stdin: no argument-size limit).
  { printf "SELECT motion_tree_import('lib', decode('"; cat "$WORK/lib.hex"; printf "', 'hex'));\n"; } |
    PGHOST="$RUN/${SHARDS[$((i - 1))]}/sock" PGPORT=$p psql -X -q -v ON_ERROR_STOP=1 -d "$DB" >/dev/null \
    || { bad "import the vocabulary on shard $i"; finish; }
  on "$p" "CREATE TABLE clips ($COLUMNS, PRIMARY KEY (id))" \
    "CREATE INDEX clips_motion ON clips USING vocabtree (poses) WITH (tree = 'lib')" || { bad "table on shard $i"; finish; }
done
lib=$(on "$PORT" "SELECT md5(motion_tree_export('lib')) || ' ' || md5(motion_index_vocabulary('allclips_motion'))")
check "the vocabulary round-trips: every shard holds the coordinator's bytes, and its index that tree" \
  "$(for i in 1 2 3; do on $((PORT + i)) "SELECT md5(motion_tree_export('lib')) || ' ' || md5(motion_index_vocabulary('clips_motion'))"; done | sort -u)" "$lib"

on "$PORT" "CREATE EXTENSION postgres_fdw" "CREATE EXTENSION dblink" \
  "CREATE TABLE parts ($COLUMNS, PRIMARY KEY (id)) PARTITION BY HASH (id)" \
  "CREATE TABLE sharded ($COLUMNS) PARTITION BY HASH (id)" || { bad "coordinator tables"; finish; }
for i in 1 2 3; do
  r=$((i - 1))
  on "$PORT" "CREATE TABLE parts_$i PARTITION OF parts FOR VALUES WITH (MODULUS 3, REMAINDER $r)" \
    "CREATE SERVER shard_$i FOREIGN DATA WRAPPER postgres_fdw OPTIONS (host '127.0.0.1', port '$((PORT + i))', dbname '$DB', batch_size '50')" \
    "CREATE USER MAPPING FOR CURRENT_USER SERVER shard_$i OPTIONS (user '$PGUSER')" \
    "CREATE FOREIGN TABLE sharded_$i PARTITION OF sharded FOR VALUES WITH (MODULUS 3, REMAINDER $r) SERVER shard_$i OPTIONS (table_name 'clips')" \
    || { bad "partition and shard $i"; finish; }
done
on "$PORT" "CREATE INDEX parts_motion ON parts USING vocabtree (poses) WITH (tree = 'lib')" \
  "INSERT INTO parts SELECT * FROM allclips" "INSERT INTO sharded SELECT * FROM allclips" || { bad "fill parts and shards"; finish; }
check "every row is on a shard" "$(on "$PORT" "SELECT (SELECT count(*) FROM sharded) = (SELECT count(*) FROM allclips)")" "t"
check "the shards share the rows" "$(for i in 1 2 3; do on $((PORT + i)) "SELECT count(*) > 0 FROM clips"; done | sort -u)" "t"

# The comparisons, as SQL on the coordinator: a ranking as text; with
# `stats`, allclips scored with those statistics (the reference while the
# two sides' entries of deleted rows differ: an index counts them in N and
# N_i until VACUUM removes them).
on "$PORT" "CREATE FUNCTION ranked(src regclass, q pose[], k int, stats bytea DEFAULT NULL) RETURNS text LANGUAGE sql AS \$\$
  SELECT coalesce(string_agg(clip_id || ':' || score, ' ' ORDER BY n), '') FROM motion_similar(q, src, k => k, statistics => stats) WITH ORDINALITY s(clip_id, score, n) \$\$" \
  "CREATE FUNCTION ranked_key(src regclass, key bigint, k int, stats bytea DEFAULT NULL) RETURNS text LANGUAGE sql AS \$\$
  SELECT coalesce(string_agg(clip_id || ':' || score, ' ' ORDER BY n), '') FROM motion_similar(key, src, k => k, statistics => stats) WITH ORDINALITY s(clip_id, score, n) \$\$" \
  "CREATE FUNCTION located(src regclass, q pose[], st text, counts bytea DEFAULT NULL) RETURNS text LANGUAGE sql AS \$\$
  SELECT coalesce(string_agg(clip_id || ':' || start_frame || '-' || end_frame || ':' || score, ' ' ORDER BY score, clip_id, start_frame), '')
    FROM motion_locate(q, src, k => 20, statistics => st, counts => counts) \$\$" \
  "CREATE FUNCTION tie_text(q text) RETURNS text LANGUAGE plpgsql AS \$f\$
  DECLARE r text;
  BEGIN -- a ranking of (id, s) rows as text: scores (9 digits) in rank order, ids by (score, id) below the
        -- last score (ties come out of a Merge Append in no set order)
    EXECUTE format('WITH r AS (SELECT row_number() OVER () n, id, round(s::numeric, 9) s FROM (%s) x)
      SELECT array_agg(s ORDER BY n)::text || '' '' || coalesce(array_agg(id ORDER BY s, id) FILTER (WHERE s < (SELECT max(s) FROM r)), ''{}'')::text FROM r', q) INTO r;
    RETURN r;
  END \$f\$" \
  "CREATE FUNCTION ordered(src regclass, qid bigint, k int, filter text DEFAULT 'true') RETURNS text LANGUAGE sql AS \$\$
  SELECT tie_text(format('SELECT id, poses <=> (SELECT poses FROM queries WHERE id = %2\$s) s FROM %1\$s WHERE %4\$s
                          ORDER BY poses <=> (SELECT poses FROM queries WHERE id = %2\$s) LIMIT %3\$s', src, qid, k, filter)) \$\$" \
  "CREATE TABLE queries AS SELECT id, poses FROM (SELECT id, poses, row_number() OVER (ORDER BY id) r FROM allclips) a WHERE r % 23 = 1" \
  || { bad "comparison functions"; finish; }
NQ=$(on "$PORT" "SELECT count(*) FROM queries")

# compare LABEL [stats]: every query's top 10, top 100 and by-key ranking,
# and a motion_score, on parts and sharded against allclips (scored, with
# `stats`, under each parent's statistics).
compare() {
  local label=$1 mode=${2:-own} src out ref
  for src in parts sharded; do
    ref=NULL; [ "$mode" = stats ] && ref="motion_index_statistics('$src')"
    out=$(on "$PORT" "SELECT q.id || ' k=' || k FROM queries q, (VALUES (1), (3), (10), (100)) v(k)
                        WHERE ranked('allclips_motion', q.poses, k, $ref) IS DISTINCT FROM ranked('$src', q.poses, k)
                      UNION ALL
                      SELECT q.id || ' by key' FROM queries q
                        WHERE ranked_key('allclips_motion', q.id, 20, $ref) IS DISTINCT FROM ranked_key('$src', q.id, 20)
                      UNION ALL
                      SELECT q.id || ' motion_score' FROM queries q, LATERAL (SELECT poses FROM allclips ORDER BY id LIMIT 1) c
                        WHERE motion_score('allclips_motion', q.poses, c.poses, coalesce($ref, motion_index_statistics('allclips_motion')))
                              IS DISTINCT FROM motion_score('$src', q.poses, c.poses)" 2>&1)
    check_empty "$label: $src ranks as one index over all rows ($NQ queries; top 1, 3, 10, 100, by key, motion_score)" "$out"
  done
  # ORDER BY poses <=> q on the local parent: its motion_similar's ranking;
  # with a filter (no other row counted in N), that of allclips with it.
  out=$(on "$PORT" "SELECT q.id || ' k=' || k FROM queries q, (VALUES (10), (50)) v(k)
                      WHERE ordered('parts', q.id, k) IS DISTINCT FROM
                            tie_text(format('SELECT clip_id AS id, score AS s FROM motion_similar((SELECT poses FROM queries WHERE id = %s), ''parts'', k => %s)', q.id, k))" 2>&1)
  check_empty "$label: ORDER BY poses <=> q on parts ranks as motion_similar on it ($NQ queries; LIMIT 10, 50)" "$out"
  if [ "$mode" = own ]; then
    out=$(on "$PORT" "SELECT q.id FROM queries q WHERE ordered('parts', q.id, 20, 'id % 3 = 0') IS DISTINCT FROM ordered('allclips', q.id, 20, 'id % 3 = 0')" 2>&1)
    check_empty "$label: ORDER BY poses <=> q on parts WHERE id % 3 = 0 ranks as allclips with that filter ($NQ queries, LIMIT 20)" "$out"
  fi
  # motion_locate on each parent: a cut of 6 queries, both statistics (with
  # `stats`, allclips weighed with the parent's counts).
  for src in parts sharded; do
    ref=NULL; [ "$mode" = stats ] && ref="motion_index_statistics('$src', statistics => st)"
    out=$(on "$PORT" "SELECT q.id || ' ' || st FROM (SELECT id, poses FROM queries ORDER BY id LIMIT 6) q, (VALUES ('units'), ('clips')) v(st),
                        LATERAL (SELECT q.poses[1 + cardinality(q.poses) / 4 : cardinality(q.poses) / 2] AS cut) c
                        WHERE located('allclips_motion', c.cut, st, $ref) IS DISTINCT FROM located('$src', c.cut, st)
                          OR located('$src', c.cut, st) = ''" 2>&1)
    check_empty "$label: motion_locate on $src locates as one index over all rows (6 queries, units and clips statistics, k = 20)" "$out"
  done
  out=$(on "$PORT" "SELECT ranked('allclips_motion', poses, 5) FROM queries ORDER BY id LIMIT 1")
  case "$out" in *:0\ *) ok "$label: the reference ranking is not empty (a query finds itself at score 0)" ;;
                 *) bad "$label: the reference ranking looks wrong: $out" ;; esac
}
say "merged rankings, as loaded"
compare "as loaded"
check "ORDER BY poses <=> q on parts: a Merge Append of the 3 partitions' index scans, each ordered with the library" \
  "$(on "$PORT" "EXPLAIN (COSTS OFF) SELECT id FROM parts ORDER BY poses <=> (SELECT poses FROM queries WHERE id = (SELECT min(id) FROM queries)) LIMIT 10" |
     grep -c "Order By: (poses <=> motion_query(\$[0-9]*, 'parts'::regclass))")" "3"
check "as loaded: the summed statistics equal the single index's" \
  "$(on "$PORT" "SELECT motion_index_statistics('sharded') = motion_index_statistics('allclips_motion'), motion_index_statistics('parts') = motion_index_statistics('allclips_motion')")" "t|t"

say "inserts and deletes through the parents, VACUUM on some shards"
# New clips: the first halves of existing ones; deletes of every 11th.
on "$PORT" "CREATE TABLE added AS SELECT id + 1000000 AS id, name || ' (half)' AS name, label, NULL::text AS source_path, frame_rate,
              cardinality(poses) / 2 AS frame_count, poses[1:greatest(1, cardinality(poses) / 2)] AS poses
              FROM allclips WHERE id % 7 = 3" \
  "INSERT INTO allclips OVERRIDING SYSTEM VALUE SELECT * FROM added" "INSERT INTO parts SELECT * FROM added" "INSERT INTO sharded SELECT * FROM added" \
  "DELETE FROM allclips WHERE id % 11 = 5" "DELETE FROM parts WHERE id % 11 = 5" "DELETE FROM sharded WHERE id % 11 = 5" \
  "DELETE FROM queries WHERE id % 11 = 5" "INSERT INTO queries SELECT id, poses FROM added WHERE id % 5 = 0 AND id % 11 <> 5" \
  || bad "inserts and deletes"
NQ=$(on "$PORT" "SELECT count(*) FROM queries")
on $((PORT + 2)) "VACUUM clips" || bad "VACUUM on shard 2"
on "$PORT" "VACUUM allclips" "VACUUM parts_1" || bad "VACUUM on the coordinator"
check "rows inserted and deleted on every side" \
  "$(on "$PORT" "SELECT (SELECT count(*) FROM allclips) = (SELECT count(*) FROM sharded) AND (SELECT count(*) FROM parts) = (SELECT count(*) FROM sharded) AND EXISTS (SELECT FROM sharded WHERE id > 1000000)")" "t"
check "some shards vacuumed: the deleted rows' entries still count where not (N above the rows)" \
  "$(on "$PORT" "SELECT (SELECT clips FROM motion_statistics_info(motion_index_statistics('sharded'))) > (SELECT count(*) FROM sharded)")" "t"
compare "after changes, some shards vacuumed (reference under each parent's statistics)" stats
for i in 1 3; do on $((PORT + i)) "VACUUM clips" || bad "VACUUM on shard $i"; done
on "$PORT" "VACUUM parts_2" "VACUUM parts_3" || bad "VACUUM the other partitions"
compare "after changes, every side vacuumed"
# One session scoring every clip under two statistics in turn (k = 100: no
# pruning; the second counts parts_1's clips twice), against a session
# scoring under the second alone: what a backend keeps of one statistics
# must not serve the other.
S2="motion_statistics_add(motion_index_statistics('parts'), motion_index_statistics('parts_1'))"
alt=$(on "$PORT" "SELECT string_agg(a, '#' ORDER BY id) || ' ' || string_agg(b, '#' ORDER BY id) || ' ' || bool_and(a <> b) FROM (SELECT id,
            ranked('allclips_motion', poses, 100, motion_index_statistics('parts')) a,
            ranked('allclips_motion', poses, 100, $S2) b FROM queries) x")
one=$(on "$PORT" "SELECT string_agg(ranked('allclips_motion', poses, 100, motion_index_statistics('parts')), '#' ORDER BY id) FROM queries")
two=$(on "$PORT" "SELECT string_agg(ranked('allclips_motion', poses, 100, $S2), '#' ORDER BY id) FROM queries")
check "two statistics in turn in one session score as each alone (and differ)" "$([ "$alt" = "$one $two true" ] && echo same || echo "differs: ${alt: -40} / ${two: -40}")" "same"
out=$(PGOPTIONS="-c client_min_messages=debug1" psql -X -A -t -q -d "$DB" -c "SELECT count(*) FROM motion_similar((SELECT poses FROM queries ORDER BY id LIMIT 1), 'parts', k => 1)" 2>&1)
check "a partition searched with the summed statistics prunes in place (debug1 names the path)" \
  "$(echo "$out" | grep -c 'pruned, in place, statistics given')" "3"
check "every side vacuumed: the summed statistics equal the single index's" \
  "$(on "$PORT" "SELECT motion_index_statistics('sharded') = motion_index_statistics('allclips_motion'), motion_index_statistics('parts') = motion_index_statistics('allclips_motion')")" "t|t"

say "a shard down"
cat >"$WORK/down.sql" <<SQL
\\set ON_ERROR_STOP 0
SELECT 'before: ' || (ranked('sharded', (SELECT poses FROM queries ORDER BY id LIMIT 1), 10) = ranked('allclips_motion', (SELECT poses FROM queries ORDER BY id LIMIT 1), 10));
\\! bash $ROOT/scripts/pg-cluster.sh stop ${SHARDS[1]}
SELECT 'down: ' || ranked('sharded', (SELECT poses FROM queries ORDER BY id LIMIT 1), 10);
SELECT 'down, statistics: ' || length(motion_index_statistics('sharded'));
\\! bash $ROOT/scripts/pg-cluster.sh start ${SHARDS[1]} $((PORT + 2))
SELECT 'back: ' || (ranked('sharded', (SELECT poses FROM queries ORDER BY id LIMIT 1), 10) = ranked('allclips_motion', (SELECT poses FROM queries ORDER BY id LIMIT 1), 10));
SQL
out=$(psql -X -A -t -q -d "$DB" -f "$WORK/down.sql" 2>&1)
echo "$out" | sed 's/^/      /' | cut -c1-240
check "before the shard stops, the same session ranks as one index" "$(echo "$out" | grep -c '^before: true')" "1"
check "a shard down: no ranking is returned" "$(echo "$out" | grep -c '^down: ')" "0"
flat=$(echo "$out" | tr '\n' ' ')
check "a shard down: the search and the statistics are ERRORs naming the partition and its server" \
  "$(echo "$flat" | grep -o 'shard "public"."sharded_2" of "sharded" (server "shard_2"' | wc -l)/$(echo "$flat" | grep -o 'no ranking is returned without every shard' | wc -l)" "2/2"
check "the shard back: the same session ranks as one index again" "$(echo "$out" | grep -c '^back: true')" "1"

say "errors"
out=$(on "$PORT" "CREATE TABLE nofdw ($COLUMNS) PARTITION BY HASH (id)" \
  "CREATE TABLE nofdw_1 PARTITION OF nofdw (PRIMARY KEY (id)) FOR VALUES WITH (MODULUS 2, REMAINDER 0)" \
  "CREATE FOREIGN TABLE nofdw_2 PARTITION OF nofdw FOR VALUES WITH (MODULUS 2, REMAINDER 1) SERVER shard_1 OPTIONS (table_name 'no_such_table')" \
  "CREATE INDEX ON nofdw_1 USING vocabtree (poses) WITH (tree = 'lib')" \
  "SELECT * FROM motion_similar((SELECT poses FROM queries LIMIT 1), 'nofdw', k => 3)" 2>&1)
case "$out" in *'shard "public"."nofdw_2"'*'no_such_table'*) ok "a shard without the remote table: an ERROR naming both" ;;
               *) bad "a shard without the remote table: $out" ;; esac
out=$(on "$PORT" "SELECT id FROM sharded ORDER BY poses <=> (SELECT poses FROM queries LIMIT 1) LIMIT 3" 2>&1)
case "$out" in *'<=>: scoring the rows of partitioned table "sharded" one by one would fetch its shards'*'motion_similar(q'*) ok "ORDER BY poses <=> q on shards: an ERROR pointing to motion_similar" ;;
               *) bad "ORDER BY poses <=> q on shards: $out" ;; esac
out=$(on "$PORT" "SELECT count(*) FROM motion_locate((SELECT poses[1:40] FROM queries LIMIT 1), 'allclips_motion', statistics => 'clips',
                                         counts => motion_index_statistics('sharded', statistics => 'units'))" 2>&1)
case "$out" in *'motion_locate: these are unit counts (U, U_i), not clip statistics (N, N_i)'*) ok "motion_locate with counts of the other kind: an ERROR" ;;
               *) bad "motion_locate with counts of the other kind: $out" ;; esac
finish
