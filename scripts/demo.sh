#!/usr/bin/env bash
# Sets pgmotion up on a fresh machine and runs the demo:
#   installs Debian packages, cargo-pgrx and pgrx's config (scripts/install-deps.sh),
#   builds and installs the extension into the system PostgreSQL 15,
#   starts a private cluster (port ${PGMOTION_DEMO_PORT:-54320}, socket under
#   ${PGMOTION_RUN:-/tmp/pgmotion}/demo/sock), creates the extension in
#   database pgmotion_demo, and runs demo/demo.sql there.
# Safe to run again: it skips what is already installed and reuses the cluster.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
PORT=${PGMOTION_DEMO_PORT:-54320}

echo "==> installing what this machine lacks"
bash scripts/install-deps.sh

echo "==> building and installing the pgmotion extension (release)"
cargo pgrx install --release --pg-config /usr/bin/pg_config >/dev/null

echo "==> starting the demo cluster on port $PORT"
bash scripts/pg-cluster.sh start demo "$PORT"
eval "$(bash scripts/pg-cluster.sh env demo "$PORT")"
psql -X -q -d postgres -tAc "SELECT 1 FROM pg_database WHERE datname = 'pgmotion_demo'" | grep -q 1 \
  || createdb pgmotion_demo
psql -X -q -d pgmotion_demo -c "DROP EXTENSION IF EXISTS pgmotion CASCADE" -c "CREATE EXTENSION pgmotion"

echo "==> demo"
psql -X -d pgmotion_demo -v ON_ERROR_STOP=1 -f demo/demo.sql

echo
echo "The demo cluster is still running. Connect with:"
echo "  psql -h $PGHOST -p $PORT -U $PGUSER pgmotion_demo"
echo "Stop it with: bash scripts/pg-cluster.sh stop demo"
