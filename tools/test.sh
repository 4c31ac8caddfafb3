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
cargo test --locked --workspace
