"""Generated source to a loaded module: written once per text, imported, jitted, cached.

The module's file is named by the SHA-256 of its text, under
``$SYMBIO_KERNEL_CACHE`` (default ``~/.cache/symbio/kernels``, a temporary
folder when that is not writable), so numba's ``cache=True`` finds its
machine code beside it on the next run: a model compiles once per machine,
later runs only load (tens of milliseconds). Within a process, modules are
kept by that digest too.
"""

from __future__ import annotations

import glob
import hashlib
import importlib.util
import os
import sys
import tempfile


_LOADED: dict[str, object] = {}

JIT_HEADER = '''import numpy as np
import numba

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
'''
PLAIN_HEADER = '''import numpy as np


def _jit(fn):
    return fn


_inline = _jit
'''


def available() -> bool:
    """Whether numba (the optional extra ``fast``) is installed; found without importing it (0.3-1 s)."""
    global _AVAILABLE
    if _AVAILABLE is None:
        _AVAILABLE = importlib.util.find_spec("numba") is not None
    return _AVAILABLE


_AVAILABLE: bool | None = None


def cache_dir() -> str:
    wanted = os.environ.get("SYMBIO_KERNEL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "symbio", "kernels")
    for folder in (wanted, os.path.join(tempfile.gettempdir(), f"symbio-kernels-{os.getuid()}")):
        try:
            os.makedirs(folder, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            continue
    raise OSError("no writable folder for the kernel cache")


def _named(text: str, jit: bool) -> tuple[str, str, str]:
    """(the module's full text, its digest, its module name)."""
    full = (JIT_HEADER if jit else PLAIN_HEADER) + text
    digest = hashlib.sha256(full.encode()).hexdigest()[:32]
    return full, digest, f"symbio_kernel_{digest}"


def _compiled(folder: str, name: str) -> bool:
    return bool(glob.glob(os.path.join(folder, "__pycache__", glob.escape(name) + ".*.nbi")))


def is_cached(text: str) -> bool:
    """Whether numba's machine code for ``text`` is in the cache (loaded in this process, or compiled before)."""
    _full, digest, name = _named(text, True)
    if digest in _LOADED:
        return True
    try:
        return _compiled(cache_dir(), name)
    except OSError:
        return False


def load(text: str, jit: bool, cached_only: bool = False):
    """The module of ``text`` (``jit``: compiled with numba); ``cached_only``: None unless numba compiled it before."""
    full, digest, name = _named(text, jit)
    hit = _LOADED.get(digest)
    if hit is not None:
        return hit
    folder = cache_dir()
    path = os.path.join(folder, name + ".py")
    if cached_only and not _compiled(folder, name):
        return None
    if not os.path.exists(path):
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(full)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache locates functions by their module
    spec.loader.exec_module(module)
    _LOADED[digest] = module
    return module
