"""Every path the store builds lies inside the results folder; last_scenario is a file."""

import os

import pytest
from store_helpers import prov

from rlspaace import store
from rlspaace.errors import UserError


@pytest.mark.parametrize("name", ["..", ".", "", "a/b", "../escape", "a\\b", "nul\0"])
def test_scenario_names_that_leave_the_folder_are_refused(tmp_path, name):
    for build in (
        store.scenario_dir,
        store.training_file,
        store.evaluation_file,
        store.tuning_file,
        store.figures_dir,
        lambda r, n: store.simulation_file(r, n, "baseline"),
    ):
        with pytest.raises(UserError, match="scenario name .* cannot name a folder"):
            build(tmp_path, name)
    assert sorted(os.listdir(tmp_path)) == []


def test_controller_and_extra_parts_are_checked_too(tmp_path):
    with pytest.raises(UserError, match="controller name '../x'"):
        store.simulation_file(tmp_path, "case1", "../x")
    with pytest.raises(UserError, match="path component '..'"):
        store.results_path(tmp_path, "seeds", "..", "..")
    assert store.results_path(tmp_path, "seeds", "case1-seed2") == tmp_path / "seeds" / "case1-seed2"


def test_a_symlink_out_of_the_results_folder_is_refused(tmp_path):
    results, outside = tmp_path / "results", tmp_path / "elsewhere"
    results.mkdir()
    outside.mkdir()
    (results / "case1").symlink_to(outside, target_is_directory=True)
    with pytest.raises(store.ResultFileError, match="outside the results folder"):
        store.training_file(results, "case1")
    assert store.training_file(results, "case2") == results / "case2" / "training.h5"


def test_plain_names_map_to_the_documented_layout(tmp_path):
    assert store.training_file(tmp_path, "case1") == tmp_path / "case1" / "training.h5"
    assert store.evaluation_file(tmp_path, "case1.b_2") == tmp_path / "case1.b_2" / "evaluation.h5"
    assert store.simulation_file(tmp_path, "case1", "rl-spaace") == tmp_path / "case1" / "simulate-rl-spaace.h5"


def test_a_directory_at_last_scenario_is_named_clearly(tmp_path):
    (tmp_path / store.LAST_SCENARIO_FILE).mkdir()
    with pytest.raises(store.ResultFileError, match="last_scenario: is a directory.*must be a file"):
        store.read_last_scenario(tmp_path)
    training = store.save_results(store.training_file(tmp_path, "c"), provenance=prov(), kind="training")
    with pytest.raises(store.ResultFileError, match="is a directory"):
        store.write_last_scenario(
            tmp_path,
            scenario_path=tmp_path / "c.yaml",
            scenario_name="c",
            scenario_sha256="0" * 64,
            results_file=training,
        )


def test_writing_a_file_where_a_directory_sits_is_a_clear_error(tmp_path):
    (tmp_path / "evaluation.h5").mkdir()
    with pytest.raises(store.ResultFileError, match="is a directory, but a file is to be written"):
        store.save_results(tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation")


def test_a_file_where_the_results_folder_should_be_is_a_clear_error(tmp_path):
    (tmp_path / "results").write_text("not a folder")
    with pytest.raises(store.ResultFileError, match="cannot be made a folder for results"):
        store.save_results(store.evaluation_file(tmp_path / "results", "c"), provenance=prov(), kind="evaluation")
