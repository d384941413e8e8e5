#!/usr/bin/env bash
# Malformed motion files through SQL: every sample is an ERROR with a clear
# message, or a valid result, and the session goes on; the server never
# crashes. Samples are made from the fuzz seeds (fuzz/seeds): truncations,
# byte substitutions, non-numbers, deleted and duplicated lines, absurd
# counts; BVH through motion_poses_from_bvh (bytea and text), ASF+AMC through
# motion_poses_from_amc. Own cluster "malformed" on port 54337.
set -euo pipefail
cd "$(dirname "$0")/../.."
PORT=${PGMOTION_MALFORMED_PORT:-54337}
work=/tmp/pgmotion/malformed-samples
rm -rf "$work"; mkdir -p "$work"
python3 - "$work" <<'PY'
import os, sys, random
out = sys.argv[1]
rng = random.Random(7)
def variants(data):
    n = len(data)
    for k in range(1, 41):                      # truncations
        yield data[: n * k // 41]
    for k in range(40):                         # byte substitutions
        i = rng.randrange(n); b = bytearray(data)
        b[i] = rng.choice(b"\x00\xff{}:-.eE9 \n\tXx")
        yield bytes(b)
    lines = data.split(b"\n")
    for k in range(20):                         # deleted / duplicated lines
        i = rng.randrange(len(lines)); l = list(lines)
        if k % 2: del l[i]
        else: l.insert(i, l[i])
        yield b"\n".join(l)
    for bad in (b"nan", b"inf", b"-inf", b"1e999", b"0x10", b"--1", b"1.2.3"):
        toks = data.split(b" "); i = rng.randrange(len(toks))
        toks[i] = bad
        yield b" ".join(toks)
    for count in (b"0", b"-1", b"99999999999", b"999999999999999999999999"):
        yield data.replace(b"Frames: ", b"Frames: " + count + b" #", 1)
    yield b""; yield b"\xef\xbb\xbf" + data; yield data.replace(b"\n", b"\r")
seeds = "fuzz/seeds"
k = 0
for f in sorted(os.listdir(f"{seeds}/bvh")):
    for v in variants(open(f"{seeds}/bvh/{f}", "rb").read()):
        open(f"{out}/{k:05d}.bvh", "wb").write(v); k += 1
skel = open(f"{seeds}/asf_amc/skeleton.asf", "rb").read()
amc = open(f"{seeds}/asf_amc/motion.amc", "rb").read()
for v in variants(skel):
    open(f"{out}/{k:05d}.asf", "wb").write(v); open(f"{out}/{k:05d}.amc", "wb").write(amc); k += 1
for v in variants(amc):
    open(f"{out}/{k:05d}.asf", "wb").write(skel); open(f"{out}/{k:05d}.amc", "wb").write(v); k += 1
PY
chmod -R a+rX "$work"
bash scripts/pg-cluster.sh start malformed "$PORT" >/dev/null
eval "$(bash scripts/pg-cluster.sh env malformed "$PORT")"
trap 'bash scripts/pg-cluster.sh stop malformed >/dev/null 2>&1 || true' EXIT
psql -X -q -d postgres -c "SET client_min_messages = warning" -c "DROP DATABASE IF EXISTS malformed" -c "CREATE DATABASE malformed"
psql -X -q -d malformed -c "CREATE EXTENSION pgmotion"
sql=$work/run.sql
: > "$sql"
n=0
for f in "$work"/*.bvh; do
  echo "SELECT 'ok ' || cardinality(motion_poses_from_bvh(pg_read_binary_file('$f')));" >> "$sql"
  echo "SELECT 'ok ' || cardinality(motion_poses_from_bvh(convert_from(pg_read_binary_file('$f'), 'SQL_ASCII')));" >> "$sql"
  n=$((n + 2))
done
for f in "$work"/*.asf; do
  echo "SELECT 'ok ' || cardinality(motion_poses_from_amc(pg_read_binary_file('$f'), pg_read_binary_file('${f%.asf}.amc')));" >> "$sql"
  n=$((n + 1))
done
echo "SELECT 'alive';" >> "$sql"
out=$(psql -X -q -d malformed -tA -f "$sql" 2>&1 || true)
oks=$(grep -c '^ok ' <<<"$out" || true)
errs=$(grep -c '^psql:.*ERROR:  ' <<<"$out" || true)
unclear=$(grep '^psql:.*ERROR:  ' <<<"$out" | grep -v -E 'ERROR:  (BVH|ASF/AMC): ' | grep -v 'invalid byte sequence' || true)
echo "samples: $n; results: $oks; errors: $errs"
status=0
if [ $((oks + errs)) -ne "$n" ]; then echo "FAIL: $((n - oks - errs)) samples gave neither a result nor an error"; status=1; fi
if [ -n "$unclear" ]; then echo "FAIL: errors without a BVH/ASF/AMC position:"; head -5 <<<"$unclear"; status=1; fi
if ! grep -q '^alive$' <<<"$out"; then echo "FAIL: the session did not survive"; status=1; fi
# The cluster's log is under PGMOTION_RUN (scripts/pg-cluster.sh); a log that
# cannot be read is a failure, not a clean bill of health.
log="${PGMOTION_RUN:-/tmp/pgmotion}/malformed/server.log"
if [ ! -r "$log" ]; then
  echo "FAIL: no server log at $log to check for crashes"; status=1
elif grep -E 'terminated by signal|PANIC|server process .* was terminated' "$log" >/dev/null; then
  echo "FAIL: the server log shows a crash"; status=1
fi
grep '^psql:.*ERROR:  ' <<<"$out" | sed 's/^psql:[^E]*ERROR:  //' | sort | uniq -c | sort -rn | sed -n 1,8p

# Degenerate numbers (issue 12, item 13): files that parse but would load
# as nonsense (an infinite frame rate, all-zero poses, a skeleton with no
# extent, a cut AMC) are errors naming what is wrong and, where there is
# one, the line. Each case: a file name, then the text its error must hold.
deg=$work/degenerate
mkdir -p "$deg"
python3 - "$deg" <<'PY'
import re, sys
out = sys.argv[1]
bvh = open("fuzz/seeds/bvh/generic.bvh", "rb").read()
asf = open("fuzz/seeds/asf_amc/skeleton.asf", "rb").read()
amc = open("fuzz/seeds/asf_amc/motion.amc", "rb").read()
head, motion = bvh.split(b"MOTION\n", 1)
rows = motion.split(b"\n")[2:]
def put(name, data): open(f"{out}/{name}", "wb").write(data)
put("frame_time.bvh", re.sub(rb"Frame Time: \S+", b"Frame Time: 5e-324", bvh))
put("frame_time_fast.bvh", re.sub(rb"Frame Time: \S+", b"Frame Time: 0.00005", bvh))
put("huge_values.bvh", head + b"MOTION\n" + b"\n".join(motion.split(b"\n")[:2]) + b"\n"
    + b"\n".join(b" ".join(b"1e308" for _ in r.split()) for r in rows if r.strip()) + b"\n")
put("huge_offset.bvh", bvh.replace(b"OFFSET 0.000000 10.000000 0.000000", b"OFFSET 0.000000 1e308 0.000000", 1))
put("bone_length.asf", asf.replace(b"length 17", b"length 1e308", 1))
put("zero_dirs.asf", re.sub(rb"direction [^\n]*", b"direction 0 0 0", asf))
frame2 = amc.index(b"\n2\n")
put("cut_first_frame.amc", amc[: amc.index(b"\n", amc.index(b"\n1\n") + 200) + 1])
cut = amc.index(b".", frame2 + 40)  # inside a number of frame 2
put("cut_mid_number.amc", amc[: cut + 2])
put("samples.amc", b":SAMPLES-PER-SECOND 1e6\n" + amc)
PY
chmod -R a+rX "$deg"
bvh_case() {  # file, expected text
  local o; o=$(psql -X -q -tA -d malformed -c "SELECT cardinality(motion_poses_from_bvh(pg_read_binary_file('$deg/$1')))" 2>&1 || true)
  if [[ "$o" == *"ERROR:  BVH: "*"$2"* ]]; then echo "ok - degenerate $1"; else echo "FAIL: degenerate $1: expected '$2' in: $o"; status=1; fi
}
amc_case() {  # asf, amc, expected text
  local o; o=$(psql -X -q -tA -d malformed -c "SELECT cardinality(motion_poses_from_amc(pg_read_binary_file('$1'), pg_read_binary_file('$2')))" 2>&1 || true)
  if [[ "$o" == *"ERROR:  ASF/AMC: "*"$3"* ]]; then echo "ok - degenerate ${1##*/} + ${2##*/}"; else echo "FAIL: degenerate ${1##*/} + ${2##*/}: expected '$3' in: $o"; status=1; fi
}
cp fuzz/seeds/asf_amc/skeleton.asf fuzz/seeds/asf_amc/motion.amc "$deg/" && chmod a+r "$deg"/*
bvh_case frame_time.bvh "line 134, column 13: frame time 5e-324 s is more than 10000 frames per second"
bvh_case frame_time_fast.bvh "more than 10000 frames per second"
bvh_case huge_values.bvh "after forward kinematics"
bvh_case huge_offset.bvh "line 8, column 21: OFFSET value"
amc_case "$deg/bone_length.asf" "$deg/motion.amc" "line 26, column 13: bone length"
amc_case "$deg/zero_dirs.asf" "$deg/motion.amc" "has direction 0 0 0 or length 0: the skeleton has no extent"
amc_case "$deg/skeleton.asf" "$deg/cut_first_frame.amc" "does not list bones"
amc_case "$deg/skeleton.asf" "$deg/cut_mid_number.amc" "line 31, column 54: bone root has 5 values, expected 6"
amc_case "$deg/skeleton.asf" "$deg/samples.amc" "line 1, column 21: samples per second"
[ $status -eq 0 ] && echo "PASS: every malformed sample is a result or a clear ERROR, the session went on, no crash"
exit $status
