#!/usr/bin/env bash
# Runs each parser fuzz target briefly (default 60 s each; FUZZ_SECONDS to
# change). Needs cargo-fuzz (`cargo install cargo-fuzz --locked`); on a
# stable toolchain RUSTC_BOOTSTRAP=1 lets it use the nightly-only flags.
# The working corpus lives outside the repository (FUZZ_CORPUS, default
# /tmp/pgmotion-fuzz-corpus); fuzz/seeds/ holds the committed seeds.
# Exits non-zero on the first crash (libFuzzer writes the input to
# fuzz/artifacts/<target>/).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
secs="${FUZZ_SECONDS:-60}"
corpus="${FUZZ_CORPUS:-/tmp/pgmotion-fuzz-corpus}"
export RUSTC_BOOTSTRAP=1
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/tmp/target-fuzz}"
sanitizer="${FUZZ_SANITIZER:-address}"   # 'none' if ASan is unavailable
for target in bvh asf_amc index_items; do
  mkdir -p "$corpus/$target"
  echo "== fuzz $target for ${secs}s"
  cargo fuzz run -O -s "$sanitizer" "$target" "$corpus/$target" "seeds/$target" -- \
    -max_total_time="$secs" -max_len=16384 -rss_limit_mb=2048
done
