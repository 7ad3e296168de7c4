#!/usr/bin/env bash
# The report page in a real browser: a tiny run's report opened from disk by headless Chromium
# (Debian's package, installed here if missing), whose screenshot must not be blank and whose
# every image must exist.
#   scripts/report-check.sh BINARY
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(realpath "${1:?usage: $0 path/to/iterdiayn-gpu}")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! command -v chromium >/dev/null; then
    sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends chromium >/dev/null
fi
"$bin" train --env mountain-car --envs 2 --episodes 8 --max-episode-steps 40 --hidden 16 --batch 16 \
    --skills 3 --max-skills 5 --device cpu --env-threads 1 --out "$tmp/run" 2>/dev/null
"$bin" report "$tmp/run" --out "$tmp/report" --max-episode-steps 40 >/dev/null
# As root Chromium needs --no-sandbox; the software renderer needs no GPU.
chromium --headless --no-sandbox --disable-gpu --screenshot="$tmp/shot.png" --window-size=1200,900 \
    "file://$tmp/report/index.html" >/dev/null 2>&1
python3 scripts/check_screenshot.py "$tmp/shot.png" "$tmp/report/index.html"
