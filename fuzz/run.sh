#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 30) each, from the checked-in seeds (fuzz/seeds/)
# and the working corpus (fuzz/corpus/, not checked in), and prints libFuzzer's final figures.
# Needs the nightly toolchain (rustup has it here) and cargo-fuzz (installed if missing).
# Exits non-zero on the first crash; the input is in fuzz/artifacts/<target>/.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_EACH="${1:-30}"
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "installing cargo-fuzz (once)"
  cargo install cargo-fuzz --locked --version 0.13.2
fi
# No sanitizer: every crate of ours forbids unsafe code; this keeps libFuzzer's coverage
# guidance and runs several times faster than AddressSanitizer.
FLAGS=(-O -s none)
cargo +nightly fuzz build "${FLAGS[@]}"
for t in vehicle_ingress offboard_intake address config_toml; do
  mkdir -p "corpus/$t"
  echo "== fuzz $t for ${SECONDS_EACH} s =="
  cargo +nightly fuzz run "${FLAGS[@]}" "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$SECONDS_EACH" -print_final_stats=1 2>&1 \
    | grep -E "DONE|^Done|stat::number_of_executed_units|stat::peak_rss|panicked|ERROR|SUMMARY|Test unit written" || true
  test "${PIPESTATUS[0]}" -eq 0
done
