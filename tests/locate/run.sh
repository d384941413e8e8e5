#!/usr/bin/env bash
# motion_locate across sessions (issue 13): the backend keeps its tables
# per index snapshot, and each search masks the rows its snapshot does not
# see. Two sessions of a private cluster "locate" (port
# ${PGMOTION_LOCATE_TEST_PORT:-54395}; PGBIN and PGMOTION_RUN as in
# scripts/pg-cluster.sh; the extension must be installed there):
#   * B's warm search does not return A's uncommitted insert (an exact copy
#     of the best take, which would tie at score 0), A's own search does;
#   * a REPEATABLE READ snapshot of B taken before A commits still does not
#     return it, B's next transaction does;
#   * a row A deletes and commits is gone from B's next search.
# Prints "N passed, N failed"; exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/../.."
PORT=${PGMOTION_LOCATE_TEST_PORT:-54395}
DB=pgmotion_locate
pass=0; fail=0
ok()   { pass=$((pass+1)); echo "ok   - $*"; }
bad()  { fail=$((fail+1)); echo "FAIL - $*"; }
check() { if [ "$2" == "$3" ]; then ok "$1"; else bad "$1: got '$2', expected '$3'"; fi; }
finish() { echo "$pass passed, $fail failed"; [ "$fail" -eq 0 ]; exit $?; }
bash scripts/pg-cluster.sh start locate "$PORT" >/dev/null || { bad "start cluster"; finish; }
trap 'bash scripts/pg-cluster.sh stop locate >/dev/null 2>&1 || true' EXIT
eval "$(bash scripts/pg-cluster.sh env locate "$PORT")"
psql -X -q -d postgres -c "DROP DATABASE IF EXISTS $DB" -c "CREATE DATABASE $DB"
q() { psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -tA "$@"; }
q -c "CREATE EXTENSION pgmotion" \
  -c "CREATE TABLE takes (id bigint PRIMARY KEY, poses pose[])" \
  -c "INSERT INTO takes SELECT c, (SELECT array_agg(p ORDER BY n) FROM (
        SELECT n, ((c * 2654435761) % 549755813888)::bigint::pose #
                  bit_or((1::bigint << ((c * 7 + (n / 9) * 13 + (n / 9) * (n / 9)) % 39)::int)) OVER (ORDER BY n)::pose AS p
        FROM generate_series(1, 300) n) w) FROM generate_series(1, 30) c" \
  -c "CREATE INDEX takes_motion ON takes USING vocabtree (poses)" \
  -c "CREATE TABLE query AS SELECT poses[100:160] AS poses FROM takes WHERE id = 7" >/dev/null || { bad "table and index"; finish; }
QUERY="(SELECT poses FROM query)"
# The takes of every interval at score 0, in order.
LOC="SELECT string_agg(DISTINCT clip_id::text, ',') FROM motion_locate($QUERY, 'takes_motion', k => 1000) WHERE score = 0;"
best=$(q -c "SELECT clip_id || ':' || score FROM motion_locate($QUERY, 'takes_motion', k => 1)")
check "the excerpt's take is found first, at score 0" "$best" "7:0"

coproc A { psql -X -q -tA -d "$DB" 2>&1; }
coproc B { psql -X -q -tA -d "$DB" 2>&1; }
# Sends SQL to a session and prints its output up to a marker.
say() { # FD_IN FD_OUT SQL
  echo "$3" >&"$1"; echo "SELECT 'sync';" >&"$1"
  local out="" line
  while read -r line <&"$2"; do [ "$line" = sync ] && break; out="$out${out:+ }$line"; done
  echo "$out"
}
before=$(say "${B[1]}" "${B[0]}" "$LOC")
check "B's first search: take 7 alone at score 0" "$before" "7"
say "${A[1]}" "${A[0]}" "BEGIN; INSERT INTO takes SELECT 9000, poses FROM takes WHERE id = 7;" >/dev/null
check "B does not see A's uncommitted copy" "$(say "${B[1]}" "${B[0]}" "$LOC")" "$before"
check "A sees its own copy" "$(say "${A[1]}" "${A[0]}" "$LOC")" "7,9000"
say "${B[1]}" "${B[0]}" "BEGIN ISOLATION LEVEL REPEATABLE READ; SELECT count(*) FROM takes;" >/dev/null
say "${A[1]}" "${A[0]}" "COMMIT;" >/dev/null
check "B's snapshot from before A's commit does not see the copy" "$(say "${B[1]}" "${B[0]}" "$LOC")" "$before"
check "B's next transaction sees it" "$(say "${B[1]}" "${B[0]}" "COMMIT; $LOC")" "7,9000"
say "${A[1]}" "${A[0]}" "DELETE FROM takes WHERE id = 7;" >/dev/null
check "a row A deleted is gone from B's search" "$(say "${B[1]}" "${B[0]}" "$LOC")" "9000"
echo "\\q" >&"${A[1]}"; echo "\\q" >&"${B[1]}"
wait 2>/dev/null
finish
