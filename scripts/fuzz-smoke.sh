#!/usr/bin/env bash
# A short, bounded libFuzzer run of every measurement parser, of the highlight asset
# reader and of the API's JSON bodies (fuzz/fuzz_targets/*): each
# target runs for FUZZ_SECONDS (default 10) from a seed corpus of the real files and
# generated fixtures; a crash fails the script. The targets are built once by
# `cargo fuzz build` (release, AddressSanitizer, coverage) and then run straight from
# the build, FUZZ_JOBS (default: the core count) at a time. Longer runs:
#   cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run sniff
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${FUZZ_SECONDS:-10}
if ! command -v cargo-fuzz >/dev/null 2>&1; then
  echo "installing cargo-fuzz"
  cargo install cargo-fuzz --locked --quiet
fi
# libFuzzer's sanitizer flags need unstable options; the project's one toolchain is stable.
export RUSTC_BOOTSTRAP=1
corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
mkdir -p "$corpus/seed"
cp ../shared/data/paper_white_rgb.bsdf ../shared/data/acryl_blue.brdf "$corpus/seed/" 2>/dev/null || true
printf 'SOURCE x\nNUM_POINTS 1\nVARS theta_i,phi_i,theta_s,phi_s,R,G,B\n0.1,0,0.2,3.1,0.5,0.5,0.5\n' > "$corpus/seed/a.astm"
printf '0.1 0 0.2 3.1 0.5 0.5 0.5\n' > "$corpus/seed/t.txt"
printf '# num wls\n3\n400 500 600\n0.1 0 0.2 3.1 0.5 0.5 0.5\n' > "$corpus/seed/c.brdf"
printf '{"measurement":"ab","coeffs":8,"tags":["x"]}' > "$corpus/seed/fit.json"
printf '{"width_px":8,"height_px":8,"objects":[{"geometry":{"kind":"sphere"},"material":{"kind":"analytic","model":"ggx"}}]}' > "$corpus/seed/scene.json"
printf '{"name":"n","tags":["a"],"base_version":1}' > "$corpus/seed/patch.json"
printf '{"edits":[{"op":"scale","factor":0.5},{"op":"fit_stroke","key":"n","points":[[0.1,0],[0,0.1],[-0.1,0]]}]}' > "$corpus/seed/edits.json"
cd fuzz
cargo fuzz build --release 2>&1 | tail -1
# Where cargo fuzz put them: the target directory (CARGO_TARGET_DIR, or fuzz/target)
# under the host triple it builds for.
triple=$(rustc -vV | sed -n 's/^host: //p')
bin_dir="${CARGO_TARGET_DIR:-target}/$triple/release"
jobs=${FUZZ_JOBS:-$(nproc)}
run_target() {
  local target=$1 log="$corpus/$1.log"
  mkdir -p "$corpus/$target" "$corpus/$target.artifacts"
  cp "$corpus"/seed/* "$corpus/$target/"
  # The flags are cargo fuzz run's, with its artifact prefix moved into the temporary dir.
  if ! "$bin_dir/$target" -artifact_prefix="$corpus/$target.artifacts/" \
    -max_total_time="$seconds" -max_len=1048576 -rss_limit_mb=4096 "$corpus/$target" \
    > "$log" 2>&1; then
    tail -40 "$log" >&2
    echo "fuzz: $target failed" >&2
    return 1
  fi
  echo "fuzz: $target for ${seconds}s: $(grep -E "^Done [0-9]+ runs" "$log" || tail -1 "$log")"
}
pids=()
failed=0
for target in $(cargo fuzz list); do
  test -x "$bin_dir/$target" || { echo "fuzz: no binary for $target in $bin_dir" >&2; exit 1; }
  run_target "$target" &
  pids+=($!)
  if [ "${#pids[@]}" -ge "$jobs" ]; then
    wait "${pids[0]}" || failed=1
    pids=("${pids[@]:1}")
  fi
done
for pid in "${pids[@]}"; do wait "$pid" || failed=1; done
if [ "$failed" -ne 0 ]; then
  echo "fuzz: a target crashed (its log is above)" >&2
  exit 1
fi
echo "fuzz: every target ran ${seconds}s without a crash"
