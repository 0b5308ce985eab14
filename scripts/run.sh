#!/usr/bin/env bash
# The main job on embedded defaults: build and start the Specula server on
# 127.0.0.1:8080 with its embedded store in ./specula-data. At first start it fits a
# small demo library from generated measurements (a few seconds). Stop with Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p specula-server -p specula-client
target=${CARGO_TARGET_DIR:-target}/release
echo "the CLI is $target/specula (try: $target/specula ls)"
exec "$target/specula-server" --bind "${SPECULA_BIND:-127.0.0.1:8080}" --data-dir "${SPECULA_DATA_DIR:-./specula-data}"
