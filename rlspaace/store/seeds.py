"""Copies of result files (the base seed of ``train --seeds K`` beside the others)."""

from __future__ import annotations

import shutil
from pathlib import Path

from rlspaace.store.atomic import atomic_path
from rlspaace.store.h5 import open_result


def copy_result(src: str | Path, dst: str | Path, kind: str) -> Path:
    """Copy a complete result file of `kind` to `dst` atomically (src checked first)."""
    src, dst = Path(src), Path(dst)
    with open_result(src, kind):
        pass
    dst.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)
    return dst
