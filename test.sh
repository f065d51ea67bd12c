#!/usr/bin/env bash
# Runs every test of the project:
#  1. the Rust workspace: unit tests next to the math, integration tests across the MAVLink link,
#     tests that run the real binaries;
#  2. the real-client suite: pymavlink, MAVSDK-Python (both forms) and MAVProxy against the real
#     vehicle-sim binary, from a virtual environment this script creates with pinned packages.
# Needs only the Rust toolchain and Python 3.
set -euo pipefail
cd "$(dirname "$0")"

echo "== cargo build (the binaries the tests run) =="
cargo build --workspace --bins --locked

echo "== cargo test (workspace) =="
cargo test --workspace --all-targets --locked

echo "== Python real-client suite =="
PY="${PYTHON:-python3}"
VENV=.venv
REQ=tests/python/requirements.txt
want=$(sha256sum "$REQ" | cut -d' ' -f1)
if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$VENV/.requirements.sha256" 2>/dev/null)" != "$want" ]; then
    echo "creating $VENV from $REQ (pinned)"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV"
    "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$REQ"
    echo "$want" > "$VENV/.requirements.sha256"
fi
VEHICLE_SIM_BIN="$PWD/target/debug/vehicle-sim" "$VENV/bin/python" -m pytest tests/python -q -p no:cacheprovider
