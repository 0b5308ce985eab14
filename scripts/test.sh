#!/usr/bin/env bash
# The whole test suite, on a fresh machine: installs what the tests need, then runs
# formatting, lints, every test (unit, integration, HTTP handlers, end to end), and a
# smoke run of the README's first command (the release build docker/Dockerfile uses too).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is required (Rust 1.95 or newer)" >&2
  exit 1
fi
# The render tests run wgpu on the CPU through Mesa's lavapipe (Vulkan); the LP solvers
# are pure Rust and SQLite is compiled in.
if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
  echo "installing mesa-vulkan-drivers (lavapipe) for the render tests"
  sudo_cmd=""
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
fi
# The render tests run a second time on wgpu's GL backend (llvmpipe through EGL).
if ! ls /usr/lib/*/libEGL_mesa.so.0 >/dev/null 2>&1; then
  echo "installing libegl-mesa0 and libgl1-mesa-dri (llvmpipe) for the GL render tests"
  sudo_cmd=""
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
fi
# The Studio's smoke check opens its window on a virtual X server.
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "installing xvfb for the Studio smoke check"
  sudo_cmd=""
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq xvfb xauth >/dev/null
fi
# The reader tests compare with an independent numpy evaluation (brdf/tests/reference_eval.py).
if ! python3 -c "import numpy" >/dev/null 2>&1; then
  echo "installing numpy for the reference-evaluation tests"
  python3 -m pip install --quiet numpy
fi
rustup component add rustfmt clippy >/dev/null 2>&1 || true
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The API contract, committed as docs/openapi.json (the api test keeps it equal to what
# /v1/openapi.json serves), through a real OpenAPI 3.1 validator in a throwaway venv.
oas_venv=$(mktemp -d)
python3 -m venv "$oas_venv"
"$oas_venv/bin/pip" install --quiet "openapi-spec-validator==0.9.0"
"$oas_venv/bin/openapi-spec-validator" --schema 3.1 docs/openapi.json
rm -rf "$oas_venv"
# A throwaway PostgreSQL (scripts/postgres.sh) and S3-protocol server (scripts/s3.sh)
# for the store suite, which runs on SQLite + files and on PostgreSQL + S3, and for the
# worker-process test; both stopped on every exit path.
eval "$(./scripts/postgres.sh start)"
trap './scripts/postgres.sh stop "$SPECULA_PG_DIR"' EXIT
eval "$(./scripts/s3.sh start)"
trap './scripts/postgres.sh stop "$SPECULA_PG_DIR"; ./scripts/s3.sh stop "$SPECULA_S3_DIR"' EXIT
export SPECULA_REQUIRE_POSTGRES=1 SPECULA_REQUIRE_S3=1
cargo test --workspace --locked
./scripts/postgres.sh stop "$SPECULA_PG_DIR"
./scripts/s3.sh stop "$SPECULA_S3_DIR"
trap - EXIT
unset SPECULA_TEST_POSTGRES_URL SPECULA_REQUIRE_POSTGRES SPECULA_TEST_S3_URL SPECULA_REQUIRE_S3
unset AWS_ENDPOINT_URL AWS_ACCESS_KEY_ID AWS_SECRET_ACCESS_KEY AWS_REGION
# The renderer's tests again on wgpu's GL backend, which binds textures and samplers
# differently (the default adapter above is lavapipe's Vulkan).
WGPU_BACKEND=gl cargo test --workspace --locked --test gpu --test plots --test shaders
# The feature matrix: the numerics with each LP backend alone (good_lp needs one): clippy,
# the library's tests and the DCA's, where that backend solves every LP; and the typed
# client without the Studio (what a user of the API library compiles: no eframe).
for lp in lp-microlp lp-clarabel; do
  cargo clippy -p specula-brdf --no-default-features --features "$lp" --all-targets --locked -- -D warnings
  cargo test -p specula-brdf --no-default-features --features "$lp" --locked --lib --test dca
done
cargo clippy -p specula-client --no-default-features --all-targets --locked -- -D warnings
# Every measurement parser under libFuzzer, briefly (scripts/fuzz-smoke.sh).
./scripts/fuzz-smoke.sh

# The README's first command: the release build, then the server on embedded defaults.
cargo build --release --locked -p specula-server -p specula-client
target=${CARGO_TARGET_DIR:-target}/release
data=$(mktemp -d)
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$target/specula-server" --bind "127.0.0.1:$port" --data-dir "$data" --demo false > "$data/server.log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true; rm -rf "$data"' EXIT
for _ in $(seq 1 50); do
  if "$target/specula" --server "http://127.0.0.1:$port" ls > /dev/null 2>&1; then
    echo "smoke: the release server answers on 127.0.0.1:$port"
    cat > "$data/scene.json" <<'JSON'
{"width_px": 64, "height_px": 64,
 "objects": [{"geometry": {"kind": "shader_ball"},
              "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2", "kd": "0.3"}}}]}
JSON
    "$target/specula" --server "http://127.0.0.1:$port" preview --remote --scene-file "$data/scene.json" -o "$data/smoke.png"
    echo "smoke: the release server renders previews"
    "$target/specula" highlight new --shape clover -o "$data/clover.json"
    id=$("$target/specula" --server "http://127.0.0.1:$port" highlight push "$data/clover.json")
    "$target/specula" --server "http://127.0.0.1:$port" preview "$id" --size 64 -o "$data/clover.png"
    echo "smoke: the release server stores and renders highlight assets"
    # The Studio opens the pushed highlight in its 3-D viewer, which renders on the
    # window's own wgpu device and draws through egui_wgpu.
    studio=$(XDG_CONFIG_HOME="$data" SPECULA_STUDIO_EXIT_AFTER_FRAMES=5 timeout 120 \
      xvfb-run -a "$target/specula" --server "http://127.0.0.1:$port" studio --open "$id" 2>&1) \
      || { echo "$studio" >&2; exit 1; }
    echo "$studio" | tail -n 2
    if ! echo "$studio" | grep -q "viewer: [1-9][0-9]* renders (egui_wgpu on"; then
      echo "smoke: the Studio's viewer did not render through egui_wgpu" >&2
      exit 1
    fi
    test -s "$data/specula/studio.json"
    echo "smoke: Specula Studio opens under Xvfb, renders its viewer through egui_wgpu and keeps its settings"
    exit 0
  fi
  sleep 0.2
done
echo "smoke: the release server did not answer; its log:" >&2
cat "$data/server.log" >&2
exit 1
