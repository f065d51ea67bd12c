#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 30) each, side by side, from the checked-in seeds (fuzz/seeds/)
# and the working corpus (fuzz/corpus/, not checked in), and prints libFuzzer's final figures.
# FUZZ_PROFILE=dev builds unoptimized, with overflow checks: it builds in half the time and runs
# 14-70 times fewer inputs a second, which suits a smoke run (CI's); a search wants the default,
# release.
# Needs only the nightly toolchain (rustup has it here): the targets are built with the flags
# cargo-fuzz 0.13 passes for `-s none` (libFuzzer's coverage instrumentation, `--cfg fuzzing`),
# so nothing has to be installed first (installing cargo-fuzz took a fresh CI machine a minute).
# Exits non-zero on the first crash; the input is in fuzz/artifacts/<target>/.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_EACH="${1:-30}"
TRIPLE="$(rustc +nightly -vV | sed -n 's/^host: //p')"
# No sanitizer: every crate of ours forbids unsafe code; this keeps libFuzzer's coverage
# guidance and runs several times faster than AddressSanitizer.
RUSTFLAGS="${RUSTFLAGS:-} -Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4"
RUSTFLAGS+=" -Cllvm-args=-sanitizer-coverage-inline-8bit-counters"
RUSTFLAGS+=" -Cllvm-args=-sanitizer-coverage-pc-table"
RUSTFLAGS+=" -Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing"
RUSTFLAGS+=" -Cllvm-args=-simplifycfg-branch-fold-threshold=0"
case "$TRIPLE" in *-linux-*) RUSTFLAGS+=" -Cllvm-args=-sanitizer-coverage-stack-depth" ;; esac
case "${FUZZ_PROFILE:-release}" in
  # One codegen unit: the coverage passes otherwise stop ThinLTO from inlining (cargo-fuzz's
  # reason, the same choice).
  release) PROFILE=release; ARGS=(--release); RUSTFLAGS+=" -Ccodegen-units=1" ;;
  dev) PROFILE=debug; ARGS=(); RUSTFLAGS+=" -Cdebug-assertions" ;;
  *) echo "FUZZ_PROFILE is release or dev, not ${FUZZ_PROFILE}" >&2; exit 2 ;;
esac
export RUSTFLAGS
# --target: so that the flags reach our code and not the build scripts.
cargo +nightly build --locked --bins --target "$TRIPLE" "${ARGS[@]}"
BIN="${CARGO_TARGET_DIR:-target}/$TRIPLE/$PROFILE"
# The targets run side by side, one per core (FUZZ_JOBS to change it): each still gets SECONDS of
# its own, and the whole run takes a core's share of the total.
JOBS="${FUZZ_JOBS:-$(nproc)}"
TARGETS=(vehicle_ingress offboard_intake peer_table client_bookkeeping address config_toml tlog_replay)
run_one() {
  local t="$1" log
  log="$(mktemp)"
  mkdir -p "corpus/$t"
  set +e
  mkdir -p "artifacts/$t"
  "$BIN/$t" -artifact_prefix="artifacts/$t/" -max_total_time="$SECONDS_EACH" \
    -print_final_stats=1 "corpus/$t" "seeds/$t" >"$log" 2>&1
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
