"""The one place that chooses the LLVM library and the Mitsuba variant.

Dr.Jit's LLVM backend loads ``libLLVM`` at run time. Dr.Jit 1.5 aborts with the stock
LLVM 15 on some CPUs ("LLVM ERROR: Cannot select ... fminimum") and refuses LLVM 14, so
the library must be chosen *before* ``drjit`` is first imported, through the
``DRJIT_LIBLLVM_PATH`` environment variable. Nothing else in mitrack imports ``mitsuba`` or
``drjit`` at module level; every entry point (CLI, tests, tools) calls :func:`init` first.

Environment variables
---------------------
``MITRACK_LLVM``
    Path of a ``libLLVM`` shared library to use (overrides the search).
``MITRACK_VARIANT``
    Mitsuba variant (default ``llvm_ad_rgb``; ``cuda_ad_rgb`` for NVIDIA GPUs).
"""

from __future__ import annotations

import glob
import os
import re
import sys

DEFAULT_VARIANT = "llvm_ad_rgb"
SUPPORTED_VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")
#: Oldest LLVM major version Dr.Jit 1.5 runs correctly with on every CPU we have seen.
MIN_LLVM_MAJOR = 16

INSTALL_HINT = (
    "install LLVM 19 (Debian/Ubuntu: 'apt-get install -y libllvm19', or run tools/install.sh) "
    "or point MITRACK_LLVM at a libLLVM.so of version >= 16"
)

_state: dict = {"variant": None, "llvm": None}


class BackendError(RuntimeError):
    """No usable Dr.Jit/Mitsuba backend could be set up."""


def llvm_major(path: str) -> int | None:
    """The major version of a ``libLLVM`` shared library, read from its path.

    :func:`find_llvm` ranks the libraries it finds by it and drops those older than
    :data:`MIN_LLVM_MAJOR`. The patterns ``llvm-N/`` (Debian's ``/usr/lib/llvm-N/lib``),
    ``libLLVM-N`` and ``libLLVM.so.N`` are tried in turn, each on the path and then on the
    path with its links resolved; the first match gives ``N``.

    Parameters
    ----------
    path : str
        A library file, e.g. ``/usr/lib/x86_64-linux-gnu/libLLVM-19.so`` (-> 19).

    Returns
    -------
    int or None
        The major version; None when the name tells none.
    """
    for pattern in (r"llvm-(\d+)/", r"libLLVM-(\d+)", r"libLLVM\.so\.(\d+)"):
        for text in (path, os.path.realpath(path)):
            m = re.search(pattern, text)
            if m:
                return int(m.group(1))
    return None


def find_llvm() -> str | None:
    """Find the newest usable ``libLLVM`` shared library.

    Returns
    -------
    str or None
        Absolute path of the library, or None when no library of version >=
        :data:`MIN_LLVM_MAJOR` exists. ``MITRACK_LLVM`` wins when set.
    """
    explicit = os.environ.get("MITRACK_LLVM")
    if explicit:
        if not os.path.isfile(explicit):
            raise BackendError(f"backend.find_llvm(): MITRACK_LLVM={explicit!r} does not exist")
        return explicit
    patterns = [
        "/usr/lib/*-linux-gnu/libLLVM-*.so*",
        "/usr/lib/*-linux-gnu/libLLVM.so.*",
        "/usr/lib/llvm-*/lib/libLLVM*.so*",
        "/usr/lib64/libLLVM*.so*",
        "/usr/local/lib/libLLVM*.so*",
        "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
    ]
    found: list[tuple[int, str]] = []
    for pattern in patterns:
        for path in glob.glob(pattern):
            major = llvm_major(path)
            if major is not None and major >= MIN_LLVM_MAJOR and os.path.isfile(path):
                found.append((major, path))
    if not found:
        return None
    found.sort(key=lambda item: (item[0], -len(item[1])), reverse=True)
    return found[0][1]


def init(variant: str | None = None):
    """Choose LLVM and the Mitsuba variant, then return the ``mitsuba`` module.

    Safe to call many times; the first call decides. Later calls with a different variant
    switch the Mitsuba variant (the LLVM library cannot change once loaded).

    Parameters
    ----------
    variant : str, optional
        ``llvm_ad_rgb`` (default, CPU) or ``cuda_ad_rgb``; falls back to ``MITRACK_VARIANT``.

    Returns
    -------
    module
        The ``mitsuba`` module with the variant set.

    Raises
    ------
    BackendError
        When the variant is unknown or no usable LLVM library exists.
    """
    variant = variant or os.environ.get("MITRACK_VARIANT") or DEFAULT_VARIANT
    if variant not in SUPPORTED_VARIANTS:
        raise BackendError(f"backend.init(): unknown variant {variant!r}; choose one of {SUPPORTED_VARIANTS}")
    if _state["variant"] is None and variant.startswith("llvm"):
        if "drjit" in sys.modules and not os.environ.get("DRJIT_LIBLLVM_PATH"):
            raise BackendError(
                "backend.init(): drjit was imported before mitrack.render.backend.init(); "
                "call init() first so that the LLVM library can be chosen"
            )
        if not os.environ.get("DRJIT_LIBLLVM_PATH"):
            path = find_llvm()
            if path is None:
                raise BackendError(f"backend.init(): no usable libLLVM found; {INSTALL_HINT}")
            os.environ["DRJIT_LIBLLVM_PATH"] = path
        _state["llvm"] = os.environ["DRJIT_LIBLLVM_PATH"]
    import drjit as dr
    import mitsuba as mi

    if variant.startswith("llvm"):
        if not dr.has_backend(dr.JitBackend.LLVM):
            raise BackendError(
                f"backend.init(): Dr.Jit could not load LLVM from "
                f"{os.environ.get('DRJIT_LIBLLVM_PATH')!r}; {INSTALL_HINT}"
            )
        major = dr.detail.llvm_version()[0]
        if major < MIN_LLVM_MAJOR:
            raise BackendError(
                f"backend.init(): Dr.Jit loaded LLVM {major}, which aborts on AVX-512 CPUs; {INSTALL_HINT}"
            )
    elif not dr.has_backend(dr.JitBackend.CUDA):
        raise BackendError("backend.init(): variant cuda_ad_rgb needs an NVIDIA GPU and driver")
    if mi.variant() != variant:
        mi.set_variant(variant)
    _state["variant"] = variant
    return mi


def describe() -> dict:
    """Versions and choices of the active backend (for run records)."""
    mi = init()
    import drjit as dr

    info = {
        "variant": mi.variant(),
        "mitsuba": mi.__version__,
        "drjit": dr.__version__,
        "llvm_library": _state["llvm"],
    }
    if mi.variant().startswith("llvm"):
        info["llvm_version"] = ".".join(str(v) for v in dr.detail.llvm_version())
    return info
