"""``python -m fjms``: the same as the ``fjms`` console script (see :mod:`fjms.cli`)."""

from __future__ import annotations

from .cli import main

if __name__ == "__main__":  # pragma: no branch
    raise SystemExit(main())
