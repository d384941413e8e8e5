#!/usr/bin/env bash
# Runs every pgmotion test: pure-Rust unit and integration tests, in-database
# #[pg_test]s (cargo pgrx test, as the postgres user), and the SQL regression
# suites (pg_regress against a private cluster). Installs what a fresh
# machine lacks first. Exits non-zero when any test fails.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
RUN=${PGMOTION_RUN:-/tmp/pgmotion}

step() { printf '\n==> %s\n' "$*"; }

step "toolchain and packages"
bash scripts/install-deps.sh

step "format and lints"
cargo fmt --check
cargo clippy -p pgmotion-core -p pgmotion-cli -p pgmotion-synth --all-targets -- -D warnings
cargo clippy -p pgmotion --features "pg15 pg_test" --all-targets -- -D warnings

step "no test makes the server read the checkout or ../shared"
bash scripts/lint-server-reads.sh

step "pure-Rust tests (core and CLI)"
cargo test --release -p pgmotion-core -p pgmotion-cli

step "in-database tests (cargo pgrx test, as postgres)"
pgrx_data="$RUN/pgrx-test-data"
mkdir -p "$RUN"; chmod 1777 "$RUN" 2>/dev/null || true
if [ "$(id -u)" -eq 0 ]; then
  mkdir -p "$pgrx_data"; chown postgres:postgres "$pgrx_data"
  cargo pgrx test pg15 --runas postgres --pgdata "$pgrx_data"
else
  cargo pgrx test pg15
fi

step "install the extension into the system PostgreSQL"
cargo pgrx install --release --pg-config /usr/bin/pg_config >/dev/null

step "SQL regression suites (pg_regress)"
bash scripts/regress.sh

step "malformed files through SQL: errors, never a crash"
bash tests/malformed/run.sh

step "hostile inputs: search_path, encodings, jsonb, timeout, out of memory"
bash tests/hostile/run.sh

step "integration tests: pgmotion load against a live cluster"
bash tests/load/run.sh

step "the web page (pgmotion serve) in headless Chromium against a live cluster"
bash tests/web/run.sh

step "retrieval quality through SQL on the shared data (skipped without it)"
bash tests/quality/run.sh

step "CREATE INDEX progress reporting"
bash tests/progress/run.sh

step "faults: unlogged tables through a crash, cancellation, kill -9 cycles"
bash tests/fault/run.sh

step "upgrades from every frozen version, and who may install the extension"
bash tests/upgrade/run.sh

step "pgmotion search and pgmotion index against a live cluster"
bash tests/search/run.sh

step "motion_locate across sessions: uncommitted, committed later, deleted"
bash tests/locate/run.sh

step "the Python package against a live cluster (pytest)"
bash tests/python/run.sh

step "every SQL block of the README, in order, on a fresh database"
bash tests/readme/run.sh

if [ -f tests/stress.sh ]; then
  step "crash, replication, concurrency, dump/restore and privilege tests"
  bash tests/stress.sh
fi

if [ -f bench/run.sh ]; then
  step "benchmark smoke run (tiny scale; timings are reported, never asserted)"
  bash bench/run.sh --smoke
fi

step "all tests passed"
