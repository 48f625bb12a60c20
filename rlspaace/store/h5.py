"""HDF5 primitives of the store: checksummed datasets, attributes, provenance, the safe reader.

Integrity: every dataset is chunked and written through shuffle + gzip + fletcher32, so a
changed byte in stored data fails its chunk's checksum when read (h5py raises, the store
turns that into ResultFileError). Attributes are not covered by HDF5's checksums in the
default file format, so the root attribute ``attributes_sha256`` holds a SHA-256 over
every object's name, dataset shape and dtype and every attribute (the digest itself
excluded); :func:`open_result` recomputes and compares it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import h5py
import numpy as np

from rlspaace.errors import DivergenceError
from rlspaace.store.atomic import atomic_path
from rlspaace.store.errors import ResultFileError
from rlspaace.store.provenance import REQUIRED_ATTRS

FORMAT_VERSION = 2  # 2: one agent-table format, checksummed datasets, attributes_sha256
READABLE_VERSIONS = (1, 2)
KINDS = ("training", "evaluation", "simulation", "sweep")
DIGEST_ATTR = "attributes_sha256"
FILTERS = {"compression": "gzip", "compression_opts": 4, "shuffle": True, "fletcher32": True}


# -- writing ---------------------------------------------------------------------------------
def text_array(values: Iterable[str]) -> np.ndarray:
    """Fixed-length UTF-8 strings: stored inside the chunk, so the checksum covers them."""
    enc = [str(v).encode("utf-8") for v in values]
    width = max([len(b) for b in enc] + [1])
    return np.array(enc, dtype=h5py.string_dtype("utf-8", width))


def write_dataset(group: h5py.Group, name: str, data, *, units: str | None = None) -> h5py.Dataset:
    """One chunked, compressed, fletcher32-checksummed dataset (0-d data is stored as shape (1,))."""
    arr = np.asarray(data)
    if arr.dtype.kind == "U":
        arr = text_array(arr.ravel()).reshape(arr.shape)
    if arr.dtype.kind == "O":
        raise ValueError(f"{group.name}/{name}: object arrays cannot be stored with checksums")
    if arr.ndim == 0:
        arr = arr.reshape(1)
    ds = group.create_dataset(name, data=arr, chunks=True, **FILTERS)
    if units is not None:
        ds.attrs["units"] = units
    return ds


def write_columns(group: h5py.Group, columns: Mapping[str, np.ndarray]) -> None:
    """Equal-length 1-D columns as datasets of ``group``."""
    lengths = {k: np.asarray(v).shape[0] if np.ndim(v) else 1 for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"columns of {group.name} differ in length: {lengths}")
    for key, value in columns.items():
        write_dataset(group, key, value)


def write_attrs(obj: h5py.HLObject, attrs: Mapping) -> None:
    """Attributes; None becomes "", mappings and non-numeric sequences JSON text."""
    for key, value in attrs.items():
        if value is None:
            value = ""
        if isinstance(value, (dict, list, tuple)) and not (
            isinstance(value, (list, tuple)) and value and all(isinstance(v, (int, float)) for v in value)
        ):
            value = json.dumps(value, sort_keys=True)
        obj.attrs[key] = value


def write_provenance(f: h5py.File, provenance: Mapping, kind: str) -> None:
    missing = [k for k in REQUIRED_ATTRS if k not in provenance]
    if missing:
        raise ValueError(f"provenance lacks {missing}")
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} is not one of {KINDS}")
    write_attrs(f, provenance)
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["kind"] = kind


def _canonical(value) -> bytes:
    if isinstance(value, str):
        return b"s" + value.encode("utf-8")
    if isinstance(value, bytes):
        return b"b" + value
    a = np.asarray(value)
    if a.dtype.kind == "O":
        return b"o" + json.dumps([v.decode() if isinstance(v, bytes) else str(v) for v in a.ravel()]).encode()
    return a.dtype.str.encode() + repr(a.shape).encode() + np.ascontiguousarray(a).tobytes()


def attributes_digest(f: h5py.File) -> str:
    """SHA-256 over object names, dataset shapes/dtypes and all attributes (not the digest)."""
    names: list[str] = []
    f.visit(names.append)
    h = hashlib.sha256()
    for name in ["/"] + sorted(names):
        obj = f[name]
        h.update(f"\0{name}\0{type(obj).__name__}".encode())
        if isinstance(obj, h5py.Dataset):
            h.update(f"{obj.shape}{obj.dtype.str}".encode())
        for key in sorted(obj.attrs):
            if name == "/" and key == DIGEST_ATTR:
                continue
            h.update(f"\0{key}\0".encode())
            h.update(_canonical(obj.attrs[key]))
    return h.hexdigest()


@contextlib.contextmanager
def atomic_h5(path: str | Path, *, start_from_existing: bool = False) -> Iterator[h5py.File]:
    """An h5py.File opened on a temporary copy; replaces ``path`` only on success.

    ``start_from_existing``: begin with a copy of the current file (to add to it). The
    attribute digest is (re)computed just before the file is closed.
    """
    import shutil

    dest = Path(path)
    refuse_foreign(dest)
    with atomic_path(path) as tmp:
        if start_from_existing and dest.exists():
            shutil.copyfile(dest, tmp)
            mode = "r+"
        else:
            mode = "w"
        with h5py.File(tmp, mode) as f:
            yield f
            f.attrs[DIGEST_ATTR] = attributes_digest(f)
            refuse_foreign(dest, attr(f.attrs.get("kind", "")) or None)


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def existing_kind(path: str | Path) -> str | None:
    """The ``kind`` of the result file at ``path``: None if there is no file or it is an
    unreadable HDF5 file (a broken result may be replaced), "" for a readable one without a
    kind, "not-a-result" for a file that is not HDF5 at all."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(len(HDF5_SIGNATURE))
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None
    except OSError:
        return None
    if not head:
        return None  # an empty file holds nothing to lose
    if head != HDF5_SIGNATURE:
        return "not-a-result"
    try:
        with h5py.File(p, "r") as f:
            return str(attr(f.attrs.get("kind", "")))
    except Exception:  # noqa: BLE001 - a corrupt result file: replaceable
        return None


def refuse_foreign(path: str | Path, kind: str | None = None) -> None:
    """Refuse (exit 2) to replace a file that is not a result, or (``kind`` given) a result of
    another kind: `simulate -o results/case1/training.h5` must not destroy the trained agent."""
    old = existing_kind(path)
    if old == "not-a-result":
        raise ResultFileError(
            path,
            "exists and is not an rlspaace result file (HDF5); it will not be replaced",
            "choose another output path or remove that file",
        )
    if kind is not None and old and old != kind:
        raise ResultFileError(
            path,
            f"holds a {old} result; this command writes a {kind} result and will not replace it",
            "choose another output path (-o) or remove that file",
        )


# -- reading ---------------------------------------------------------------------------------
def attr(value):
    """An attribute value as plain Python (str, int, float, or an ndarray)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def attrs_dict(obj: h5py.HLObject) -> dict:
    return {k: attr(v) for k, v in obj.attrs.items() if k != DIGEST_ATTR}


def text(values: np.ndarray) -> list[str]:
    return [v.decode("utf-8") if isinstance(v, bytes) else str(v) for v in np.asarray(values).ravel()]


def _problem(exc: BaseException) -> str:
    """Plain words for h5py's error texts."""
    msg = str(exc)
    if "filter returned failure" in msg or "checksum" in msg.lower():
        return "fails its checksum: stored bytes have changed since it was written (disk or copy corruption)"
    if "truncated file" in msg:
        return f"is truncated (shorter than its header says; HDF5: {msg})"
    if "file signature not found" in msg:
        return "is not an HDF5 file (no HDF5 signature)"
    if isinstance(exc, KeyError):
        return f"lacks an expected group, dataset or attribute (HDF5: {msg.strip(chr(39))})"
    return f"is not a readable HDF5 result file (HDF5: {msg})"


_H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError)  # ValueError: e.g. undecodable text
_RERUN = "restore it or run the command that writes it again"


def kinds_tuple(kind: str | Iterable[str] | None) -> tuple[str, ...]:
    if kind is None:
        return KINDS
    return (kind,) if isinstance(kind, str) else tuple(kind)


@contextlib.contextmanager
def open_result(path: str | Path, kind: str | Iterable[str] | None = None) -> Iterator[h5py.File]:
    """Open an rlspaace result file for reading; every problem is a ResultFileError naming it.

    ``kind``: "training", "evaluation", "simulation", a tuple of them, or None for any.
    Checks: a non-empty regular file, readable HDF5, provenance with ``kind`` and
    ``format_version``, the expected kind, the attribute digest. HDF5 errors while the
    block reads (checksum failures, missing objects) become ResultFileError as well.
    """
    p = Path(path)
    want = kinds_tuple(kind)
    if not p.exists():
        raise ResultFileError(p, "no such result file", "run `rlspaace train` first" if want == ("training",) else "")
    if p.is_dir():
        raise ResultFileError(p, "is a directory, not a result file")
    if not p.is_file():
        raise ResultFileError(p, "is not a regular file")
    if p.stat().st_size == 0:
        raise ResultFileError(p, "is empty (0 bytes), not an HDF5 result file", _RERUN)
    try:
        f = h5py.File(p, "r")
    except PermissionError:
        raise ResultFileError(p, "cannot be read (permission denied)") from None
    except _H5_ERRORS as exc:
        raise ResultFileError(p, _problem(exc), _RERUN) from None
    with f:
        try:
            _check_header(p, f, want)
            _verify_all(p, f)
            yield f
        except _H5_ERRORS as exc:  # raised by h5py on damaged structure or data
            if isinstance(exc, DivergenceError):
                raise
            raise ResultFileError(p, _problem(exc), _RERUN) from None


def _check_header(p: Path, f: h5py.File, want: tuple[str, ...]) -> None:
    if "kind" not in f.attrs or "format_version" not in f.attrs:
        raise ResultFileError(p, "is an HDF5 file but not an rlspaace result (no `kind` / `format_version` attribute)")
    missing = [k for k in REQUIRED_ATTRS if k not in f.attrs]
    if missing:
        raise ResultFileError(p, f"is not a complete rlspaace result: provenance lacks {missing}")
    version = attr(f.attrs["format_version"])
    if version not in READABLE_VERSIONS:
        raise ResultFileError(
            p, f"has layout version {version!r}; this rlspaace reads versions {', '.join(map(str, READABLE_VERSIONS))}"
        )
    kind = attr(f.attrs["kind"])
    if kind not in want:
        raise ResultFileError(p, f"is a result of kind {kind!r}, expected kind {' or '.join(map(repr, want))}")
    if version >= 2:
        if DIGEST_ATTR not in f.attrs:
            raise ResultFileError(p, f"lacks its attribute checksum `{DIGEST_ATTR}` (not written by the store)", _RERUN)
        if attr(f.attrs[DIGEST_ATTR]) != attributes_digest(f):
            raise ResultFileError(
                p,
                "fails its attribute checksum: provenance, units or layout attributes "
                "have changed since it was written",
                _RERUN,
            )


def require(p: Path, f: h5py.File, name: str) -> h5py.HLObject:
    """``f[name]`` or a ResultFileError saying the file lacks it."""
    if name not in f:
        raise ResultFileError(p, f"has no `/{name}` (incomplete, or written by another command)", _RERUN)
    return f[name]


def read_array(p: Path, obj: h5py.HLObject, name: str, *, finite: bool = False) -> np.ndarray:
    """A dataset's values; ``finite`` refuses NaN / inf."""
    if name not in obj:
        raise ResultFileError(p, f"has no dataset `{obj.name.rstrip('/')}/{name}`", _RERUN)
    arr = obj[name][()]
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ResultFileError(p, f"`{obj.name.rstrip('/')}/{name}` holds {bad} NaN or inf value(s)", _RERUN)
    return arr


#: files whose every chunk was read and checked in this process: (path, inode, size, mtime) -> datasets
_VERIFIED: dict[tuple, int] = {}


def _verify_all(p: Path, f: h5py.File) -> int:
    """Read every chunk of every dataset once per process and file version, so each chunk's
    fletcher32 checksum is checked whatever the caller then reads (an export that reads only
    the decision matrices still refuses a flipped bit in Q). Chunk by chunk: bounded memory
    for a streamed run of any length."""
    st = p.stat()
    key = (str(p.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
    if key in _VERIFIED:
        return _VERIFIED[key]
    datasets: list[h5py.Dataset] = []
    f.visititems(lambda n, o: datasets.append(o) if isinstance(o, h5py.Dataset) else None)
    for ds in datasets:
        if ds.chunks is None or ds.size == 0:
            ds[()]
        else:
            for sl in ds.iter_chunks():
                ds[sl]
    _VERIFIED[key] = len(datasets)
    return len(datasets)


def verify(path: str | Path, kind: str | Iterable[str] | None = None) -> int:
    """Read every dataset of a result file (checking every chunk's checksum); returns their count."""
    with open_result(path, kind) as f:
        names: list[str] = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        for n in names:
            ds = f[n]
            if ds.chunks is None or ds.size == 0:
                ds[()]
            else:
                for sl in ds.iter_chunks():
                    ds[sl]
        return len(names)


def read_provenance(path: str | Path, kind: str | Iterable[str] | None = None) -> dict:
    """The root attributes (provenance, ``kind``, ``format_version``)."""
    with open_result(path, kind) as f:
        return attrs_dict(f)
