# Sourced by the benchmarks: `pg_snapshot NAME` runs the clusters that
# follow from a private snapshot of the system PostgreSQL 15 installation.
#
# Other work may reinstall the extension into the system PostgreSQL while
# a benchmark runs (an in-place overwrite of pgmotion.so crashes backends
# that have it mapped). So the benchmark's cluster runs from a copy of the
# installation (binaries, libraries, share: PostgreSQL finds $libdir and its
# share directory relative to its binary) under $RUN/NAME-pg, taken when
# pgmotion.so has not changed for 5 seconds. Exports PGBIN (which
# scripts/pg-cluster.sh and tests/stress-lib.sh use) and PGMOTION_SO; sets
# SNAP, LIB and SO (the system pgmotion.so). Stops cluster NAME first.
pg_snapshot() {
  local name=$1 bin share a now
  SNAP="${RUN:-/tmp/pgmotion}/$name-pg"
  bin=$(/usr/bin/pg_config --bindir); LIB=$(/usr/bin/pg_config --pkglibdir); share=$(/usr/bin/pg_config --sharedir)
  SO="$LIB/pgmotion.so"
  [ -f "$SO" ] || { echo "bench: $SO is not installed (run scripts/demo.sh first)" >&2; return 1; }
  for _ in $(seq 1 60); do
    a=$(stat -c %Y "$SO"); now=$(date +%s)
    [ $((now - a)) -ge 5 ] && break
    sleep 2
  done
  bash scripts/pg-cluster.sh stop "$name" || true
  rm -rf "$SNAP"; mkdir -p "$SNAP$bin" "$SNAP$LIB" "$SNAP$share"
  cp -a "$bin/." "$SNAP$bin/"; cp -a "$LIB/." "$SNAP$LIB/"; cp -a "$share/." "$SNAP$share/"
  export PGBIN="$SNAP$bin" PGMOTION_SO="$SNAP$LIB/pgmotion.so"
  echo "==> PostgreSQL runs from the snapshot $SNAP (pgmotion.so sha256 $(sha256sum "$SNAP$LIB/pgmotion.so" | cut -c1-16), modified $(date -u -r "$SO" '+%F %T UTC'))"
}
