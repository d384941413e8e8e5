#!/usr/bin/env bash
# Sets pgmotion up on a fresh machine and runs the demo:
#
#   bash scripts/demo.sh          # ../shared/data/bandai-namco-1 if present, else a synthetic corpus
#   bash scripts/demo.sh DIR      # a folder of .bvh/.amc files (with labels.csv for labels)
#
# 1. installs Debian packages, cargo-pgrx and pgrx's config (scripts/install-deps.sh),
#    builds and installs the extension into the system PostgreSQL 15, and
#    builds the `pgmotion` CLI;
# 2. starts a private cluster (port ${PGMOTION_DEMO_PORT:-54320}, socket under
#    ${PGMOTION_RUN:-/tmp/pgmotion}/demo/sock), creates the extension in
#    database pgmotion_demo and runs demo/demo.sql (poses, briefly);
# 3. loads the clips into table demo_clips (`pgmotion load`, progress bar),
#    builds the vocabtree index (progress from pg_stat_progress_create_index),
#    runs example queries through motion_similar joined with the clips'
#    labels (demo/top10.sql), prints the retrieval score of the whole run
#    computed in SQL (demo/score.sql), one query by the whole body and by
#    the upper body (an index WITH (features = 'upper_body'),
#    demo/bodypart.sql), and draws one query beside its results
#    (${PGMOTION_RUN:-/tmp/pgmotion}/demo-query.png);
# 4. starts the web page in the background (`pgmotion serve`, on
#    http://127.0.0.1:${PGMOTION_SERVE_PORT:-8080}/), prints its URL and how
#    to stop it, and exits. PGMOTION_NO_SERVE=1 (a browser-free run) only
#    prints the command.
#
# Safe to run again: it skips what is already installed, reuses the cluster
# and recreates the demo tables. PGMOTION_SKIP_INSTALL=1 skips step 1's
# installs (the extension must already be installed).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
PORT=${PGMOTION_DEMO_PORT:-54320}
RUN=${PGMOTION_RUN:-/tmp/pgmotion}
DB=pgmotion_demo
TABLE=demo_clips
INDEX=demo_clips_motion
USER_DIR=${1:-}

if [ -n "$USER_DIR" ] && [ ! -d "$USER_DIR" ]; then
  echo "demo.sh: $USER_DIR is not a folder" >&2; exit 2
fi

if [ "${PGMOTION_SKIP_INSTALL:-0}" != 1 ]; then
  echo "==> installing what this machine lacks"
  bash scripts/install-deps.sh
  echo "==> building and installing the pgmotion extension (release)"
  cargo pgrx install --release --pg-config /usr/bin/pg_config >/dev/null
fi
echo "==> building the pgmotion command-line tool (release)"
cargo build --release -q -p pgmotion-cli
PGMOTION="${CARGO_TARGET_DIR:-target}/release/pgmotion"

echo "==> starting the demo cluster on port $PORT"
bash scripts/pg-cluster.sh start demo "$PORT"
eval "$(bash scripts/pg-cluster.sh env demo "$PORT")"
URL="host=$PGHOST port=$PORT user=$PGUSER dbname=$DB"
psql -X -q -d postgres -tAc "SELECT 1 FROM pg_database WHERE datname = '$DB'" | grep -q 1 || createdb "$DB"
psql -X -q -d "$DB" -v ON_ERROR_STOP=1 \
  -c "SET client_min_messages = warning" \
  -c "DROP TABLE IF EXISTS $TABLE, demo_queries, demo_run" \
  -c "DROP EXTENSION IF EXISTS pgmotion CASCADE" -c "CREATE EXTENSION pgmotion"

echo "==> poses"
psql -X -d "$DB" -v ON_ERROR_STOP=1 -f demo/demo.sql

# Which clips.
if [ -n "$USER_DIR" ]; then
  SRC=$USER_DIR; WHAT="your folder $USER_DIR"
elif [ -d ../shared/data/bandai-namco-1 ]; then
  SRC=../shared/data/bandai-namco-1; WHAT="real motion capture: ../shared/data/bandai-namco-1 (Bandai Namco Research Motiondataset)"
else
  SRC="$RUN/demo-corpus"; WHAT="the synthetic corpus in $SRC (no ../shared/data on this machine)"
  if [ ! -s "$SRC/labels.csv" ]; then
    echo "==> writing the synthetic corpus (12 actions x 10 clips) to $SRC"
    "$PGMOTION" synth --out "$SRC" --seed 1 --per-action 10
  fi
fi

echo
echo "==> loading $WHAT into table $TABLE"
"$PGMOTION" load --keep-going --db "$URL" --table "$TABLE" "$SRC"
psql -X -d "$DB" -tAc "SELECT format('%s clips, %s frames, %s labels', count(*), sum(frame_count), count(DISTINCT label)) FROM $TABLE"

echo
echo "==> CREATE INDEX $INDEX ON $TABLE USING vocabtree (poses)"
start=$(date +%s%N)
elapsed() { local ms=$(( ($(date +%s%N) - start) / 1000000 )); printf '%d.%03d' $((ms / 1000)) $((ms % 1000)); }
psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -c "CREATE INDEX $INDEX ON $TABLE USING vocabtree (poses)" &
build=$!
while kill -0 "$build" 2>/dev/null; do
  line=$(psql -X -d "$DB" -tAc "SELECT format('%s, %s of %s entries', phase, tuples_done, tuples_total) FROM pg_stat_progress_create_index WHERE relid = '$TABLE'::regclass" 2>/dev/null || true)
  [ -n "$line" ] && printf '   %8s s  %s\n' "$(elapsed)" "$line"
  sleep 1
done
wait "$build"
printf '   built in %s s; index size %s\n' "$(elapsed)" \
  "$(psql -X -d "$DB" -tAc "SELECT pg_size_pretty(pg_relation_size('$INDEX'))")"

echo
echo "==> example queries: SELECT ... FROM motion_similar(query poses, '$INDEX') JOIN $TABLE ..."
psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -v idx="$INDEX" -f demo/queries.sql
for qid in $(psql -X -d "$DB" -tAc "SELECT id FROM demo_queries ORDER BY id"); do
  echo
  psql -X -d "$DB" -tAc "SELECT format('query: %s (label %s, %s frames): top 10', name, coalesce(label, 'none'), frame_count) FROM $TABLE WHERE id = $qid"
  psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -v qid="$qid" -v idx="$INDEX" -c '\timing on' -f demo/top10.sql
done

echo
if [ "$(psql -X -d "$DB" -tAc "SELECT count(*) FROM (SELECT label FROM $TABLE WHERE label IS NOT NULL GROUP BY label HAVING count(*) >= 5) l")" -gt 0 ]; then
  echo "==> retrieval score of the whole run (every labelled clip queries, leave-one-out)"
  psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -v idx="$INDEX" -f demo/score.sql
else
  echo "==> no label with 5 clips or more: no retrieval score (put a labels.csv, file,label, in the folder)"
fi

echo
echo "==> search by body part: CREATE INDEX demo_clips_upper ON $TABLE USING vocabtree (poses) WITH (features = 'upper_body')"
psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -c "CREATE INDEX demo_clips_upper ON $TABLE USING vocabtree (poses) WITH (features = 'upper_body')"
# An arm gesture when the labels have one (bye, wave, punch), else the first query.
qid=$(psql -X -d "$DB" -tAc "SELECT coalesce((SELECT min(id) FROM $TABLE WHERE label ~ '^(bye|wave|punch)'), (SELECT min(id) FROM demo_queries))")
psql -X -d "$DB" -tAc "SELECT format('query: %s (label %s): top 5 by the whole body and by the upper body', name, coalesce(label, 'none')) FROM $TABLE WHERE id = $qid"
psql -X -q -d "$DB" -v ON_ERROR_STOP=1 -v qid="$qid" -v idx="$INDEX" -f demo/bodypart.sql

echo
PNG="$RUN/demo-query.png"
QPATH=$(psql -X -d "$DB" -tAc "SELECT source_path FROM $TABLE WHERE id = (SELECT min(id) FROM demo_queries)")
echo "==> drawing the first query beside its top 5"
"$PGMOTION" render --query "$QPATH" --db "$URL" --index "$INDEX" --table "$TABLE" --top 5 --out "$PNG"
echo "   picture: $PNG"

echo
echo "The demo cluster is still running. Connect with:"
echo "  psql -h $PGHOST -p $PORT -U $PGUSER $DB"
echo "Stop it with: bash scripts/pg-cluster.sh stop demo"

SERVE_PORT=${PGMOTION_SERVE_PORT:-8080}
SERVE_CMD="$PGMOTION serve --db \"$URL\" --table $TABLE --index $INDEX --port $SERVE_PORT"
echo
if [ "${PGMOTION_NO_SERVE:-0}" = 1 ]; then
  echo "PGMOTION_NO_SERVE=1: the web page is not started. To search by example in a browser, run:"
  echo "  $SERVE_CMD"
else
  # A server this script started before is stopped first (by its pid).
  if [ -s "$RUN/serve.pid" ] && kill -0 "$(cat "$RUN/serve.pid")" 2>/dev/null \
     && grep -q "pgmotion" "/proc/$(cat "$RUN/serve.pid")/cmdline" 2>/dev/null; then
    old=$(cat "$RUN/serve.pid"); kill "$old"
    for _ in $(seq 1 25); do grep -qs pgmotion "/proc/$old/cmdline" || break; sleep 0.2; done
  fi
  echo "==> starting the web page: $SERVE_CMD"
  nohup "$PGMOTION" serve --db "$URL" --table "$TABLE" --index "$INDEX" --port "$SERVE_PORT" \
    >"$RUN/serve.log" 2>&1 </dev/null &
  echo $! >"$RUN/serve.pid"
  for _ in $(seq 1 50); do
    grep -q '^open http' "$RUN/serve.log" 2>/dev/null && break
    kill -0 "$(cat "$RUN/serve.pid")" 2>/dev/null || break
    sleep 0.2
  done
  if grep -q '^open http' "$RUN/serve.log"; then
    echo "   search by example and watch the results move: $(sed -n 's/^open //p' "$RUN/serve.log")"
    echo "   (runs in the background; log $RUN/serve.log; stop it with: kill \$(cat $RUN/serve.pid))"
  else
    echo "   the web page did not start ($(tail -1 "$RUN/serve.log")); try PGMOTION_SERVE_PORT=8090 or run: $SERVE_CMD"
    rm -f "$RUN/serve.pid"
  fi
fi
