#!/usr/bin/env bash
# The README's SQL runs as written: every ```sql block of README.md, in
# order, in one psql session (ON_ERROR_STOP) on a fresh database of a fresh
# private cluster "readme" (port ${PGMOTION_README_PORT:-54391}). The
# blocks read the synthetic corpus the README names
# (/tmp/pgmotion-corpus, written here with `pgmotion synth` as the README
# says). Fails on the first error, naming the block and its README line.
# The extension must be installed into the system PostgreSQL.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PORT=${PGMOTION_README_PORT:-54391}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
DB=pgmotion_readme

cargo build -q --release -p pgmotion-cli
rm -rf /tmp/pgmotion-corpus
"$CARGO_TARGET_DIR/release/pgmotion" synth --out /tmp/pgmotion-corpus --seed 1 --per-action 3 >/dev/null
chmod -R a+rX /tmp/pgmotion-corpus

script=$(mktemp /tmp/pgmotion-readme.XXXXXX.sql)
# Each block is preceded by a marker naming it, so a failure says where.
awk '
  /^```sql[[:space:]]*$/ { inblock = 1; n++; printf "\\echo README block %d (README.md line %d)\n", n, NR; next }
  /^```/ && inblock     { inblock = 0; next }
  inblock               { print }
  END { if (n == 0) exit 1; printf "\\echo README: %d blocks ran\n", n }
' README.md >"$script" || { echo "FAIL: no \`\`\`sql block in README.md"; exit 1; }
blocks=$(grep -c '^\\echo README block' "$script")

bash scripts/pg-cluster.sh destroy readme >/dev/null 2>&1 || true
bash scripts/pg-cluster.sh start readme "$PORT" >/dev/null
trap 'bash scripts/pg-cluster.sh stop readme >/dev/null 2>&1 || true; rm -f "$script"' EXIT
eval "$(bash scripts/pg-cluster.sh env readme "$PORT")"
createdb "$DB"

out=$(mktemp)
if psql -X -d "$DB" -v ON_ERROR_STOP=1 -f "$script" >"$out" 2>&1; then
  tail -n 1 "$out"
  echo "PASS: all $blocks SQL blocks of README.md ran without an error"
  rm -f "$out"
else
  last=$(grep '^README block' "$out" | tail -n 1)
  echo "---- psql output (last 30 lines) ----"; tail -n 30 "$out"
  echo "FAIL: $last stopped with an error (see above)"
  rm -f "$out"
  exit 1
fi
