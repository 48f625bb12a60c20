"""Exporters of result files: COMTRADE waveforms (comtrade), a deployable policy as a C99
header (c_header) or JSON with its schema (json_policy). Readers go through rlspaace.store."""

from __future__ import annotations

import json
from pathlib import Path

from rlspaace import store
from rlspaace.errors import UserError
from rlspaace.store import provenance

FORMATS = ("comtrade", "c", "json")


def export(
    result: Path,
    fmt: str,
    *,
    out_dir: Path | None = None,
    run: str | None = None,
    revision: str = "1999",
    binary: bool = True,
) -> list[Path]:
    """Write `result` in format `fmt` into out_dir (default: <result dir>/export); the files."""
    result = Path(result)
    if fmt not in FORMATS:
        raise UserError(f"unknown export format {fmt!r} (formats: {', '.join(FORMATS)})")
    if not result.exists():
        raise UserError(f"{result}: no such result file")
    out_dir = Path(out_dir) if out_dir is not None else result.parent / "export"
    if fmt == "comtrade":
        from rlspaace.export.comtrade import export_comtrade

        return list(export_comtrade(result, out_dir, run=run, revision=revision, binary=binary))
    from rlspaace.export.policy import read_policies

    policies = read_policies(result)
    # the source by name and content, not by this machine's path: an export is shipped elsewhere
    source = {"file": result.name, "sha256": provenance.sha256_file(result)}
    stem = f"{store.read_provenance(result, 'training').get('scenario_path', result.stem)}"
    stem = Path(str(stem)).stem + "_policy"
    store.make_folder(out_dir)
    if fmt == "c":
        from rlspaace.export.c_header import header_text

        path = out_dir / f"{stem}.h"
        store.write_text(path, header_text(policies, source))
        return [path]
    from rlspaace.export.json_policy import POLICY_SCHEMA, policy_document

    path, schema = out_dir / f"{stem}.json", out_dir / "rlspaace-policy.schema.json"
    store.write_text(path, json.dumps(policy_document(policies, source)) + "\n")
    store.write_text(schema, json.dumps(POLICY_SCHEMA, indent=2) + "\n")
    return [path, schema]
