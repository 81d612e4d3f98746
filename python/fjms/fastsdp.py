"""Thin re-export, kept so that ``fjms.fastsdp`` keeps working (issue 11).

The direct Clarabel backend now lives in :mod:`fjms.lmi.backends.clarabel_direct` and the
parameter → conic-data map in :mod:`fjms.lmi.conic_form` (both re-exported by :mod:`fjms.lmi`);
new code imports from there. Nothing is defined here.
"""

from __future__ import annotations

from .lmi.backends.clarabel_direct import BACKEND_NAME, FAST_SETTINGS, UPDATE_SETTINGS, solve
from .lmi.conic_form import CompiledSDP, ConicData, compiled, conic_data, reference_conic_data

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
