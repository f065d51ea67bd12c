#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 30) each, side by side, from the checked-in seeds (fuzz/seeds/)
# and the working corpus (fuzz/corpus/, not checked in), and prints libFuzzer's final figures.
# FUZZ_PROFILE=dev builds unoptimized, with overflow checks: it builds in half the time and runs
# 14-70 times fewer inputs a second, which suits a smoke run (CI's); a search wants the default,
# release.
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
case "${FUZZ_PROFILE:-release}" in
  release) FLAGS=(-O -s none) ;;
  dev) FLAGS=(--dev -s none) ;;
  *) echo "FUZZ_PROFILE is release or dev, not ${FUZZ_PROFILE}" >&2; exit 2 ;;
esac
cargo +nightly fuzz build "${FLAGS[@]}"
# The targets run side by side, one per core (FUZZ_JOBS to change it): each still gets SECONDS of
# its own, and the whole run takes a core's share of the total.
JOBS="${FUZZ_JOBS:-$(nproc)}"
TARGETS=(vehicle_ingress offboard_intake peer_table client_bookkeeping address config_toml tlog_replay)
run_one() {
  local t="$1" log
  log="$(mktemp)"
  mkdir -p "corpus/$t"
  set +e
  cargo +nightly fuzz run "${FLAGS[@]}" "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$SECONDS_EACH" -print_final_stats=1 >"$log" 2>&1
  local rc=$?
  set -e
  { echo "== fuzz $t for ${SECONDS_EACH} s (exit $rc) =="
    grep -E "DONE|^Done|stat::number_of_executed_units|stat::peak_rss|panicked|ERROR|SUMMARY|Test unit written" "$log" || true
  } | cat
  rm -f "$log"
  return "$rc"
}
status=0
pids=()
for t in "${TARGETS[@]}"; do
  run_one "$t" &
  pids+=("$!")
  if [ "${#pids[@]}" -ge "$JOBS" ]; then
    wait "${pids[0]}" || status=1
    pids=("${pids[@]:1}")
  fi
done
for p in "${pids[@]}"; do
  wait "$p" || status=1
done
exit "$status"
