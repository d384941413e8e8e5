#!/usr/bin/env bash
# The vocabtree stress suite (issue 5): runs, in order,
#   tests/crash/run.sh        kill -9 during concurrent inserts, recovery
#   tests/replication/run.sh  streaming standby equals the primary
#   tests/concurrency/run.sh  8 writers and 4 readers with VACUUM (pgbench)
#   tests/dump/run.sh         pg_dump/restore, privileges, row-level security
#   tests/shards/run.sh       three partitions and three postgres_fdw shards rank as one index
# each on its own private cluster(s) (ports 54340-54344, 54360-54363), and reports which
# failed. Needs the pgmotion extension installed in the system PostgreSQL
# 15, pg_basebackup and pgbench. Uses ../shared/data when present, else
# synthetic clips (see tests/crash/run.sh). Output of each test goes to the
# terminal and to $PGMOTION_RUN (default /tmp/pgmotion)/stress-logs/NAME.log.
# Exits non-zero when any test failed.
#   tests/stress.sh [crash|replication|concurrency|dump|shards ...]   (default: all)
set -uo pipefail
cd "$(dirname "$0")/.."
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
LOGS="$RUN/stress-logs"
mkdir -p "$LOGS"
tests=("$@"); [ ${#tests[@]} -gt 0 ] || tests=(crash replication concurrency dump shards)
passed=(); failed=()
for t in "${tests[@]}"; do
  [ -x "tests/$t/run.sh" ] || [ -f "tests/$t/run.sh" ] || { echo "no test tests/$t/run.sh" >&2; failed+=("$t(missing)"); continue; }
  printf '\n######## %s ########\n' "$t"
  start=$SECONDS
  bash "tests/$t/run.sh" 2>&1 | tee "$LOGS/$t.log"
  rc=${PIPESTATUS[0]}
  summary=$(grep -E "^stress-[a-z-]+: [0-9]+ passed, [0-9]+ failed" "$LOGS/$t.log" | tail -1)
  if [ "$rc" -eq 0 ]; then passed+=("$t"); r=PASS; else failed+=("$t"); r=FAIL; fi
  echo "$r: $t (exit $rc, $((SECONDS - start)) s; ${summary:-no summary})"
done
printf '\n######## stress suite ########\n'
for t in "${passed[@]}"; do echo "PASS: $t"; done
for t in "${failed[@]}"; do echo "FAIL: $t (log: $LOGS/${t%%(*}.log)"; grep "^FAIL:" "$LOGS/${t%%(*}.log" 2>/dev/null | sed 's/^/      /'; done
echo "${#passed[@]} passed, ${#failed[@]} failed"
[ ${#failed[@]} -eq 0 ]
