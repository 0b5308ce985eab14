#!/usr/bin/env bash
# The main job on embedded defaults: build the `specula` CLI, synthesise a GGX
# material as a full MERL file, fit it (curves form, 10 coefficients per curve) and
# evaluate the fitted material. Outputs land in ./specula-data/.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p specula-client
bin=${CARGO_TARGET_DIR:-target}/release/specula
mkdir -p specula-data
"$bin" synth ggx --alpha 0.01 --kd 0.05 -o specula-data/ggx-0.01.binary
"$bin" inspect specula-data/ggx-0.01.binary
"$bin" fit specula-data/ggx-0.01.binary -o specula-data/ggx-0.01.isf.json
printf '0.3 0 0.3 3.141592653589793\n0.5 0.2 0.4 2.0\n' > specula-data/directions.txt
echo "BRDF (r g b, sr^-1) at specula-data/directions.txt:"
"$bin" eval specula-data/ggx-0.01.isf.json --directions specula-data/directions.txt
