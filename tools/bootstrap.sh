#!/usr/bin/env bash
# Sets up everything lightgap needs on a fresh machine, and nothing twice:
#   .venv with the package and its test extras (reinstalled only when pyproject.toml changes),
#   a system libLLVM >= 17 for Mitsuba's fast LLVM variant (installed with apt-get when run as root
#   on Debian/Ubuntu; otherwise we say what to install and Mitsuba falls back to its scalar variant),
#   and, for the tests, Debian's chromium for the browser tests of the HTML report.
# Usage: tools/bootstrap.sh run|test
# For "test", a missing libLLVM or chromium (after trying to install it) is an error: the tests that need it
# would only skip. A deliberately reduced run names what it may go without:
#   LIGHTGAP_ALLOW_MISSING=chromium,llvm (or all), or LIGHTGAP_REDUCED=1 (= all); the same switch tests/conftest.py reads.
set -euo pipefail
cd "$(dirname "$0")/.."
purpose="${1:-run}"
say() { printf 'lightgap setup: %s\n' "$*" >&2; }
may_miss() {  # may_miss chromium|llvm: whether this run was told it may go without it
  if [ -n "${LIGHTGAP_REDUCED:-}" ] && [ "${LIGHTGAP_REDUCED}" != 0 ]; then return 0; fi
  local allowed="${LIGHTGAP_ALLOW_MISSING:-}"
  case ",${allowed// /}," in *",$1,"*|*",all,"*) return 0 ;; esac
  return 1
}
missing_for_tests() {  # missing_for_tests NAME WHAT: stop a test run that needs NAME, unless it may go without
  if [ "$purpose" = test ]; then
    if may_miss "$1"; then
      say "reduced test run (LIGHTGAP_ALLOW_MISSING): $2; the tests that need it will be skipped."
    else
      say "$2: make test needs it (the tests that need it would only be skipped)."
      say "install it, or run a deliberately reduced suite: make test LIGHTGAP_ALLOW_MISSING=$1 (or LIGHTGAP_REDUCED=1)."
      exit 1
    fi
  fi
}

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
have_llvm() { .venv/bin/python -c 'from compare.mitsuba.variants import find_libllvm; import sys; sys.exit(0 if find_libllvm()[0] else 1)'; }
if ! have_llvm; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    for pkg in libllvm19 libllvm18 libllvm17; do
      say "no libLLVM >= 17 found: installing $pkg"
      if apt_install "$pkg" && have_llvm; then break; fi
    done
  fi
  if ! have_llvm; then
    say "no libLLVM >= 17: install one (Debian/Ubuntu: 'sudo apt-get install libllvm19') for the fast LLVM variant."
    missing_for_tests llvm "no libLLVM >= 17 (Mitsuba's LLVM variant)"
    say "continuing with Mitsuba's scalar_rgb variant (much slower)."
  fi
fi

# --- Chromium for the report's browser tests -----------------------------------------------------
if [ "$purpose" = test ] && [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing Debian's chromium for the browser tests"
    apt_install chromium || say "could not install chromium"
  fi
  if [ ! -x /usr/bin/chromium ]; then
    missing_for_tests chromium "no /usr/bin/chromium (Debian's 'chromium' package) for the browser tests"
  fi
fi
exit 0
