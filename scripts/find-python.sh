#!/usr/bin/env bash
# Print the path of a Python 3.12 interpreter: python3.12 on PATH, else pyenv's newest 3.12.
set -u
is312() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; }
if command -v python3.12 >/dev/null 2>&1 && is312 python3.12; then
  command -v python3.12; exit 0
fi
for root in "${PYENV_ROOT:-}" "$HOME/.pyenv" /root/.pyenv; do
  [ -n "$root" ] || continue
  for py in $(ls -d "$root"/versions/3.12.*/bin/python3.12 2>/dev/null | sort -V -r); do
    if is312 "$py"; then echo "$py"; exit 0; fi
  done
done
echo "no Python 3.12 found: install it (e.g. pyenv install 3.12) or put python3.12 on PATH" >&2
exit 1
