"""Property: any document either loads or raises ScenarioError, never anything else."""

import copy

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rlspaace.errors import ScenarioError
from rlspaace.scenario import Scenario, parse_scenario

from .conftest import SCENARIOS

VALID = {
    c: yaml.safe_load((SCENARIOS / f"{c}.yaml").read_text()) for c in ("case1", "case2", "case3", "case4", "case5")
}
FIELD_NAMES = sorted(
    {
        "kind",
        "bus",
        "t_s",
        "name",
        "mode",
        "inverter",
        "variable",
        "value_pu",
        "dt_s",
        "S4",
        "comm_interval_s",
        "fault_type",
        "phase",
        "p_mw",
        "seed",
        "current_ti_s",
        "current_ki_pu_per_s",
    }
)

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["IBR1", "IBR9", "closed", "open", "fault", "setpoint_step", "grid_forming", "i_d", "v_q", "1e-5"]),
)
values = st.recursive(
    scalars,
    lambda kids: st.one_of(
        st.lists(kids, max_size=4),
        st.dictionaries(
            st.one_of(st.text(max_size=8), st.sampled_from(FIELD_NAMES), st.integers(-2, 20)), kids, max_size=4
        ),
    ),
    max_leaves=20,
)


def _outcome(text: str) -> None:
    try:
        result = parse_scenario(text, "prop.yaml")
    except ScenarioError as exc:
        assert str(exc).startswith(("prop.yaml", "invalid scenario prop.yaml")), str(exc)
    else:
        assert isinstance(result, Scenario)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.one_of(st.sampled_from(list(VALID["case1"])), st.text(max_size=8)), values, max_size=8))
def test_random_documents(doc):
    _outcome(yaml.safe_dump(doc))


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw):
    doc = copy.deepcopy(VALID[draw(st.sampled_from(sorted(VALID)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        if op == "replace":
            parent[path[-1]] = draw(values)
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(FIELD_NAMES + ["extra_key"]))] = draw(values)
        else:
            parent.append(draw(values))
    return doc


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_valid_scenarios(doc):
    _outcome(yaml.safe_dump(doc))


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("abc:-[]{}#&*!|>'\"%@`\t\n 0123.,")), max_size=60))
def test_random_text(text):
    _outcome(text)
