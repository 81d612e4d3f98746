"""Solve backends of :mod:`fjms.lmi` (moved from lmi.py and fastsdp.py)."""
