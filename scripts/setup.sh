#!/usr/bin/env bash
# Prepare a fresh Debian 12 machine (or refresh an existing checkout) for fuzzytrack.
#   bash scripts/setup.sh                  # Python environment in .venv
#   bash scripts/setup.sh --with-toolchain # ... plus the system packages and PIC toolchain the tests need
# Idempotent: re-running skips what is already in place.
set -euo pipefail
cd "$(dirname "$0")/.."

with_toolchain=0
for arg in "$@"; do
  case "$arg" in
    --with-toolchain) with_toolchain=1 ;;
    *) echo "setup.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

# System packages: a C compiler with sanitizers for the firmware host tests, venv support.
need_apt=()
command -v gcc >/dev/null || need_apt+=(gcc)
command -v make >/dev/null || need_apt+=(make)
python3 -c 'import venv, ensurepip' 2>/dev/null || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing ${need_apt[*]}" >&2
  as_root apt-get update -q
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need_apt[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv" >&2
  python3 -m venv .venv
fi
if ! .venv/bin/python -c 'import fuzzy, vision, codegen, fuzzytrack, pytest, skfuzzy, cv2, serial, control' 2>/dev/null \
   || [ pyproject.toml -nt .venv/.fuzzytrack-installed ]; then
  echo "setup: installing fuzzytrack and its test dependencies into .venv" >&2
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[test]'
  touch .venv/.fuzzytrack-installed
fi

if [ $with_toolchain -eq 1 ]; then
  # Headless Chromium opens report.html in tests/fuzzytrack/analysis/test_report_browser.py.
  if ! command -v chromium >/dev/null; then
    echo "setup: installing chromium (headless browser for the report test)" >&2
    as_root apt-get update -q
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium
  fi
  if [ -f firmware/toolchain/install.sh ]; then
    bash firmware/toolchain/install.sh
  fi
fi
