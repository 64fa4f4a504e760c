#!/usr/bin/env bash
# Create the project's virtual environment (.venv) and install motionlap into it.
#
#   scripts/bootstrap.sh            # what `make venv` runs
#   PYTHON=python3.12 scripts/bootstrap.sh
#   MOTIONLAP_EXTRAS=all scripts/bootstrap.sh  # pip install -e '.[all]' instead of '.[test]'
#
# Works on a plain Debian with only python3, python3-venv, python3-pip, make, git and
# ca-certificates. Debian packages that are missing are installed with apt-get when run
# as root; otherwise the exact command is printed and the script exits 2 (no sudo).
# pip honours the usual certificate/index settings (PIP_CERT, SSL_CERT_FILE,
# PIP_INDEX_URL, pip.conf ...): nothing here overrides them.
set -euo pipefail

cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=.venv
EXTRAS=${MOTIONLAP_EXTRAS:-test}

# Debian packages the project needs on the machine, beyond python3 itself.
#   python3-venv: Debian ships ensurepip (used by `python3 -m venv`) separately; it is
#                 only required when "$PYTHON" has no ensurepip (skipped otherwise).
#   libusb-1.0-0 libegl1 libgl1 libgomp1: the Open3D wheel links to them (import
#                 fails without them; a minimal Debian has none).
#   libvulkan1 mesa-vulkan-drivers: offscreen renders (`motionlap render`) go through
#                 Vulkan; without a GPU, Mesa's lavapipe (software) does it.
#   libgl1-mesa-dri: the viewer's window draws with OpenGL; without a GPU, Mesa's
#                 llvmpipe (software) does it.
#   xvfb xdotool imagemagick: the viewer's tests run a real window on a virtual
#                 screen, drive it with xdotool and take screenshots (`import`).
#   nodejs npm:   the Khronos glTF validator (npm package) checks the exported .glb;
#                 skipped when node and npm are already on the PATH.
DEBIAN_PACKAGES=(python3-venv libusb-1.0-0 libegl1 libgl1 libgomp1 libvulkan1 mesa-vulkan-drivers libgl1-mesa-dri xvfb xdotool imagemagick nodejs npm)

say() { echo "bootstrap: $*" >&2; }

# apt_install PKG...: install the given Debian packages that are not installed yet.
apt_install() {
  local missing=() pkg
  command -v dpkg-query >/dev/null 2>&1 || { say "not a Debian system: make sure these are installed: $*"; return 0; }
  for pkg in "$@"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || missing+=("$pkg")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -ne 0 ]; then
    say "missing Debian packages: ${missing[*]}. As root, run:"
    echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
    exit 2
  fi
  say "installing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

has_ensurepip() { "$PYTHON" -c 'import ensurepip' >/dev/null 2>&1; }

command -v "$PYTHON" >/dev/null 2>&1 || { say "'$PYTHON' not found; install Python >= 3.10 (Debian: apt-get install -y python3 python3-venv)"; exit 2; }

needed=()
for pkg in "${DEBIAN_PACKAGES[@]}"; do
  if [ "$pkg" = python3-venv ] && has_ensurepip; then continue; fi
  if [ "$pkg" = nodejs ] && command -v node >/dev/null 2>&1; then continue; fi
  if [ "$pkg" = npm ] && command -v npm >/dev/null 2>&1; then continue; fi
  needed+=("$pkg")
done
[ ${#needed[@]} -eq 0 ] || apt_install "${needed[@]}"

# Reuse a working venv (pyproject.toml changed: just reinstall); recreate a broken one.
if ! "$VENV/bin/python" -c 'import pip' >/dev/null 2>&1; then
  rm -rf "$VENV"
  if ! "$PYTHON" -m venv "$VENV"; then
    rm -rf "$VENV"
    has_ensurepip && { say "'$PYTHON -m venv $VENV' failed (see above)"; exit 1; }
    apt_install python3-venv   # ensurepip is missing: Debian's python3-venv brings it
    "$PYTHON" -m venv "$VENV" || {
      rm -rf "$VENV"
      say "'$PYTHON -m venv' still fails: this Python has no ensurepip (python3-venv serves only Debian's /usr/bin/python3)"
      exit 1
    }
  fi
fi

say "installing motionlap[$EXTRAS] into $VENV ($("$VENV/bin/python" --version 2>&1))"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[$EXTRAS]"
say "ready: $VENV/bin/motionlap, $VENV/bin/python -m pytest"
