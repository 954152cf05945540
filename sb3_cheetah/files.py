"""Files written whole or not at all: to a temporary name on the same filesystem, then renamed over the target."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

TMP_MARK = ".tmp"  # in the temporary file's name: ``.<stem>.tmp<suffix>`` beside the target


def atomic_save(save: Callable[[Path], Any], path: Path) -> None:
    """Write with ``save(tmp)`` then rename over ``path``: a kill mid-write leaves no partial ``path``, and a failed
    write (a full disk) leaves the previous ``path`` whole and no temporary file behind."""
    tmp = path.with_name(f".{path.stem}{TMP_MARK}{path.suffix}")
    try:
        save(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_text(path: Path, text: str) -> None:
    atomic_save(lambda tmp: tmp.write_text(text), path)
