#!/usr/bin/env bash
# The fuzzer (fuzz/main.rs) built with SanitizerCoverage's edge counters, so that it is
# coverage-guided, and with overflow checks and debug assertions, so that an arithmetic overflow
# on a crafted file is a finding too. Stable rustc; its own target directory, since every crate
# is instrumented. Arguments go to the fuzzer:
#
#   scripts/fuzz_coverage.sh --seconds 60 [--target NAME] [--seed 7]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=target/fuzz-coverage
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=3 -Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cdebug-assertions -Coverflow-checks"
# An explicit --target keeps the flags off build scripts and proc macros, which run on the host
# without the fuzzer's counters.
HOST=$(rustc -vV | sed -n 's/^host: //p')
exec cargo run --release --target "$HOST" --example fuzz -- "$@"
