#!/usr/bin/env bash
# Debian's chromium for the browser tests (tests/annotate/test_web_browser.py drives it with Playwright's Python API;
# Playwright's own browser download is never used). Quick when it is installed already.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "no chromium and no apt-get: install a Chromium and put it on PATH (or set GRM_CHROMIUM)" >&2
    exit 1
fi
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends chromium
