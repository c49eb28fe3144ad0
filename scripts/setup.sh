#!/usr/bin/env bash
# Installs everything shellflip needs on a fresh Debian 12 machine:
# MuJoCo, libclang, Chromium, OSMesa and ffmpeg (apt: `render`'s offscreen
# OpenGL and its video encoder), rustfmt and clippy (rustup, for
# scripts/lint.sh), libtorch (.libtorch, from the PyPI torch wheel), the Python
# scripts' .venv (with Gymnasium, Stable-Baselines3, ruff and the `shellflip`
# Python module), and the Foxglove check's npm packages
# (scripts/foxglove: Foxglove Studio's web app, its schemas, puppeteer-core).
# Idempotent: a second run checks and returns.
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH_VERSION=2.15.0
CUDA_WHEELS="nvidia-cuda-runtime==13.2.86 nvidia-cuda-cupti==13.2.86"
APT_PACKAGES="libmujoco-dev libclang-dev chromium libosmesa6-dev ffmpeg"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

# 1. MuJoCo 2.2.2, libclang for bindgen, Chromium for the Foxglove app test,
#    OSMesa and ffmpeg for `shellflip render`.
missing=""
for p in $APT_PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing apt packages:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

# 1b. rustfmt and clippy for scripts/lint.sh (ruff comes with .venv, pinned in requirements.txt).
for tool in fmt clippy; do
  if ! cargo "$tool" --version >/dev/null 2>&1; then
    component=$([ "$tool" = fmt ] && echo rustfmt || echo clippy)
    echo "setup: adding the rustup component $component"
    rustup component add "$component"
  fi
done

# 2. libtorch from the PyPI wheel (the CUDA runtime wheels are needed even on CPU).
if [ ! -f .libtorch/.installed-$TORCH_VERSION ]; then
  echo "setup: installing torch==$TORCH_VERSION into .libtorch"
  rm -rf .libtorch
  python3 -m pip install --quiet --disable-pip-version-check --target .libtorch --no-deps \
    "torch==$TORCH_VERSION" $CUDA_WHEELS
  touch .libtorch/.installed-$TORCH_VERSION
fi

# 3. The Python scripts' virtual environment. Every package is pinned in
#    requirements.txt, so it installs without dependency resolution: that keeps
#    pip from fetching torch's CUDA wheels. Python's torch is the one in
#    .libtorch (a .pth file puts it on the path), with stand-ins for the CUDA
#    libraries it links (scripts/cuda_stubs.py), loaded at start-up.

if [ ! -x .venv/bin/python ] || ! cmp -s scripts/requirements.txt .venv/.requirements; then
  echo "setup: creating .venv from scripts/requirements.txt"
  python3 -m venv .venv
  .venv/bin/pip install --quiet --disable-pip-version-check --no-deps -r scripts/requirements.txt
  cp scripts/requirements.txt .venv/.requirements
fi
SITE=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
if [ ! -f "$SITE/shellflip-cuda-stubs/.torch-$TORCH_VERSION" ] || ! cmp -s scripts/shellflip_cuda_stubs.py "$SITE/shellflip_cuda_stubs.py"; then
  echo "setup: making .libtorch's torch importable from .venv"
  rm -rf "$SITE/shellflip-cuda-stubs"
  python3 scripts/cuda_stubs.py .libtorch/torch "$SITE/shellflip-cuda-stubs" >/dev/null
  touch "$SITE/shellflip-cuda-stubs/.torch-$TORCH_VERSION"
  cp scripts/shellflip_cuda_stubs.py "$SITE/shellflip_cuda_stubs.py"
  printf '%s\nimport shellflip_cuda_stubs\n' "$PWD/.libtorch" > "$SITE/shellflip-torch.pth"
fi

# 4. The `shellflip` Python module (python/, PyO3 + maturin) in .venv, rebuilt
#    only when a source it is built from changed.
ext_hash=$(cat Cargo.toml Cargo.lock build.rs python/Cargo.toml python/pyproject.toml \
  $(find src python/src python/shellflip -type f \( -name '*.rs' -o -name '*.py' \) | sort) | sha256sum | cut -d' ' -f1)
if [ "$(cat .venv/.shellflip-module 2>/dev/null)" != "$ext_hash" ]; then
  echo "setup: building the shellflip Python module"
  rm -rf target/wheels
  .venv/bin/maturin build --quiet --release --manifest-path python/Cargo.toml \
    --interpreter .venv/bin/python --auditwheel skip --strip --out target/wheels
  .venv/bin/pip install --quiet --disable-pip-version-check --no-deps --force-reinstall target/wheels/shellflip-*.whl
  echo "$ext_hash" > .venv/.shellflip-module
fi

# 5. The Foxglove check's npm packages, exactly as scripts/foxglove/package-lock.json pins them
#    (Node.js and npm are the machine's). No install scripts: none of them needs one.
if ! cmp -s scripts/foxglove/package-lock.json scripts/foxglove/node_modules/.shellflip-lock; then
  echo "setup: installing scripts/foxglove's npm packages"
  (cd scripts/foxglove && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >/dev/null)
  cp scripts/foxglove/package-lock.json scripts/foxglove/node_modules/.shellflip-lock
fi

echo "setup: ok (MuJoCo $(dpkg-query -W -f='${Version}' libmujoco-dev), torch $TORCH_VERSION, $(.venv/bin/python --version))"
