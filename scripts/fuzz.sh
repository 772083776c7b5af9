#!/usr/bin/env bash
# Runs every fuzz target (or those named) for SECONDS each: scripts/fuzz.sh SECONDS [TARGET…]
#
# Builds the libFuzzer targets of fuzz/ with cargo itself (the coverage instrumentation that
# cargo-fuzz would pass, all stable -C flags; no sanitizer: the project has no unsafe code),
# so nothing beyond the README's prerequisites is needed. The seed corpora come from
# fuzz/seeds.py, run with the tests' own Python environment (target/python/venv, made by
# `cargo test --workspace`) when it exists, else with python3 if it has the `mcap` package;
# without either the targets start from an empty corpus, and this says so.
set -euo pipefail
seconds=${1:?usage: scripts/fuzz.sh SECONDS [TARGET...]}
shift
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root/fuzz"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(depth_png depth_raw cdr_decoders mcap_reader config)
fi

python=python3
[ -x "$root/target/python/venv/bin/python" ] && python="$root/target/python/venv/bin/python"
if ! "$python" seeds.py; then
  echo "fuzz: no seed corpora ($python cannot run fuzz/seeds.py); starting from empty ones" >&2
fi

triple=$(rustc -vV | sed -n 's/^host: //p')
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Ctarget-cpu=native"
cargo build --release --bins --target "$triple"
bin="target/$triple/release"

for t in "${targets[@]}"; do
  echo "== fuzz $t for ${seconds}s"
  mkdir -p "corpus/$t" "artifacts/$t"
  status=0
  "$bin/$t" "corpus/$t" -artifact_prefix="artifacts/$t/" -max_total_time="$seconds" \
    -max_len=65536 -rss_limit_mb=2048 -malloc_limit_mb=1024 -print_final_stats=1 \
    > "artifacts/$t.log" 2>&1 || status=$?
  grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb|SUMMARY)|panicked" "artifacts/$t.log" || true
  if [ "$status" -ne 0 ] || compgen -G "artifacts/$t/*" > /dev/null; then
    echo "fuzz $t: failed (exit $status); log fuzz/artifacts/$t.log, inputs in fuzz/artifacts/$t/" >&2
    exit 1
  fi
done
