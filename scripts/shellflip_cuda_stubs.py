"""Loads the stand-ins that ``scripts/cuda_stubs.py`` built for the CUDA libraries the
torch wheel links but this machine lacks, so ``import torch`` works on CPU.

``scripts/setup.sh`` copies this file into the venv's site-packages and imports it
from a ``.pth`` file at interpreter start-up; it loads nothing if no stand-in was needed.
"""

import ctypes
from pathlib import Path

for _lib in sorted(Path(__file__).with_name("shellflip-cuda-stubs").glob("*.so*")):
    ctypes.CDLL(str(_lib), mode=ctypes.RTLD_GLOBAL)
