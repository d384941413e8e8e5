#!/usr/bin/env bash
# Runs the SQL regression suites (tests/regress) with Debian's pg_regress
# against a private cluster started as the postgres user. The extension must
# already be installed into the system PostgreSQL (scripts/test.sh does it).
#   scripts/regress.sh [TEST...]    default: the whole schedule
set -euo pipefail
cd "$(dirname "$0")/.."
PORT=${PGMOTION_REGRESS_PORT:-54321}
PG_REGRESS=${PG_REGRESS:-$(dirname "$(/usr/bin/pg_config --pgxs)")/../test/regress/pg_regress}
# The suites read a small synthetic corpus (pgmotion synth) from a fixed place.
CORPUS=/tmp/pgmotion/regress-corpus
mkdir -p /tmp/pgmotion; chmod 1777 /tmp/pgmotion 2>/dev/null || true
rm -rf "$CORPUS"
cargo run -q --release -p pgmotion-cli -- synth --out "$CORPUS" --seed 7 --per-action 3 >/dev/null
cp -r tests/rigs "$CORPUS/rigs"   # the rig corpus, for tests/regress/sql/rigs.sql
chmod -R a+rX "$CORPUS"
bash scripts/pg-cluster.sh start regress "$PORT"
eval "$(bash scripts/pg-cluster.sh env regress "$PORT")"
out=$(mktemp -d /tmp/pgmotion-regress.XXXXXX)
chmod 777 "$out"
if [ $# -gt 0 ]; then tests=("$@"); else tests=(--schedule=tests/regress/schedule); fi
status=0
"$PG_REGRESS" --bindir="$(/usr/bin/pg_config --bindir)" --host="$PGHOST" --port="$PORT" --user="$PGUSER" \
  --inputdir=tests/regress --outputdir="$out" --dbname=pgmotion_regress "${tests[@]}" || status=$?
if [ $status -ne 0 ] && [ -f "$out/regression.diffs" ]; then
  echo "---- regression.diffs ----"; cat "$out/regression.diffs"
  mkdir -p tests/regress/results; cp "$out"/results/*.out tests/regress/results/ 2>/dev/null || true
  echo "(actual output copied to tests/regress/results/)"
fi
exit $status
