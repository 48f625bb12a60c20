"""Issue 21: no module writes or reads a file except through the store's layer.

Parsed as text: any ``open(`` (built-in, ``os.open``, ``io.open``), ``.write_text(``,
``.write_bytes(``, ``.read_text(``, ``.read_bytes(``, ``h5py.File(``, ``.mkdir(`` or
``tempfile.``, or a ``pickle.load(`` / ``pickle.loads(`` of a file's bytes, outside
``rlspaace/store/`` fails, except the few listed below with the reason.
"""

from __future__ import annotations

import pathlib
import re

PKG = pathlib.Path(__file__).resolve().parents[2] / "rlspaace"

PATTERN = re.compile(
    r"(?<![\w])(?:os\.|io\.)?open\(|(?<!store)\.(?:write_text|write_bytes|read_text|read_bytes)\("
    r"|h5py\.File\(|(?<!store)\.mkdir\(|tempfile\.|pickle\.loads?\("
)

#: (module path relative to the package, the matched text) -> why it is not a result file
ALLOWED = {
    ("runtime.py", ".read_bytes("): "hashes the package's own sources for the numba cache key",
    ("scenario/load.py", "os.open("): "the bounded scenario reader (an input, not a result)",
    ("workflows/preflight.py", ".mkdir("): "training's pre-flight probes the folder before any write",
    ("workflows/preflight.py", "tempfile."): "training's pre-flight probes the folder before any write",
    ("workflows/parallel.py", ".read_text("): "/proc/meminfo, for the workers' memory estimate",
}


def offenders() -> list[str]:
    found = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).as_posix()
        if rel.startswith("store/"):
            continue
        for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            for m in PATTERN.finditer(code):
                if (rel, m.group(0)) not in ALLOWED and not any(
                    rel.endswith(a) and m.group(0) == t for (a, t) in ALLOWED
                ):
                    found.append(f"{rel}:{lineno}: {line.strip()}")
    return found


def test_no_file_is_opened_outside_the_store():
    assert offenders() == []


def test_the_check_finds_an_offender(tmp_path, monkeypatch):
    assert PATTERN.search("with open(path) as fh:") and PATTERN.search("h5py.File(p, 'r')")
    assert PATTERN.search("p.write_text(x)") and not PATTERN.search("store.open_result(p)")
    assert not PATTERN.search("store.write_text(p, x)")
    assert PATTERN.search("pickle.loads(data)") and PATTERN.search("pickle.load(fh)")
    assert not PATTERN.search("store.read_deep_policy(results, name, agent)")
