#!/usr/bin/env bash
# Fails when a test or script makes the server process read a file of the
# checkout or of ../shared (pg_read_file, pg_read_binary_file, lo_import, or
# COPY ... FROM 'path'): under a checkout the postgres user may not enter
# (mode 700) such tests fail. Send the bytes through the client instead
# (psql \copy or \set x `cat file`, COPY FROM STDIN, parameters), or copy
# the file to a world-readable temp directory first. The check is a grep:
# a server-side read whose line names the checkout ($ROOT, $PWD, $(pwd),
# fuzz/, tests/, ../shared, shared/data, /work/).
set -euo pipefail
cd "$(dirname "$0")/.."
reads='pg_read_(binary_)?file *\(|lo_import *\(|COPY [^;]* FROM +'"'"
checkout='\$\{?ROOT\b|\$\{?PWD\b|\$\(pwd\)|fuzz/|[^a-z/]tests/|\.\./shared|shared/data|/work/'
hits=$(grep -rnE "$reads" tests scripts bench --include='*.sh' --include='*.sql' --include='*.py' \
  | grep -v '^scripts/lint-server-reads.sh:' | grep -E "$checkout" || true)
if [ -n "$hits" ]; then
  echo "server-side reads of the checkout or ../shared (send the bytes through the client):"
  echo "$hits"
  exit 1
fi
echo "no server-side reads of the checkout or ../shared"
