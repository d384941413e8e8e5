#!/usr/bin/env bash
# A private PostgreSQL 15 cluster for pgmotion's demo and tests.
#
#   scripts/pg-cluster.sh start NAME PORT   initdb (once) and start; idempotent
#   scripts/pg-cluster.sh stop NAME         stop if running
#   scripts/pg-cluster.sh destroy NAME      stop and remove its data
#   scripts/pg-cluster.sh env NAME PORT     print PGHOST/PGPORT/PGUSER exports
#
# Clusters live in $PGMOTION_RUN (default /tmp/pgmotion)/NAME, with the
# socket in NAME/sock, owned by the postgres user when run as root
# (initdb and postgres refuse to run as root). They listen on the Unix
# socket and on 127.0.0.1 only, on the given private port.
set -euo pipefail

PGBIN=${PGBIN:-$(/usr/bin/pg_config --bindir 2>/dev/null || echo /usr/lib/postgresql/15/bin)}
[ -x "$PGBIN/initdb" ] || PGBIN=/usr/lib/postgresql/15/bin
RUN=${PGMOTION_RUN:-/tmp/pgmotion}

as_pg() {
  if [ "$(id -u)" -eq 0 ]; then
    sudo -u postgres -- "$@"
  else
    "$@"
  fi
}

pg_superuser() { if [ "$(id -u)" -eq 0 ]; then echo postgres; else id -un; fi; }

cmd=${1:-}; name=${2:-}
[ -n "$cmd" ] && [ -n "$name" ] || { echo "usage: $0 start|stop|destroy|env NAME [PORT]" >&2; exit 2; }
dir="$RUN/$name"; data="$dir/data"; sock="$dir/sock"

case "$cmd" in
  start)
    port=${3:?port}
    mkdir -p "$RUN"; chmod 1777 "$RUN" 2>/dev/null || true
    if [ ! -s "$data/PG_VERSION" ]; then
      mkdir -p "$data" "$sock"
      [ "$(id -u)" -eq 0 ] && chown -R postgres:postgres "$dir"
      chmod 700 "$data"
      as_pg "$PGBIN/initdb" -D "$data" -U "$(pg_superuser)" --auth=trust --encoding=UTF8 --locale=C.UTF-8 >"$dir/initdb.log" 2>&1 \
        || { cat "$dir/initdb.log" >&2; exit 1; }
      cat >>"$data/postgresql.conf" <<CONF
listen_addresses = '127.0.0.1'
unix_socket_directories = '$sock'
wal_level = replica
max_wal_senders = 10
shared_buffers = 256MB
max_connections = 100
fsync = on
CONF
      echo "host replication all 127.0.0.1/32 trust" >>"$data/pg_hba.conf"
    fi
    # The port lives in the command line, so a second start with another
    # port restarts the cluster there.
    if as_pg "$PGBIN/pg_ctl" -D "$data" status >/dev/null 2>&1; then
      # postmaster.pid's fourth line is the port the server listens on.
      if [ "$(sed -n 4p "$data/postmaster.pid" 2>/dev/null)" = "$port" ]; then
        exit 0
      fi
      as_pg "$PGBIN/pg_ctl" -D "$data" -m fast -w stop >/dev/null
    fi
    # A stale postmaster.pid from a killed server is handled by pg_ctl.
    as_pg "$PGBIN/pg_ctl" -D "$data" -l "$dir/server.log" -o "-p $port -k $sock" -w -t 60 start >/dev/null \
      || { tail -20 "$dir/server.log" >&2; exit 1; }
    ;;
  stop)
    if [ -d "$data" ] && as_pg "$PGBIN/pg_ctl" -D "$data" status >/dev/null 2>&1; then
      as_pg "$PGBIN/pg_ctl" -D "$data" -m fast -w stop >/dev/null
    fi
    ;;
  destroy)
    "$0" stop "$name"
    rm -rf "$dir"
    ;;
  env)
    port=${3:?port}
    echo "export PGHOST=$sock PGPORT=$port PGUSER=$(pg_superuser)"
    ;;
  *) echo "unknown command $cmd" >&2; exit 2 ;;
esac
