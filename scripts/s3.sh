#!/usr/bin/env bash
# Starts a throwaway S3-protocol server for the tests and prints the lines to eval:
#   eval "$(scripts/s3.sh start)"   # exports SPECULA_TEST_S3_URL, SPECULA_S3_DIR, AWS_*
#   scripts/s3.sh stop "$SPECULA_S3_DIR"
# The server is moto's S3 server (pinned, from PyPI, in a venv made once per machine by
# scripts/venv.sh, in the cache directory outside the clone), a separate
# process on a free loopback port speaking the S3 REST protocol over HTTP; the bucket
# `specula-test` is created in it, and each test takes a fresh prefix of it. The
# credentials are placeholders that moto accepts and the client signs requests with.
set -euo pipefail
MOTO_VERSION=5.2.7
case "${1:-}" in
  start)
    venv=$("$(dirname "$0")/venv.sh" moto "moto[server]==$MOTO_VERSION")
    dir=$(mktemp -d /tmp/specula-s3.XXXXXX)
    port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    "$venv/bin/moto_server" -H 127.0.0.1 -p "$port" >"$dir/server.log" 2>&1 &
    echo $! > "$dir/pid"
    # Wait for it to answer, then create the bucket (moto takes unsigned requests).
    python3 - "$port" <<'PY' \
      || { echo "the S3 server did not create the test bucket; its log:" >&2; cat "$dir/server.log" >&2; exit 1; }
import sys, time, urllib.request
url = f"http://127.0.0.1:{sys.argv[1]}/specula-test"
for _ in range(200):
    try:
        urllib.request.urlopen(urllib.request.Request(url, method="PUT"), timeout=2)
        sys.exit(0)
    except OSError:
        time.sleep(0.1)
sys.exit(1)
PY
    echo "export SPECULA_S3_DIR=$dir"
    echo "export SPECULA_TEST_S3_URL=s3://specula-test"
    echo "export AWS_ENDPOINT_URL=http://127.0.0.1:$port"
    echo "export AWS_ACCESS_KEY_ID=specula-test AWS_SECRET_ACCESS_KEY=specula-test AWS_REGION=us-east-1"
    ;;
  stop)
    dir=${2:?usage: s3.sh stop DIR}
    if [ -f "$dir/pid" ]; then kill "$(cat "$dir/pid")" 2>/dev/null || true; fi
    rm -rf "$dir"
    ;;
  *)
    echo "usage: s3.sh start | stop DIR" >&2
    exit 2
    ;;
esac
