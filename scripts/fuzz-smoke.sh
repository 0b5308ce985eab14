#!/usr/bin/env bash
# A short, bounded libFuzzer run of every measurement parser, of the highlight asset
# reader and of the API's JSON bodies (fuzz/fuzz_targets/*): each
# target runs for FUZZ_SECONDS (default 10) from a seed corpus of the real files and
# generated fixtures; a crash fails the script. Longer runs:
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
for target in $(cargo fuzz list); do
  mkdir -p "$corpus/$target"
  cp "$corpus"/seed/* "$corpus/$target/"
  echo "fuzz: $target for ${seconds}s"
  log="$corpus/$target.log"
  if ! cargo fuzz run "$target" "$corpus/$target" -- -max_total_time="$seconds" -max_len=1048576 -rss_limit_mb=4096 > "$log" 2>&1; then
    tail -40 "$log" >&2
    echo "fuzz: $target failed" >&2
    exit 1
  fi
  grep -E "^Done [0-9]+ runs" "$log" || tail -1 "$log"
done
echo "fuzz: every target ran ${seconds}s without a crash"
