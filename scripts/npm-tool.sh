#!/usr/bin/env bash
# Prints the path of a directory whose node_modules holds the given pinned npm package,
# installed once per machine in the cache directory (as scripts/venv.sh makes Python
# venvs) with the machine's Node.js and npm:
#   dir=$(scripts/npm-tool.sh gltf-validator "gltf-validator@2.0.0-dev.3.10")
# A half-made one (no `.complete` mark) is made again.
set -euo pipefail
name=${1:?usage: npm-tool.sh NAME PACKAGE@VERSION...}
shift
[ "$#" -gt 0 ] || { echo "usage: npm-tool.sh NAME PACKAGE@VERSION..." >&2; exit 2; }
command -v npm >/dev/null 2>&1 || { echo "npm-tool.sh: Node.js and npm are required" >&2; exit 1; }
cache=${SPECULA_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/specula}
key=$( (node --version; printf '%s\n' "$@") | sha256sum | cut -c1-12)
dir="$cache/npm/$name-$key"
if [ ! -f "$dir/.complete" ]; then
  rm -rf "$dir"
  mkdir -p "$dir"
  if ! (cd "$dir" && npm install --silent --no-audit --no-fund --no-save "$@") >"$dir/npm.log" 2>&1; then
    cat "$dir/npm.log" >&2
    rm -rf "$dir"
    exit 1
  fi
  touch "$dir/.complete"
fi
echo "$dir"
