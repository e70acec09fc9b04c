#!/usr/bin/env bash
# The test command of hik (README.md): every test of the workspace, in debug and in release.
# Zero-allocation tests must hold in both builds; shared-data tests skip with a visible message
# when ../shared is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== tests, debug build"
cargo test --workspace
echo "== tests, release build (profile ci-release)"
cargo test --workspace --profile ci-release
