"""Runs written chunk by chunk (a run too long to hold in memory) and read back by window.

:class:`RunWriter` appends to resizable datasets of ``/runs/<name>`` in a file opened with
:func:`rlspaace.store.atomic_h5`, so the result file appears only when the whole run and
its metrics are written. The datasets carry the filters of every stored dataset (shuffle,
gzip, fletcher32) and the same names, shapes, dtypes and attributes as
:func:`rlspaace.store.write_run` writes: readers see no difference (only the HDF5 chunk
shape differs, which no reader and no digest depends on).

:class:`RunWindow` reads the samples of a time interval of a stored run without reading
the rest: the interval's first index is found by bisection on ``time_s``.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping
from pathlib import Path

import h5py
import numpy as np

from rlspaace.store.errors import ResultFileError
from rlspaace.store.h5 import FILTERS, write_attrs

#: HDF5 chunk of an appended dataset: 16 Ki float64 samples (128 KiB before compression)
STREAM_CHUNK_ROWS = 16384


class RunWriter:
    """One run appended in pieces: ``columns`` maps signal name -> (units, description).

    ``append(time_s, {name: samples})`` adds samples of every column (all of equal length);
    ``close(attrs)`` writes the run's attributes. A write failure (e.g. a full disk) is a
    ResultFileError naming ``path`` (the destination the atomic write would create).
    """

    def __init__(
        self,
        f: h5py.File,
        name: str,
        columns: Mapping[str, tuple[str, str]],
        *,
        path: str | Path,
        chunk_rows: int = STREAM_CHUNK_ROWS,
    ):
        self.path = Path(path)
        self.n = 0
        self.group = f.require_group("runs").create_group(name)
        self._ds = {"time_s": self._create("time_s", "s", "", chunk_rows)}
        for key, (units, description) in columns.items():
            if not units:
                raise ValueError(f"signal {key!r} has no units")
            self._ds[key] = self._create(key, units, description, chunk_rows)

    def _create(self, key: str, units: str, description: str, chunk_rows: int) -> h5py.Dataset:
        ds = self.group.create_dataset(
            key, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(int(chunk_rows),), **FILTERS
        )
        ds.attrs["units"] = units
        if description:
            ds.attrs["description"] = description
        return ds

    def append(self, time_s: np.ndarray, samples: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(time_s, dtype=np.float64)
        m = t.shape[0]
        if set(samples) != set(self._ds) - {"time_s"}:
            raise ValueError(f"append needs exactly the columns {sorted(set(self._ds) - {'time_s'})}")
        if m == 0:
            return
        end = self.n + m
        try:
            for key, ds in self._ds.items():
                data = t if key == "time_s" else np.asarray(samples[key], dtype=np.float64)
                if data.shape != (m,):
                    raise ValueError(f"signal {key!r} has shape {data.shape}, time_s has ({m},)")
                ds.resize((end,))
                ds[self.n : end] = data
        except OSError as exc:
            raise ResultFileError(
                self.path,
                f"cannot be written while the run streams to it ({exc})",
                "free disk space, or choose another --output / --results-dir",
            ) from None
        self.n = end

    def close(self, attrs: Mapping) -> h5py.Group:
        write_attrs(self.group, attrs)
        return self.group


class RunWindow:
    """Windowed reads of a stored run's group (``time_s`` strictly increasing)."""

    def __init__(self, group: h5py.Group):
        self.group = group
        self.time = group["time_s"]

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __getitem__(self, i: int) -> float:  # what bisect needs: one sample read at a time
        return float(self.time[i])

    def index(self, t_s: float) -> int:
        """The first sample index with time >= t_s (len when none)."""
        return bisect.bisect_left(self, t_s)

    def read(self, i0: int, i1: int, names) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(time_s[i0:i1], {name: samples[i0:i1]}) of the listed signals."""
        i0, i1 = max(0, int(i0)), min(len(self), int(i1))
        return self.time[i0:i1], {n: self.group[n][i0:i1] for n in names}
