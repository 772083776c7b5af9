#!/usr/bin/env bash
# Runs every fuzz target (or those named) for SECONDS each: scripts/fuzz.sh SECONDS [TARGET…]
# Needs cargo-fuzz (`cargo install cargo-fuzz --locked`) and python3 with
# tests/python/requirements.txt (for the seed corpora). Works on the stable toolchain:
# RUSTC_BOOTSTRAP=1 lets it take cargo-fuzz's -Z flags; no sanitizer (no unsafe code here).
set -euo pipefail
seconds=${1:?usage: scripts/fuzz.sh SECONDS [TARGET...]}
shift
cd "$(dirname "$0")/../fuzz"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(depth_png depth_raw cdr_decoders mcap_reader config)
fi
python3 seeds.py
export RUSTC_BOOTSTRAP=1
cargo fuzz build -O -a -s none
for t in "${targets[@]}"; do
  echo "== fuzz $t for ${seconds}s"
  cargo fuzz run -O -a -s none "$t" "corpus/$t" -- \
    -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -print_final_stats=1 2>&1 | grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb|==|SUMMARY|.*panicked|Done)" || true
  # cargo fuzz exits non-zero on a crash; grep above hides that, so check the artifacts.
  if compgen -G "artifacts/$t/*" > /dev/null; then
    echo "fuzz $t: crash inputs in fuzz/artifacts/$t/" >&2
    exit 1
  fi
done
