"""Building the kernels: the cache folder, the C compiler and the compilation of a source into a
shared library keyed by its contents.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["kernel_dir"]
# -O2 ran no faster here and compiles 40 % longer; no fused multiply-adds, so that the time
# grid's arithmetic is Python's to the bit
_FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")


def kernel_dir() -> Path:
    """The compiled kernels' cache folder: ``$PINHOP_KERNEL_DIR``, else
    ``$XDG_CACHE_HOME/pinhop/kernels`` or ``~/.cache/pinhop/kernels``."""
    explicit = os.environ.get("PINHOP_KERNEL_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pinhop" / "kernels"


def _compiler() -> str | None:
    """The C compiler: ``$CC`` if set (found on the PATH), else ``cc`` or ``gcc``."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc"]
    for name in names:
        path = shutil.which(name)
        if path is not None:
            return path
    return None


def _compile(source: str, compiler: str, folder: Path) -> Path:
    """The shared library of ``source`` in ``folder``, compiled unless a file of the same key
    (source, compiler, flags, platform) is there. Raises OSError or SubprocessError."""
    key = hashlib.sha256(
        "\n".join([source, compiler, *_FLAGS, platform.machine(), platform.system()]).encode()
    ).hexdigest()[:24]
    library = folder / f"pinhop_kernel_{key}.so"
    if library.is_file():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as build:
        c_file = Path(build) / "kernel.c"
        c_file.write_text(source)
        built = Path(build) / "kernel.so"
        subprocess.run(
            [compiler, *_FLAGS, "-o", str(built), str(c_file), "-lm"],
            check=True,
            capture_output=True,
            timeout=300,
        )
        os.replace(built, library)  # atomic: another process may build the same key at once
    return library
