"""How every command reports bad input: one line naming the setting, its value and what is allowed, exit 2."""

from __future__ import annotations

import sys
from typing import NoReturn


def fail(message: str) -> NoReturn:
    """Print ``error: <message>`` on standard error and exit with status 2 (before anything is written)."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)
