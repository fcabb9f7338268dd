#!/usr/bin/env bash
# Every test: the Rust tests (`cargo test`, from committed fixtures, no PyTorch), then the Python
# package's: it is built from python/ into a virtual environment of its own and checked against
# the release binary's `glam predict` and `glam eval` (and glam.cluster on a local Ray).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test
cargo build --release --bin glam
VENV=${GLAM_TEST_VENV:-target/python-venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
# One target folder for both crates: the engine's release build is reused by the extension's.
CARGO_TARGET_DIR="$PWD/target" "$VENV/bin/python" -m pip install --quiet ./python numpy pytest gymnasium "ray==2.60.0"
"$VENV/bin/python" -m pytest -q python/tests
