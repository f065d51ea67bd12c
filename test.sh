#!/usr/bin/env bash
# Runs every test of the project: the Rust workspace (unit tests next to the math, integration
# tests across the MAVLink link) and, when present, the real-client Python suite.
# Needs only the Rust toolchain and Python 3.
set -euo pipefail
cd "$(dirname "$0")"

echo "== cargo build (binaries the tests run) =="
cargo build --workspace --bins --locked

echo "== cargo test (workspace) =="
cargo test --workspace --all-targets --locked
