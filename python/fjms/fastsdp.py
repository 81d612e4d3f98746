"""Thin re-export: the direct Clarabel backend now lives in :mod:`fjms.lmi.backends.clarabel_direct`.

Kept so that ``fjms.fastsdp`` keeps working (issue 11); new code imports from :mod:`fjms.lmi`.
"""

from __future__ import annotations

from .lmi.backends.clarabel_direct import (  # noqa: F401
    BACKEND_NAME,
    FAST_SETTINGS,
    UPDATE_SETTINGS,
    CompiledSDP,
    ConicData,
    compiled,
    conic_data,
    reference_conic_data,
    solve,
)

__all__ = [
    "BACKEND_NAME",
    "FAST_SETTINGS",
    "UPDATE_SETTINGS",
    "ConicData",
    "CompiledSDP",
    "compiled",
    "conic_data",
    "reference_conic_data",
    "solve",
]
