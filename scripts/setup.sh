#!/usr/bin/env bash
# Set up Jujube Station on a fresh Debian machine: system libraries, a virtual
# environment in .venv, the project (editable) and, with --dev, the test tools.
# Safe to run again: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

dev=0
for arg in "$@"; do
  case "$arg" in
    --dev) dev=1 ;;
    *) echo "usage: scripts/setup.sh [--dev]" >&2; exit 2 ;;
  esac
done

# Open3D's wheel links against these; python3-venv is split out of Debian's python3.
# --dev adds Chromium for the report test (headless browser).
apt_packages=(libusb-1.0-0 libgl1 libegl1 libgomp1)
python3 -m venv --help >/dev/null 2>&1 || apt_packages+=(python3-venv python3-pip)
if [ "$dev" = 1 ]; then apt_packages+=(chromium); fi

missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  echo "setup: installing system packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
# The pip a venv comes with (23.x on Debian 12) installs all of this (an editable install
# from pyproject.toml needs >= 21.3): upgrade only an older one, not on every run.
if ! .venv/bin/python -c 'import sys, pip; sys.exit(int(pip.__version__.split(".")[0]) < 22)'
then
  .venv/bin/python -m pip install -q --upgrade pip
fi
# pip byte-compiles what it installs, and must here: where PYTHONDONTWRITEBYTECODE is set
# (as on the station's machine class) Python never caches what it compiles on import, so
# without it every start recompiles scipy, numpy, typer... (--cloud 10 k: 2.9 s, not 1.5 s).
pip_install=(.venv/bin/python -m pip install -q --disable-pip-version-check --no-input
             --progress-bar off)
if [ "$dev" = 1 ]; then
  "${pip_install[@]}" -e '.[dev]'
else
  "${pip_install[@]}" -e .
fi
# Bytecode caches now, as a wheel install writes them: a start then loads instead of
# compiling ~100 modules, even where PYTHONDONTWRITEBYTECODE is set.
.venv/bin/python -m compileall -q calibration config_field drivers fileio geometry pipeline station
echo "setup: ready (.venv/bin/station)"
