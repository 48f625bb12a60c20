"""One source for every default: the docs are generated from the models and checked here."""

import inspect
from pathlib import Path

from rlspaace.scenario.reference import BEGIN, END, _models, markdown_reference
from rlspaace.scenario.schema import Scenario

ROOT = Path(__file__).resolve().parents[2]


def test_scenario_format_doc_holds_the_generated_reference():
    text = (ROOT / "docs" / "scenario_format.md").read_text()
    block = text[text.index(BEGIN) : text.index(END) + len(END)] + "\n"
    assert block == markdown_reference(), "run: rlspaace schema --markdown, and paste it into docs/scenario_format.md"


def test_every_field_is_described():
    missing = [f"{m.__name__}.{n}" for m in _models(Scenario) for n, i in m.model_fields.items() if not i.description]
    assert not missing, missing


def test_make_par_takes_the_schema_owned_settings_without_defaults():
    from rlspaace.slots import make_par

    owned = {
        "gamma",
        "lam",
        "settle_band",
        "trigger_band",
        "settle_count",
        "limit_band",
        "n_e",
        "n_de",
        "e_range",
        "de_range_per_s",
        "m_values",
        "violation_reward",
        "comm_interval_s",
        "delay_intervals",
    }
    params = inspect.signature(make_par).parameters
    with_default = sorted(n for n in owned if n in params and params[n].default is not inspect.Parameter.empty)
    assert with_default == [], f"defaults belong to rlspaace/scenario, not make_par: {with_default}"


def test_docs_do_not_restate_defaults_that_disagree():
    from rlspaace.scenario.controllers import RlSpaaceSettings

    gamma = RlSpaaceSettings().gamma
    for doc in (ROOT / "docs").glob("*.md"):
        text = doc.read_text()
        for wrong in (0.95, 0.98):
            if wrong != gamma:
                assert f"γ = {wrong}" not in text and f"`gamma` {wrong}" not in text, doc
