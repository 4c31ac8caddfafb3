#!/usr/bin/env bash
# All tests on a fresh machine: set up, then lints and the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/setup.sh
hc_need_cargo
hc_need_apt_packages
if cargo clippy --version >/dev/null 2>&1; then
  cargo clippy --locked --workspace --all-targets -- -D warnings
else
  echo "setup: clippy is not installed; lints skipped (rustup component add clippy)"
fi
# Which SIMD packet kernels this CPU runs: crates/cast/tests/packet.rs and the agreement tests
# check every one of them against the scalar walk (and fail in CI if there is none).
flags=$(grep -m1 '^flags' /proc/cpuinfo 2>/dev/null || true)
kernels=""
[[ " $flags " == *" avx512f "* ]] && kernels="$kernels avx512"
[[ " $flags " == *" avx2 "* && " $flags " == *" f16c "* ]] && kernels="$kernels avx2"
echo "test.sh: packet kernels this CPU runs, each tested:${kernels:- none (scalar only)}"
cargo test --locked --workspace
