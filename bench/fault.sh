#!/usr/bin/env bash
# The fault suite at full scale: 100 kill -9 cycles under writers, deletes,
# VACUUM and searches (tests/fault/run.sh --cycles 100), its figures written
# to bench/results/fault.md. Needs the extension installed; the cluster
# runs from a snapshot of the installation (bench/snapshot.sh), so that a
# reinstall during the run cannot crash it. Takes about 15 minutes.
set -uo pipefail
cd "$(dirname "$0")/.."
CYCLES=${1:-100}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
source bench/snapshot.sh
pg_snapshot fault || exit 1
out=bench/results/fault.md
tmp=$(mktemp)
bash tests/fault/run.sh --cycles "$CYCLES" --report "$tmp" | tee "$tmp.log"
rc=${PIPESTATUS[0]}
{
  echo "# Fault suite (tests/fault/run.sh --cycles $CYCLES)"
  echo
  echo "Run $(date -u +%Y-%m-%dT%H:%MZ) on $(nproc) cores, git $(git rev-parse --short HEAD); exit status $rc."
  echo "The server ran from a snapshot of the installation ($SNAP; pgmotion.so sha256 $(sha256sum "$PGMOTION_SO" | cut -c1-16))."
  echo
  cat "$tmp"
  echo
  echo "Checks: $(grep -c '^PASS' "$tmp.log") passed, $(grep -c '^FAIL' "$tmp.log") failed."
  grep '^FAIL' "$tmp.log" | sed 's/^/    /'
} >"$out"
rm -f "$tmp" "$tmp.log"
echo "wrote $out"
exit $rc
