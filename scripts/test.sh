#!/usr/bin/env bash
# The whole test suite, on a fresh machine: installs what the tests need, then runs
# formatting, lints, every test (unit, integration, HTTP handlers, end to end), the
# feature matrix, the fuzz smoke run and a smoke run of the README's first command.
#
# Lean by construction (docs/benchmarks.md, "The test command"): every source is
# compiled once for the tests, and clippy lints the workspace's crates in that same
# build (clippy-driver as cargo's workspace wrapper, `-D warnings`), so no separate
# check pass of the ~430 dependencies runs; the feature matrix is clippy in check mode
# plus the LP tests run on that build with one backend at a time; the smoke checks run
# the binaries the test build made; Python tools live in venvs made once per machine
# under $SPECULA_CACHE_DIR. Each step's wall time is printed at the end (and written to
# $SPECULA_STEP_TIMES when set).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is required (Rust 1.95 or newer)" >&2
  exit 1
fi
export SPECULA_CACHE_DIR=${SPECULA_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/specula}
target_dir=${CARGO_TARGET_DIR:-target}

# ---- step timing and cleanup ------------------------------------------------------
step_names=()
step_secs=()
started=$SECONDS
step() {
  local name=$1 t0=$SECONDS
  shift
  echo "::: $name"
  "$@"
  step_names+=("$name")
  step_secs+=("$((SECONDS - t0))")
  echo "::: $name: $((SECONDS - t0)) s"
}
cleanups=()
finish() {
  local rc=$?
  for c in "${cleanups[@]}"; do eval "$c" || true; done
  echo
  echo "step times (s):"
  for i in "${!step_names[@]}"; do printf '  %-32s %6d\n' "${step_names[$i]}" "${step_secs[$i]}"; done
  printf '  %-32s %6d\n' "total" "$((SECONDS - started))"
  if [ -n "${SPECULA_STEP_TIMES:-}" ]; then
    for i in "${!step_names[@]}"; do echo "${step_names[$i]} ${step_secs[$i]}"; done > "$SPECULA_STEP_TIMES"
    echo "total $((SECONDS - started))" >> "$SPECULA_STEP_TIMES"
  fi
  exit "$rc"
}
trap finish EXIT

# ---- what the tests need ----------------------------------------------------------
install() {
  # Mesa's lavapipe (Vulkan) and llvmpipe (GL through EGL) for the render tests, Xvfb
  # for the Studio's smoke check, PostgreSQL for the store suite: one apt-get for what
  # is missing.
  local pkgs=()
  ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || pkgs+=(mesa-vulkan-drivers libvulkan1)
  ls /usr/lib/*/libEGL_mesa.so.0 >/dev/null 2>&1 || pkgs+=(libegl1 libegl-mesa0 libgl1-mesa-dri)
  command -v xvfb-run >/dev/null 2>&1 || pkgs+=(xvfb xauth)
  ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || pkgs+=(postgresql)
  if [ "${#pkgs[@]}" -gt 0 ]; then
    echo "installing ${pkgs[*]}"
    local sudo_cmd=""
    if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
    $sudo_cmd apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${pkgs[@]}" >/dev/null
  fi
  # The reader tests compare with an independent numpy evaluation (brdf/tests/reference_eval.py).
  if ! python3 -c "import numpy" >/dev/null 2>&1; then
    echo "installing numpy for the reference-evaluation tests"
    python3 -m pip install --quiet numpy
  fi
  # The fuzz smoke run's cargo-fuzz, once per machine (into cargo's bin directory).
  if ! command -v cargo-fuzz >/dev/null 2>&1; then
    echo "installing cargo-fuzz"
    cargo install cargo-fuzz --locked --quiet
  fi
  # The Python tools, in venvs made once per machine; where they are new, pip works in
  # the background while the build runs (venvs_ready waits for it).
  venv_log=$(mktemp)
  cleanups+=("rm -f '$venv_log' '$venv_log.err'")
  ( ./scripts/venv.sh openapi "openapi-spec-validator==0.9.0" \
    && ./scripts/venv.sh moto "moto[server]==5.2.7" \
    && ./scripts/venv.sh mitsuba "mitsuba==3.9.1" "numpy==2.4.6" \
    && ./scripts/venv.sh interchange "materialx==1.39.5" "usd-core==26.11" \
    && ./scripts/npm-tool.sh gltf-validator "gltf-validator@2.0.0-dev.3.10" ) > "$venv_log" 2> "$venv_log.err" &
  venv_pid=$!
  rustup component add rustfmt clippy >/dev/null 2>&1 || true
}
step install install
step fmt cargo fmt --all --check

# ---- the build, linted ------------------------------------------------------------
# clippy-driver is the workspace's rustc for every cargo command below: it compiles
# (dependencies go through plain rustc, as under `cargo clippy`) and denies warnings, so
# the build the tests run is the lint of --all-targets, benches included.
export RUSTC_WORKSPACE_WRAPPER
RUSTC_WORKSPACE_WRAPPER=$(rustup which clippy-driver 2>/dev/null || command -v clippy-driver)
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
step "build + clippy" cargo test --workspace --locked --all-targets --no-run

# The feature matrix (clippy in check mode, which shares nothing with the build but is
# cheap): the numerics with each LP backend alone (good_lp needs one), and the typed
# client without the Studio (what a user of the API library compiles: no eframe).
feature_matrix_lints() {
  for lp in lp-microlp lp-clarabel; do
    cargo clippy -p specula-brdf --no-default-features --features "$lp" --all-targets --locked -- -D warnings
  done
  cargo clippy -p specula-client --no-default-features --all-targets --locked -- -D warnings
}
step "clippy feature matrix" feature_matrix_lints

# The API contract, committed as docs/openapi.json (the api test keeps it equal to what
# /v1/openapi.json serves), through a real OpenAPI 3.1 validator.
venvs_ready() {
  if ! wait "$venv_pid"; then
    cat "$venv_log.err" >&2
    echo "making the Python tools' venvs failed" >&2
    return 1
  fi
  oas_venv=$(sed -n 1p "$venv_log")
  mitsuba_venv=$(sed -n 3p "$venv_log")
  interchange_venv=$(sed -n 4p "$venv_log")
  gltf_validator_dir=$(sed -n 5p "$venv_log")
}
step "venvs ready" venvs_ready
step "openapi validator" "$oas_venv/bin/openapi-spec-validator" --schema 3.1 docs/openapi.json

# ---- the tests --------------------------------------------------------------------
# A throwaway PostgreSQL (scripts/postgres.sh) and S3-protocol server (scripts/s3.sh)
# for the store suite, which runs on SQLite + files and on PostgreSQL + S3, and for the
# worker-process test; both stopped on every exit path.
services_up() {
  eval "$(./scripts/postgres.sh start)"
  cleanups+=('./scripts/postgres.sh stop "$SPECULA_PG_DIR"')
  eval "$(./scripts/s3.sh start)"
  cleanups+=('./scripts/s3.sh stop "$SPECULA_S3_DIR"')
}
step "postgres + s3 up" services_up
# cargo-nextest runs the test binaries side by side (one process a test, as many at once
# as there are cores) where `cargo test` runs them one after the other: 242 s against
# 379 s here (docs/benchmarks.md). Without it, cargo test runs them; doctests run through cargo test either way.
if cargo nextest --version >/dev/null 2>&1; then nextest=1; else nextest=0; fi
workspace_tests() {
  export SPECULA_REQUIRE_POSTGRES=1 SPECULA_REQUIRE_S3=1
  if [ "$nextest" -eq 1 ]; then
    cargo nextest run --workspace --locked --no-fail-fast
    cargo test --workspace --locked --doc
  else
    cargo test --workspace --locked --no-fail-fast
  fi
  unset SPECULA_REQUIRE_POSTGRES SPECULA_REQUIRE_S3
}
step "workspace tests" workspace_tests
# (Stopping twice is harmless: the cleanups at exit do it again.)
./scripts/postgres.sh stop "$SPECULA_PG_DIR"
./scripts/s3.sh stop "$SPECULA_S3_DIR"
unset SPECULA_TEST_POSTGRES_URL SPECULA_TEST_S3_URL
unset AWS_ENDPOINT_URL AWS_ACCESS_KEY_ID AWS_SECRET_ACCESS_KEY AWS_REGION

# The renderer's tests again on wgpu's GL backend, which binds textures and samplers
# differently (the default adapter above is lavapipe's Vulkan).
gl_tests() {
  if [ "$nextest" -eq 1 ]; then
    WGPU_BACKEND=gl cargo nextest run --workspace --locked --no-fail-fast \
      -E 'package(specula-render) & (binary(gpu) | binary(plots) | binary(shaders))'
  else
    WGPU_BACKEND=gl cargo test --workspace --locked --test gpu --test plots --test shaders
  fi
}
step "render tests on GL" gl_tests

# Specula against a reference renderer: Mitsuba 3 (scalar_rgb) renders the same sphere
# scenes as `specula preview --linear` (Lambert, every analytic model from its published
# formula, the RGL files through Mitsuba's own `measured` plugin, two furnace tests);
# tests/reference/mitsuba_harness.py compares them per pixel, writes the figures of
# docs/validation.md (to $SPECULA_VALIDATION_DIR, default the target dir) and fails on a
# case past its bound.
reference_renderer() {
  "$mitsuba_venv/bin/python" tests/reference/mitsuba_harness.py \
    --specula "$target_dir/debug/specula" --data ../shared/data \
    --out "${SPECULA_VALIDATION_DIR:-$target_dir/validation}"
}
step "reference renderer (Mitsuba 3)" reference_renderer

# Exports that studio tools load, checked by those tools: every demo material of a
# fresh server and every shared real file, as MaterialX (validate() with the standard
# libraries, GLSL generation), glTF (the Khronos glTF-Validator: 0 errors, 0 warnings)
# and USD (usd-core's UsdValidation; the MaterialX network against MaterialX's node
# definitions); tests/reference/exports_check.py, figures in docs/exports.md.
exports_checked() {
  "$interchange_venv/bin/python" tests/reference/exports_check.py \
    --bin "$target_dir/debug" --data ../shared/data --node-modules "$gltf_validator_dir" \
    --out "${SPECULA_VALIDATION_DIR:-$target_dir/validation}"
}
step "exports through their tools" exports_checked

# The feature matrix's tests: the library's tests and the DCA's with each LP backend
# alone, on the build above, as a build with that backend alone runs them
# (SPECULA_LP_BACKENDS: no other backend is the default, the fallback or solvable).
lp_alone_tests() {
  for lp in microlp clarabel; do
    echo "LP backend alone: $lp"
    if [ "$nextest" -eq 1 ]; then
      SPECULA_LP_BACKENDS=$lp cargo nextest run --workspace --locked --no-fail-fast \
        -E 'package(specula-brdf) & (kind(lib) | binary(dca))'
    else
      # -p narrows cargo's feature unification, so this builds specula-brdf once more.
      SPECULA_LP_BACKENDS=$lp cargo test -p specula-brdf --locked --lib --test dca
    fi
  done
}
step "LP backends alone" lp_alone_tests

# Every measurement parser under libFuzzer, briefly (scripts/fuzz-smoke.sh).
# The fuzz crate is its own workspace, built with its own flags: plain rustc there.
step "fuzz smoke" env -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS ./scripts/fuzz-smoke.sh

# ---- the README's first command -----------------------------------------------------
# The server on embedded defaults, the CLI against it and the Studio under Xvfb, from the
# binaries the test build made (the README's `cargo build --release` differs only in
# profile).
smoke() {
  local bin="$target_dir/debug" data port
  data=$(mktemp -d)
  port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  "$bin/specula-server" --bind "127.0.0.1:$port" --data-dir "$data" --demo false > "$data/server.log" 2>&1 &
  server=$!
  cleanups+=("kill $server 2>/dev/null; rm -rf '$data'")
  local up=0
  for _ in $(seq 1 100); do
    if "$bin/specula" --server "http://127.0.0.1:$port" ls > /dev/null 2>&1; then up=1; break; fi
    sleep 0.2
  done
  if [ "$up" -ne 1 ]; then
    echo "smoke: the server did not answer; its log:" >&2
    cat "$data/server.log" >&2
    return 1
  fi
  echo "smoke: the server answers on 127.0.0.1:$port"
  cat > "$data/scene.json" <<'JSON'
{"width_px": 64, "height_px": 64,
 "objects": [{"geometry": {"kind": "shader_ball"},
              "material": {"kind": "analytic", "model": "ggx", "params": {"alpha": "0.2", "kd": "0.3"}}}]}
JSON
  "$bin/specula" --server "http://127.0.0.1:$port" preview --remote --scene-file "$data/scene.json" -o "$data/smoke.png"
  echo "smoke: the server renders previews"
  "$bin/specula" highlight new --shape clover -o "$data/clover.json"
  local id studio
  id=$("$bin/specula" --server "http://127.0.0.1:$port" highlight push "$data/clover.json")
  "$bin/specula" --server "http://127.0.0.1:$port" preview "$id" --size 64 -o "$data/clover.png"
  echo "smoke: the server stores and renders highlight assets"
  # The Studio opens the pushed highlight in its 3-D viewer, which renders on the
  # window's own wgpu device and draws through egui_wgpu.
  studio=$(XDG_CONFIG_HOME="$data" SPECULA_STUDIO_EXIT_AFTER_FRAMES=5 timeout 120 \
    xvfb-run -a "$bin/specula" --server "http://127.0.0.1:$port" studio --open "$id" 2>&1) \
    || { echo "$studio" >&2; return 1; }
  echo "$studio" | tail -n 2
  if ! echo "$studio" | grep -q "viewer: [1-9][0-9]* renders (egui_wgpu on"; then
    echo "smoke: the Studio's viewer did not render through egui_wgpu" >&2
    return 1
  fi
  test -s "$data/specula/studio.json"
  echo "smoke: Specula Studio opens under Xvfb, renders its viewer through egui_wgpu and keeps its settings"
}
step "smoke (server, CLI, Studio)" smoke
