#!/usr/bin/env bash
# Prints the path of a Python virtual environment holding the given pinned requirements,
# made once per machine in the cache directory and reused by every later run:
#   venv=$(scripts/venv.sh openapi "openapi-spec-validator==0.9.0")
# The cache is $SPECULA_CACHE_DIR (default ${XDG_CACHE_HOME:-~/.cache}/specula), outside
# the clone like the build cache. The environment's name carries a hash of its
# requirements, so a new pin makes a new one; a half-made one (no `.complete` mark, as
# after an interrupted install) is made again.
set -euo pipefail
name=${1:?usage: venv.sh NAME REQUIREMENT...}
shift
[ "$#" -gt 0 ] || { echo "usage: venv.sh NAME REQUIREMENT..." >&2; exit 2; }
cache=${SPECULA_CACHE_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/specula}
key=$( (python3 --version; printf '%s\n' "$@") | sha256sum | cut -c1-12)
dir="$cache/venv/$name-$key"
if [ ! -f "$dir/.complete" ]; then
  rm -rf "$dir"
  mkdir -p "$cache/venv"
  python3 -m venv "$dir" >&2
  if ! "$dir/bin/pip" install --quiet "$@" >"$dir/pip.log" 2>&1; then
    cat "$dir/pip.log" >&2
    rm -rf "$dir"
    exit 1
  fi
  touch "$dir/.complete"
fi
echo "$dir"
