#!/usr/bin/env bash
# The Python package (python/) against a live cluster: installs it with
# `pip install ./python` into a virtualenv under $PGMOTION_RUN (psycopg 3
# from PyPI), writes a small synthetic corpus (`pgmotion synth`), starts a
# private cluster "python" (port ${PGMOTION_PYTHON_PORT:-54390}), runs the
# README's ```python block as written (database mocap, the corpus in
# /tmp/pgmotion-corpus it names) and then pytest
# (tests/python/test_pgmotion.py). The extension must be installed into the
# system PostgreSQL. Exits with pytest's status; its last line is pytest's
# summary ("N passed in …").
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
PORT=${PGMOTION_PYTHON_PORT:-54390}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
mkdir -p "$RUN"; chmod 1777 "$RUN" 2>/dev/null || true

venv="$RUN/python-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --disable-pip-version-check ./python pytest >/dev/null

cargo build -q --release -p pgmotion-cli
corpus="$RUN/python-corpus"
rm -rf "$corpus"
"$CARGO_TARGET_DIR/release/pgmotion" synth --out "$corpus" --seed 3 --per-action 3 >/dev/null

bash scripts/pg-cluster.sh start python "$PORT" >/dev/null
trap 'bash scripts/pg-cluster.sh stop python >/dev/null 2>&1 || true' EXIT
eval "$(bash scripts/pg-cluster.sh env python "$PORT")"
for db in pgmotion_py pgmotion_py_bare mocap; do
  psql -X -q -d postgres -c "DROP DATABASE IF EXISTS $db" -c "CREATE DATABASE $db"
done
psql -X -q -d pgmotion_py -v ON_ERROR_STOP=1 -c "CREATE EXTENSION pgmotion"
psql -X -q -d mocap -v ON_ERROR_STOP=1 -c "CREATE EXTENSION pgmotion"

# The README's Python example, as written (libpq takes host and port from
# PGHOST/PGPORT), on the corpus the README names.
rm -rf /tmp/pgmotion-corpus
"$CARGO_TARGET_DIR/release/pgmotion" synth --out /tmp/pgmotion-corpus --seed 1 --per-action 3 >/dev/null
example="$RUN/readme-example.py"
awk '/^```python[[:space:]]*$/ { on = 1; n++; next } /^```/ && on { on = 0; next } on && n == 1 { print }' README.md >"$example"
[ -s "$example" ] || { echo "FAIL: no \`\`\`python block in README.md"; exit 1; }
if out=$(cd "$RUN" && PGPORT=$PORT "$venv/bin/python" "$example" 2>&1); then
  echo "$out" | sed 's/^/   /'
  echo "ok   - the README's Python example runs as written"
else
  echo "$out" | sed 's/^/   /'
  echo "FAIL - the README's Python example (above)"; exit 1
fi

export PGMOTION_TEST_DSN="host=$PGHOST port=$PORT user=$PGUSER dbname=pgmotion_py"
export PGMOTION_TEST_BARE_DSN="host=$PGHOST port=$PORT user=$PGUSER dbname=pgmotion_py_bare"
export PGMOTION_TEST_CORPUS="$corpus"
# Run from outside the checkout so that the installed package is imported.
cd "$RUN" && "$venv/bin/python" -m pytest -p no:cacheprovider -q "$ROOT/tests/python"
