"""The machine a benchmark ran on, as its JSON records it (:func:`machine`).

The CPU's name alone does not tell machines apart (two EPYCs of other families and vector
widths report the same "AMD EPYC"), and the vector width changes the kernels' rounding and
with it the poses a run ends at: the family, model and widest vector instructions go with
every figure.
"""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

__all__ = ["machine"]


def machine(cpuinfo: str | os.PathLike = "/proc/cpuinfo") -> dict:
    """CPU model (``/proc/cpuinfo``: its name, family and model numbers, and the widest vector
    instructions, which change the renders' rounding and so the tracked poses), cores usable by
    this process, platform and commit."""
    info: dict = {}
    try:
        for line in Path(cpuinfo).read_text().splitlines():
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    model = info.get("model name")
    flags = set(info.get("flags", "").split())
    vector = next((v for v in ("avx512f", "avx2", "neon", "asimd") if v in flags), None)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    commit = None
    try:
        done = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=Path(__file__).parent,
                              capture_output=True, text=True, timeout=10, check=True)  # fmt: skip
        commit = done.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"cpu": model or platform.processor() or None, "cpu_family": info.get("cpu family"),
            "cpu_model": info.get("model"), "vector": vector, "cores": cores, "cpu_count": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version(), "commit": commit}  # fmt: skip
