#!/usr/bin/env bash
# The guardrails, each failing on any warning: Rust formatting, clippy on every
# target, the API docs, and ruff on the Python (settings in pyproject.toml).
# Needs scripts/setup.sh first (ruff is in .venv).
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --all --check
# --release: the build scripts (bindgen, libtorch's C++ wrapper) are the ones
# `cargo test --release` runs, so they are not built twice.
cargo clippy --workspace --all-targets --release -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release
.venv/bin/ruff check scripts python/shellflip
echo "lint: ok"
