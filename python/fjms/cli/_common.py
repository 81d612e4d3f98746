"""Shared bits of the ``fjms`` console script: exit codes and version strings.

Imported by every subcommand module of :mod:`fjms.cli`; imports nothing of ``fjms`` but the package itself
(for ``__version__`` when the distribution metadata is missing).
"""

from __future__ import annotations

import platform

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_RUN_FAILED = 3
EXIT_INTERRUPTED = 130


def _version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        if dist == "fjms":
            import fjms

            return str(getattr(fjms, "__version__", "unknown"))
        return "not installed"


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for d in ("fjms", "numpy", "scipy", "cvxpy", "clarabel", "cvxopt", "pandas", "pyarrow", "matplotlib"):
        out[d] = _version(d)
    return out
