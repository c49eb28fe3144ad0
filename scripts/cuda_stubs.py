"""Builds stand-ins for the CUDA libraries the PyPI torch wheel links but this CPU-only setup lacks.

The torch wheel in ``.libtorch`` is the CUDA build: ``import torch`` loads
``libtorch_cuda.so``, which needs cuDNN, cuBLAS, NCCL, ... (several GB of
wheels), even though on a machine without a GPU none of them is ever called.
This script finds each library that a torch library needs and that is neither
in ``.libtorch`` nor on the system, and compiles an empty shared library with
that name and with every symbol torch takes from it (each a function that
returns 1, CUDA's "error"), so the dynamic loader is satisfied. ``setup.sh``
loads them (``shellflip_cuda_stubs.py`` in the venv) before torch is imported.

Usage: ``python3 scripts/cuda_stubs.py TORCH_DIR OUT_DIR`` (prints the libraries made).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

#: The symbol prefix of each library whose symbols carry no version.
UNVERSIONED_PREFIX = {"libnccl": "nccl", "libcufile": "cuFile", "libcusparseLt": "cusparseLt"}


def _needed(lib: Path) -> list[str]:
    out = subprocess.run(["readelf", "-dW", str(lib)], capture_output=True, text=True, check=True).stdout
    return re.findall(r"\(NEEDED\).*\[(.+)\]", out)


def _undefined(lib: Path) -> list[tuple[str, str | None]]:
    """(symbol, version or None) of each undefined dynamic symbol of ``lib``."""
    out = subprocess.run(["readelf", "--dyn-syms", "-W", str(lib)], capture_output=True, text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 8 and f[6] == "UND":
            name, _, ver = f[7].partition("@")
            syms.append((name, ver or None))
    return syms


def _defined(lib: Path) -> set[str]:
    out = subprocess.run(["readelf", "--dyn-syms", "-W", str(lib)], capture_output=True, text=True, check=True).stdout
    names = set()
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 8 and f[6] != "UND" and f[0].endswith(":"):
            names.add(f[7].split("@")[0])
    return names


def _version_files(lib: Path) -> set[str]:
    """Libraries from which ``lib`` needs symbol versions."""
    out = subprocess.run(["readelf", "-VW", str(lib)], capture_output=True, text=True, check=True).stdout
    return set(re.findall(r"File: (\S+)", out))


def _system_has(soname: str) -> bool:
    out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout
    return f"{soname} " in out


def main() -> int:
    torch_dir, out_dir = Path(sys.argv[1]), Path(sys.argv[2])
    libs = sorted(torch_dir.glob("lib/*.so*")) + sorted(torch_dir.glob("*.so"))
    present = {p.name for p in torch_dir.parent.rglob("*.so*")}
    missing = sorted({n for lib in libs for n in _needed(lib)} - present)
    # libcuda.so.1 is the GPU driver's: with none installed, the CUDA runtime
    # finds no device by itself failing to open it, so it gets no stand-in.
    missing = [n for n in missing if n != "libcuda.so.1" and not _system_has(n)]
    if not missing:
        return 0
    # Symbols the present libraries define need no stand-in.
    available: set[str] = set()
    for p in torch_dir.parent.rglob("*.so*"):
        if p.is_file() and p.name.startswith(("lib", "_C")):
            try:
                available |= _defined(p)
            except subprocess.CalledProcessError:
                pass
    # Versioned symbols name their library (the version is the soname, or
    # NVSHMEM for nvshmem); unversioned ones are told apart by their API's prefix
    # (anything else unversioned, e.g. Python's C API, is someone else's).
    version_of = {n: n for n in missing}
    version_of.update({n: "NVSHMEM" for n in missing if n.startswith("libnvshmem")})
    by_version = {v: n for n, v in version_of.items()}
    versioned_libs = {f for lib in libs for f in _version_files(lib)}
    per_lib: dict[str, set[str]] = {n: set() for n in missing}
    loose: dict[str, set[str]] = {n: set() for n in missing}
    for lib in libs:
        for name, ver in _undefined(lib):
            if ver in by_version:
                per_lib[by_version[ver]].add(name)
            elif ver is None and name not in available:
                for soname in missing:
                    prefix = UNVERSIONED_PREFIX.get(soname.split(".so")[0])
                    if prefix and name.startswith(prefix):
                        loose[soname].add(name)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for soname in missing:
            syms = sorted(per_lib[soname])
            versioned = soname in versioned_libs
            if not versioned:
                syms = sorted(loose[soname])
            src = Path(tmp) / "stub.c"
            src.write_text("".join(f"int {s}(void) {{ return 1; }}\n" for s in syms))
            cmd = ["cc", "-shared", "-fPIC", "-o", str(out_dir / soname), str(src), f"-Wl,-soname,{soname}"]
            if versioned:
                vmap = Path(tmp) / "stub.map"
                exported = " ".join(f"{s};" for s in syms)
                vmap.write_text(f"{version_of[soname]} {{ global: {exported} local: *; }};\n")
                cmd.append(f"-Wl,--version-script={vmap}")
            subprocess.run(cmd, check=True)
            print(soname)
    return 0


if __name__ == "__main__":
    sys.exit(main())
