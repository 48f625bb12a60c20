"""Issue 21: the deep-RL policy files are written and read through the store, and the
reader verifies both the policy zip and its VecNormalize pickle before loading either."""

from __future__ import annotations

import json
import pickle
from types import SimpleNamespace

import pytest

from rlspaace import store
from rlspaace.store.errors import ResultFileError


class Stats:
    """A stand-in for VecNormalize's statistics (any picklable object)."""

    def __init__(self, mean):
        self.mean = mean


def _save(results, agent="ppo", mean=(0.5, -1.25)):
    """The three files as workflows.deep.train writes them (the zip's bytes stand in for SB3's)."""
    policy = store.deep_policy_file(results, "case1", agent)
    store.write_bytes(policy, b"PK\x03\x04 a policy zip")
    norm_sha = store.write_deep_normaliser(results, "case1", agent, Stats(list(mean)))
    prov = {"agent": agent, "policy_sha256": store.file_sha256(policy), "normaliser_sha256": norm_sha}
    store.write_text(store.deep_provenance_file(results, "case1", agent), json.dumps(prov))
    return policy, store.deep_normaliser_file(results, "case1", agent)


def test_the_reader_returns_the_verified_policy_and_its_statistics(tmp_path):
    policy, _ = _save(tmp_path)
    path, norm = store.read_deep_policy(tmp_path, "case1", "ppo")
    assert path == policy and norm.mean == [0.5, -1.25]


def _flip(path, at):
    raw = bytearray(path.read_bytes())
    raw[at] ^= 0x01
    path.write_bytes(bytes(raw))


def test_a_changed_statistics_pickle_is_refused_not_loaded(tmp_path):
    _, norm = _save(tmp_path)
    data = norm.read_bytes()
    # a flipped bit inside the pickled float still unpickles, to another number
    at = data.index(pickle.dumps(0.5)[-9:-1])
    _flip(norm, at + 7)
    assert pickle.loads(norm.read_bytes()).mean != [0.5, -1.25]
    with pytest.raises(ResultFileError, match="vecnormalize.pkl: fails its checksum"):
        store.read_deep_policy(tmp_path, "case1", "ppo")


def test_a_changed_policy_zip_is_refused(tmp_path):
    policy, _ = _save(tmp_path)
    _flip(policy, 6)
    with pytest.raises(ResultFileError, match=r"policy-ppo.zip: fails its checksum"):
        store.read_deep_policy(tmp_path, "case1", "ppo")


@pytest.mark.parametrize(
    "how,words",
    [
        ("no-provenance", "policy-ppo.json: does not exist"),
        ("garbage-provenance", "not a policy provenance file"),
        ("no-checksums", "records no policy_sha256"),
        ("no-statistics", "without its statistics"),
        ("statistics-a-directory", "not a regular file"),
    ],
)
def test_an_unverifiable_policy_is_refused(tmp_path, how, words):
    _, norm = _save(tmp_path)
    prov = store.deep_provenance_file(tmp_path, "case1", "ppo")
    if how == "no-provenance":
        prov.unlink()
    elif how == "garbage-provenance":
        prov.write_text("{not json")
    elif how == "no-checksums":
        prov.write_text(json.dumps({"agent": "ppo"}))
    elif how == "no-statistics":
        norm.unlink()
    else:
        norm.unlink()
        norm.mkdir()
    with pytest.raises(ResultFileError, match=words):
        store.read_deep_policy(tmp_path, "case1", "ppo")


def test_the_deep_workflow_loads_through_the_verifying_reader(tmp_path, monkeypatch):
    # without the [deep] extra: the model class is a stand-in that records what it loads
    from rlspaace.workflows import deep

    loaded = []
    fake = SimpleNamespace(load=lambda p, device: loaded.append(p) or "model")
    monkeypatch.setattr(deep, "_model_class", lambda agent: fake)
    policy, norm = _save(tmp_path)
    s = SimpleNamespace(name="case1")
    model, stats = deep.load_agent(s, "ppo", tmp_path)
    assert model == "model" and loaded == [str(policy)] and stats.mean == [0.5, -1.25]
    store.write_deep_normaliser(tmp_path, "case1", "ppo", Stats([9.0]))  # replaced after training
    with pytest.raises(ResultFileError, match="fails its checksum"):
        deep.load_agent(s, "ppo", tmp_path)
    assert len(loaded) == 1
