#!/usr/bin/env bash
# Sets up everything lightgap needs on a fresh machine, and nothing twice:
#   .venv with the package and its test extras (reinstalled only when pyproject.toml changes),
#   a system libLLVM >= 17 for Mitsuba's fast LLVM variant (installed with apt-get when run as root
#   on Debian/Ubuntu; otherwise we say what to install and Mitsuba falls back to its scalar variant),
#   and, for the tests, Debian's chromium for the browser tests of the HTML report.
# Usage: tools/bootstrap.sh run|test
set -euo pipefail
cd "$(dirname "$0")/.."
purpose="${1:-run}"
say() { printf 'lightgap setup: %s\n' "$*" >&2; }

# --- Python >= 3.11 -----------------------------------------------------------------------------
python=""
for candidate in python3.13 python3.12 python3.11 python3; do
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; then
    python="$candidate"; break
  fi
done
if [ -z "$python" ]; then
  say "Python >= 3.11 is required (found: $(python3 --version 2>&1 || echo none))."
  exit 1
fi

# --- the virtual environment and the package ----------------------------------------------------
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null; then
  say "creating .venv with $($python --version)"
  rm -rf .venv
  if ! "$python" -m venv .venv 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
      say "installing python3-venv"
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
      "$python" -m venv .venv
    else
      say "cannot create a virtual environment: install python3-venv"; exit 1
    fi
  fi
fi
stamp=".venv/.lightgap-installed"
want="$(cat pyproject.toml | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ] || ! .venv/bin/python -c 'import compare, mitsuba' 2>/dev/null; then
  say "installing lightgap and its dependencies into .venv"
  .venv/bin/python -m pip install --disable-pip-version-check -q --upgrade pip >/dev/null 2>&1 || true
  .venv/bin/python -m pip install --disable-pip-version-check -q -e '.[test]'
  echo "$want" > "$stamp"
fi

# --- libLLVM >= 17 for Mitsuba's LLVM variant ----------------------------------------------------
apt_updated=""
apt_install() {
  [ -n "$apt_updated" ] || { apt-get update -qq >/dev/null 2>&1 || true; apt_updated=1; }
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null 2>&1
}
have_llvm() { .venv/bin/python -c 'from compare.variants import find_libllvm; import sys; sys.exit(0 if find_libllvm()[0] else 1)'; }
if ! have_llvm; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    for pkg in libllvm19 libllvm18 libllvm17; do
      say "no libLLVM >= 17 found: installing $pkg"
      if apt_install "$pkg" && have_llvm; then break; fi
    done
  fi
  if ! have_llvm; then
    say "no libLLVM >= 17: install one (Debian/Ubuntu: 'sudo apt-get install libllvm19') for the fast LLVM variant."
    say "continuing with Mitsuba's scalar_rgb variant (much slower)."
  fi
fi

# --- Chromium for the report's browser tests -----------------------------------------------------
if [ "$purpose" = test ] && [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing Debian's chromium for the browser tests"
    apt_install chromium || say "could not install chromium: the browser tests will be skipped"
  else
    say "no /usr/bin/chromium: the browser tests will be skipped (install Debian's 'chromium' package)"
  fi
fi
exit 0
