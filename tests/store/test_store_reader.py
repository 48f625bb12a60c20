"""One safe reader: every way a result file can be unusable is a ResultFileError naming it."""

import h5py
import numpy as np
import pytest
from store_helpers import prov

from rlspaace import store
from rlspaace.errors import UserError


def _missing(tmp_path, training_h5):
    return tmp_path / "nothing.h5"


def _directory(tmp_path, training_h5):
    (tmp_path / "dir.h5").mkdir()
    return tmp_path / "dir.h5"


def _empty(tmp_path, training_h5):
    (tmp_path / "empty.h5").write_bytes(b"")
    return tmp_path / "empty.h5"


def _truncated(tmp_path, training_h5):
    data = training_h5.read_bytes()
    (tmp_path / "cut.h5").write_bytes(data[: len(data) // 3])
    return tmp_path / "cut.h5"


def _garbage(tmp_path, training_h5):
    (tmp_path / "junk.h5").write_bytes(np.random.default_rng(0).bytes(5000))
    return tmp_path / "junk.h5"


def _garbage_after_signature(tmp_path, training_h5):
    (tmp_path / "sig.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + np.random.default_rng(1).bytes(3000))
    return tmp_path / "sig.h5"


def _foreign_hdf5(tmp_path, training_h5):
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f.create_dataset("data", data=np.arange(10))
    return tmp_path / "foreign.h5"


def _no_provenance(tmp_path, training_h5):
    with h5py.File(tmp_path / "half.h5", "w") as f:
        f.attrs["kind"], f.attrs["format_version"] = "training", 2
    return tmp_path / "half.h5"


def _wrong_kind(tmp_path, training_h5):
    return store.save_results(tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation")


def _future_version(tmp_path, training_h5):
    with h5py.File(training_h5, "r+") as f:
        f.attrs["format_version"] = 99
    return training_h5


def _data_checksum(tmp_path, training_h5):
    with h5py.File(training_h5, "r") as f:
        info = f["agents/IBR2/disturbance/q"].id.get_chunk_info(0)
    with open(training_h5, "r+b") as fh:
        fh.seek(info.byte_offset + 7)
        b = fh.read(1)
        fh.seek(info.byte_offset + 7)
        fh.write(bytes([b[0] ^ 0x80]))
    return training_h5


def _attribute_changed(tmp_path, training_h5):
    with h5py.File(training_h5, "r+") as f:  # an edit by hand: the digest no longer matches
        f["agents/IBR2/increase"].attrs["e_range"] = [-0.3, 2.0]
    return training_h5


def _no_digest(tmp_path, training_h5):
    with h5py.File(training_h5, "r+") as f:
        del f.attrs[store.DIGEST_ATTR]
    return training_h5


def _nan_in_tables(tmp_path, training_h5):
    with h5py.File(training_h5, "r+") as f:
        f["agents/IBR3/increase/q"][0, 0] = np.nan
    return training_h5


def _missing_group(tmp_path, training_h5):
    with h5py.File(training_h5, "r+") as f:  # consistent digest: only the group is missing
        del f["agents/IBR3/decrease"]
        f.attrs[store.DIGEST_ATTR] = store.attributes_digest(f)
    return training_h5


def _no_agents(tmp_path, training_h5):
    return store.save_results(tmp_path / "training.h5", provenance=prov(), kind="training")


CASES = {
    _missing: "no such result file.*rlspaace train",
    _directory: "is a directory",
    _empty: r"is empty \(0 bytes\)",
    _truncated: "is truncated",
    _garbage: "not an HDF5 file",
    _garbage_after_signature: "not a readable HDF5",
    _foreign_hdf5: "not an rlspaace result",
    _no_provenance: "provenance lacks",
    _wrong_kind: "is a result of kind 'evaluation', expected kind 'training'",
    _future_version: "layout version 99",
    _data_checksum: "fails its checksum",
    _attribute_changed: "fails its attribute checksum",
    _no_digest: "lacks its attribute checksum",
    _nan_in_tables: "NaN or inf",
    _missing_group: "has no `/agents/IBR3/decrease`",
    _no_agents: "has no `/agents`",
}


@pytest.mark.parametrize("make", list(CASES), ids=[f.__name__.strip("_") for f in CASES])
def test_every_broken_training_file_is_a_clear_result_file_error(tmp_path, training_h5, make):
    path = make(tmp_path, training_h5)
    with pytest.raises(store.ResultFileError, match=CASES[make]) as err:
        store.read_tables(path)
    assert isinstance(err.value, UserError)
    assert str(err.value).startswith(f"{path}: ")


def test_training_file_is_not_read_as_an_evaluation(training_h5):
    with pytest.raises(store.ResultFileError, match="kind 'training', expected kind 'evaluation'"):
        store.read_metrics(training_h5, kind="evaluation")
    with store.open_result(training_h5, ("training", "evaluation")) as f:
        assert f.attrs["kind"] == "training"


def test_a_missing_dataset_inside_the_block_is_a_result_file_error(training_h5):
    with pytest.raises(store.ResultFileError, match="lacks an expected group") as err:
        with store.open_result(training_h5, "training") as f:
            f["no/such/group"]
    assert str(training_h5) in str(err.value)


def test_readers_of_runs_and_metrics_share_the_checks(tmp_path):
    (tmp_path / "e.h5").write_bytes(b"")
    for read in (
        store.read_metrics,
        store.list_runs,
        store.read_runs,
        store.read_provenance,
        store.list_agents,
        store.read_decision_matrices,
        store.verify,
    ):
        with pytest.raises(store.ResultFileError, match="is empty"):
            read(tmp_path / "e.h5")
    with pytest.raises(store.ResultFileError, match="has no run 'spaace'"):
        store.read_run(store.save_results(tmp_path / "ok.h5", provenance=prov(), kind="simulation"), "spaace")
