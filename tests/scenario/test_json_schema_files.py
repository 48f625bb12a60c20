"""Every shipped scenario validates against the JSON Schema `rlspaace schema` emits (the
schema editors read through the yaml-language-server modeline), and the schema rejects
what the loader rejects in a few plain cases."""

import json
import pathlib

import pytest
import yaml
from typer.testing import CliRunner

jsonschema = pytest.importorskip("jsonschema")

from rlspaace.cli.commands import app  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
FILES = sorted((ROOT / "scenarios").glob("*.yaml")) + sorted((ROOT / "scenarios" / "examples").glob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    out = CliRunner().invoke(app, ["schema"])
    assert out.exit_code == 0, out.output
    schema = json.loads(out.stdout)
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def test_shipped_files_are_found():
    assert len(FILES) >= 13


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_shipped_scenario_validates_against_the_emitted_schema(validator, path):
    data = yaml.safe_load(path.read_text())
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(data)]
    assert not errors, errors


def test_schema_rejects_an_unknown_key_and_a_wrong_type(validator):
    data = yaml.safe_load((ROOT / "scenarios" / "case1.yaml").read_text())
    assert validator.is_valid(data)
    assert not validator.is_valid({**data, "seeds": 3})
    assert not validator.is_valid({**data, "simulation": {**data["simulation"], "dt_s": "ten"}})
