#!/usr/bin/env bash
# Installs everything shellflip needs on a fresh Debian 12 machine:
# MuJoCo, libclang and Chromium (apt), libtorch (.libtorch, from the PyPI torch
# wheel), the Python scripts' .venv, and the Foxglove check's npm packages
# (scripts/foxglove: Foxglove Studio's web app, its schemas, puppeteer-core).
# Idempotent: a second run checks and returns.
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH_VERSION=2.15.0
CUDA_WHEELS="nvidia-cuda-runtime==13.2.86 nvidia-cuda-cupti==13.2.86"
APT_PACKAGES="libmujoco-dev libclang-dev chromium"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

# 1. MuJoCo 2.2.2, libclang for bindgen, Chromium for the Foxglove app test.
missing=""
for p in $APT_PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing apt packages:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

# 2. libtorch from the PyPI wheel (the CUDA runtime wheels are needed even on CPU).
if [ ! -f .libtorch/.installed-$TORCH_VERSION ]; then
  echo "setup: installing torch==$TORCH_VERSION into .libtorch"
  rm -rf .libtorch
  python3 -m pip install --quiet --disable-pip-version-check --target .libtorch --no-deps \
    "torch==$TORCH_VERSION" $CUDA_WHEELS
  touch .libtorch/.installed-$TORCH_VERSION
fi

# 3. The Python scripts' virtual environment.
if [ ! -x .venv/bin/python ] || ! cmp -s scripts/requirements.txt .venv/.requirements; then
  echo "setup: creating .venv from scripts/requirements.txt"
  python3 -m venv .venv
  .venv/bin/pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
  cp scripts/requirements.txt .venv/.requirements
fi

# 4. The Foxglove check's npm packages, exactly as scripts/foxglove/package-lock.json pins them
#    (Node.js and npm are the machine's). No install scripts: none of them needs one.
if ! cmp -s scripts/foxglove/package-lock.json scripts/foxglove/node_modules/.shellflip-lock; then
  echo "setup: installing scripts/foxglove's npm packages"
  (cd scripts/foxglove && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >/dev/null)
  cp scripts/foxglove/package-lock.json scripts/foxglove/node_modules/.shellflip-lock
fi

echo "setup: ok (MuJoCo $(dpkg-query -W -f='${Version}' libmujoco-dev), torch $TORCH_VERSION, $(.venv/bin/python --version))"
