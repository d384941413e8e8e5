# Helpers shared by the stress tests (tests/{crash,replication,concurrency,dump}/run.sh),
# sourced by each after it has set ROOT, NAME, PORT, DB, RUN and WORK.
# shellcheck shell=bash
# --- common helpers (the same block in every tests/*/run.sh of the stress suite)
pass=0; fail=0
ok()  { pass=$((pass+1)); echo "PASS: $*"; }
bad() { fail=$((fail+1)); echo "FAIL: $*"; }
say() { printf "\n== %s (at %ss)\n" "$*" "$SECONDS"; }
check() { # check DESCRIPTION ACTUAL EXPECTED
  if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi
}
# check_empty DESCRIPTION OUTPUT: passes when OUTPUT is empty, else shows its start.
check_empty() {
  if [ -z "$2" ]; then ok "$1"; else bad "$1:"; printf '%s\n' "$2" | head -15 | sed 's/^/      /'; fi
}
finish() {
  echo; echo "$NAME: $pass passed, $fail failed"
  [ "$fail" -eq 0 ] || echo "(server log: $RUN/$NAME/server.log, work files: $WORK)"
  [ "$fail" -eq 0 ]; exit $?
}
cluster() { bash "$ROOT/scripts/pg-cluster.sh" "$@"; }
as_pg() { if [ "$(id -u)" -eq 0 ]; then sudo -u postgres -- "$@"; else "$@"; fi; }
PGBIN=${PGBIN:-$(pg_config --bindir 2>/dev/null || echo /usr/lib/postgresql/15/bin)}
export PATH="$PGBIN:$PATH"
export PGOPTIONS="-c client_min_messages=warning"
# q SQL...: runs each SQL (in database $DB) and prints the rows unaligned,
# without headers; stops at the first error (exit status non-zero).
q() { local a=(); for s in "$@"; do a+=(-c "$s"); done; psql -X -A -t -q -v ON_ERROR_STOP=1 -d "$DB" "${a[@]}"; }

# Loads the source clips into table src(id, name, bvh, poses) of database $1.
load_source() {
  local db=$1 data=${PGMOTION_STRESS_DATA:-$ROOT/../shared/data} src=${PGMOTION_STRESS_SOURCE:-auto} max=${PGMOTION_STRESS_CLIPS:-120}
  local bvhdir="" pgm=""
  psql -X -q -v ON_ERROR_STOP=1 -d "$db" <<'SQL' || return 1
CREATE TABLE src (id int PRIMARY KEY, name text NOT NULL, bvh text, poses pose[]);
CREATE TRIGGER src_poses BEFORE INSERT OR UPDATE ON src
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
-- A random variant of source clip k: a slice of at least 8 frames (the whole
-- clip when shorter), with a few poses changed in one feature.
CREATE FUNCTION stress_variant(k int) RETURNS pose[] LANGUAGE sql VOLATILE AS $$
  SELECT array_agg(CASE WHEN random() < 0.03 THEN p # (1::bigint << floor(random() * 39)::int)::pose ELSE p END ORDER BY o)
  FROM (SELECT poses, cardinality(poses) n FROM src WHERE id = k) s,
       LATERAL (SELECT 1 + floor(random() * s.n / 4)::int lo) a,
       LATERAL (SELECT greatest(8, s.n / 2 + floor(random() * s.n / 4)::int) len) b,
       LATERAL unnest(CASE WHEN s.n <= 8 THEN s.poses ELSE s.poses[a.lo : a.lo + b.len - 1] END) WITH ORDINALITY u(p, o)
$$;
-- Random walks of poses: clips of one "action" start from the same pose.
CREATE FUNCTION stress_walk(start bigint, len int) RETURNS pose[] LANGUAGE plpgsql VOLATILE AS $$
DECLARE p pose := start::pose; r pose[] := '{}';
BEGIN
  FOR i IN 1..len LOOP
    IF random() < 0.25 THEN p := p # (1::bigint << floor(random() * 39)::int)::pose; END IF;
    r := r || p;
  END LOOP;
  RETURN r;
END $$;
SQL
  if [ "$src" = auto ] || [ "$src" = bvh ]; then
    [ -d "$data/bandai-namco-1/bvh" ] && bvhdir=$(realpath "$data/bandai-namco-1/bvh")
    if [ -n "$bvhdir" ]; then src=bvh; elif [ "$src" = bvh ]; then echo "no BVH data under $data" >&2; return 1; else src=auto; fi
  fi
  if [ "$src" = auto ] || [ "$src" = synth ]; then
    for pgm in "${CARGO_TARGET_DIR:-/nonexistent}/release/pgmotion" /tmp/target-stress/release/pgmotion \
               "$ROOT/target/release/pgmotion" "$ROOT/target/debug/pgmotion" ""; do
      [ -n "$pgm" ] && [ -x "$pgm" ] && break
    done
    if [ -n "$pgm" ] && mkdir -p "$WORK/synth" && chmod 755 "$WORK" "$WORK/synth" \
       && "$pgm" synth --out "$WORK/synth" --seed 11 --per-action 10 >/dev/null 2>&1; then
      bvhdir="$WORK/synth"; src=synth
    elif [ "$src" = synth ]; then echo "pgmotion synth is not available" >&2; return 1
    else src=sql; fi
  fi
  if [ "$src" = sql ]; then
    echo "source: $max random walks of poses generated in SQL"
    psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "SELECT setseed(0.42)" -o /dev/null -c "
      INSERT INTO src (id, name, poses)
      SELECT g, 'walk_' || (g % 12) || '_' || g, stress_walk(a.start, 40 + floor(random() * 200)::int)
      FROM generate_series(1, $max) g
      JOIN (SELECT a, floor(random() * 2^39)::bigint start FROM generate_series(0, 11) a) a ON a.a = g % 12" || return 1
  else
    echo "source: $src clips from $bvhdir (at most $max)"
    # The client reads the files and sends their bytes (COPY FROM STDIN): the
    # server process need not be able to read the checkout or ../shared.
    python3 - "$bvhdir" "$max" >"$WORK/src.copy" <<'PY' || return 1
import os, sys
d, limit = sys.argv[1], int(sys.argv[2])
esc = {ord("\\"): "\\\\", ord("\n"): "\\n", ord("\r"): "\\r", ord("\t"): "\\t"}
names = sorted(f for f in os.listdir(d) if f.endswith(".bvh"))[:limit]
for i, f in enumerate(names, 1):
    text = open(os.path.join(d, f), encoding="utf-8").read()
    sys.stdout.write(f"{i}\t{f.translate(esc)}\t{text.translate(esc)}\n")
PY
    psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "COPY src (id, name, bvh) FROM STDIN" <"$WORK/src.copy" || return 1
  fi
  psql -X -q -v ON_ERROR_STOP=1 -d "$db" -c "DELETE FROM src WHERE cardinality(poses) IS NULL OR cardinality(poses) = 0" -c "ANALYZE src" || return 1
  NSRC=$(psql -X -A -t -d "$db" -c "SELECT count(*) FROM src")
  [ "$NSRC" -gt 0 ] && [ "$(psql -X -A -t -d "$db" -c "SELECT max(id) FROM src")" = "$NSRC" ] || { echo "source ids are not 1..n" >&2; return 1; }
  echo "source: $NSRC clips, $(psql -X -A -t -d "$db" -c "SELECT sum(cardinality(poses)) FROM src") frames"
}

# The clips table, its trigger, the check functions (database $1).
create_clips() {
  psql -X -q -v ON_ERROR_STOP=1 -d "$1" <<'SQL'
CREATE TABLE clips (id bigint PRIMARY KEY, name text, bvh text, poses pose[]);
CREATE TRIGGER clips_poses BEFORE INSERT OR UPDATE ON clips
  FOR EACH ROW EXECUTE FUNCTION motion_extract_poses('bvh', 'poses');
-- Rows where a search disagrees with the oracle (motion_score over the
-- table): `via` 'motion_similar' (motion_similar(query, idx)) or '<=>'
-- (SELECT id, poses <=> q FROM clips ORDER BY poses <=> q, an ordered
-- scan of the column's index, sorts off). Scores agree to rounding (1e-9,
-- as the core's fast and reference scorers do), so the ranking is compared
-- the same way: the search returns every row once, each with the oracle's
-- score (within 1e-9), never ranks a clip above one the oracle scores
-- lower by more than 1e-9, and motion_similar's rows are sorted by its own
-- scores on the core's 1e-12 grid then by id (<=> row by row is the
-- score the scan ordered by, which ties do not order by id).
CREATE FUNCTION stress_oracle_diff_via(idx regclass, q pose[], via text) RETURNS SETOF text LANGUAGE sql VOLATILE
  SET enable_sort = off AS $$
  WITH a AS (SELECT s.clip_id, s.score, s.rn FROM motion_similar(q, idx) WITH ORDINALITY s(clip_id, score, rn)
              WHERE via = 'motion_similar'
             UNION ALL
             SELECT x.id, x.s, x.rn FROM (SELECT c.id, c.s, row_number() OVER () rn
                                            FROM (SELECT id, poses <=> q s FROM clips ORDER BY poses <=> q) c) x
              WHERE via = '<=>'),
       b AS (SELECT id, motion_score(idx, q, poses) sc FROM clips),
       j AS (SELECT a.clip_id, a.score, a.rn, b.id, b.sc,
                    count(*) OVER (PARTITION BY a.clip_id) dup,
                    lag(a.clip_id) OVER w prev_id, lag(a.score) OVER w prev_score,
                    max(b.sc) OVER (ORDER BY a.rn ROWS BETWEEN UNBOUNDED PRECEDING AND 1 PRECEDING) max_before
             FROM a FULL JOIN b ON a.clip_id = b.id
             WINDOW w AS (ORDER BY a.rn))
  SELECT CASE
           WHEN clip_id IS NULL THEN 'clip ' || id || ' (oracle ' || sc || ') is missing from ' || via
           WHEN id IS NULL THEN 'rank ' || rn || ': clip ' || clip_id || ' is not a row of the table'
           WHEN clip_id IS NOT NULL AND dup > 1 THEN 'rank ' || rn || ': clip ' || clip_id || ' returned ' || dup || ' times'
           WHEN abs(score - sc) > 1e-9 THEN 'rank ' || rn || ': clip ' || clip_id || ' scored ' || score || ', oracle ' || sc
           WHEN via = 'motion_similar' AND (round(prev_score * 1e12) > round(score * 1e12)
             OR (round(prev_score * 1e12) = round(score * 1e12) AND prev_id > clip_id))
             THEN 'rank ' || rn || ': clip ' || clip_id || ' @ ' || score || ' after clip ' || prev_id || ' @ ' || prev_score || ' (not sorted)'
           ELSE 'rank ' || rn || ': clip ' || clip_id || ' (oracle ' || sc || ') ranked after a clip the oracle scores ' || max_before
         END
  FROM j
  WHERE clip_id IS NULL OR id IS NULL OR dup > 1 OR abs(score - sc) > 1e-9
     OR (via = 'motion_similar' AND (round(prev_score * 1e12) > round(score * 1e12)
         OR (round(prev_score * 1e12) = round(score * 1e12) AND prev_id > clip_id)))
     OR max_before > sc + 1e-9
  ORDER BY coalesce(rn, 0)
$$;
-- Both searches against the oracle, each disagreement prefixed by the search.
CREATE FUNCTION stress_oracle_diff(idx regclass, q pose[]) RETURNS SETOF text LANGUAGE sql VOLATILE AS $$
  SELECT via || ': ' || d FROM unnest(ARRAY['motion_similar', '<=>']) via, stress_oracle_diff_via(idx, q, via) d
$$;
-- Clips of `ids` that motion_similar does not find at score 0 ranked first
-- or tied at 0: by key (by_key) or by their own poses; with the top 3.
CREATE FUNCTION stress_not_self_found(idx regclass, ids bigint[], by_key bool) RETURNS SETOF text LANGUAGE sql VOLATILE AS $$
  WITH r AS (
    SELECT k.id, s.clip_id, s.score, s.rn
    FROM unnest(ids) k(id)
    LEFT JOIN clips c ON c.id = k.id,
    LATERAL (SELECT * FROM motion_similar(k.id, idx) WITH ORDINALITY WHERE by_key
             UNION ALL
             SELECT * FROM motion_similar(c.poses, idx) WITH ORDINALITY WHERE NOT by_key) s(clip_id, score, rn)
  ), w AS (
    SELECT r.*, max(score) OVER (PARTITION BY id ORDER BY rn ROWS BETWEEN UNBOUNDED PRECEDING AND 1 PRECEDING) before FROM r
  )
  SELECT k.id || ': top ' || coalesce((SELECT string_agg(w.clip_id || ' @ ' || w.score, ', ' ORDER BY w.rn) FROM w WHERE w.id = k.id AND w.rn <= 3), 'none')
         || coalesce(' ... own at rank ' || (SELECT w.rn || ' @ ' || w.score FROM w WHERE w.id = k.id AND w.clip_id = k.id), ', own clip not in the results')
  FROM unnest(ids) k(id)
  WHERE NOT EXISTS (SELECT 1 FROM w WHERE w.id = k.id AND w.clip_id = k.id AND abs(w.score) < 1e-9 AND coalesce(w.before, 0) < 1e-9)
$$;
SQL
}

# The server log has no PANIC, assertion failure, WAL consistency failure
# (wal_consistency_checking) or crash but the expected ones.
check_server_log() { # DESCRIPTION EXPECTED_SIGNAL9_CRASHES [LOG]
  local log=${3:-$RUN/$NAME/server.log} n9 other
  n9=$(grep -c "was terminated by signal 9" "$log")
  other=$(grep -E "PANIC|TRAP:|terminated by (signal|exception)|inconsistent page found" "$log" | grep -v "terminated by signal 9:" | head -5)
  if [ -z "$other" ] && [ "$n9" -le "$2" ]; then ok "$1"; else bad "$1: $other (signal-9 terminations: $n9, expected at most $2)"; fi
}
# --- end of common helpers

