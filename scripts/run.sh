#!/usr/bin/env bash
# The main job on embedded defaults: build and start the Specula server on
# 127.0.0.1:8080 with its embedded store in ./specula-data. At first start it fits a
# small demo library from generated measurements (a few seconds). Stop with Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
# Previews render on the GPU path through any Vulkan/GL driver (Mesa's lavapipe on a
# machine without a GPU); without one the server falls back to its CPU renderer.
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 && [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "installing mesa-vulkan-drivers so that previews use the wgpu path"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null || true
fi
cargo build --release --locked -p specula-server -p specula-client
target=${CARGO_TARGET_DIR:-target}/release
echo "the CLI is $target/specula (try: $target/specula ls)"
exec "$target/specula-server" --bind "${SPECULA_BIND:-127.0.0.1:8080}" --data-dir "${SPECULA_DATA_DIR:-./specula-data}"
