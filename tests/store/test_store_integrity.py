"""Integrity: every dataset is checksummed; a changed stored byte or NaN is a read error."""

import h5py
import numpy as np
import pytest
from store_helpers import curve, metas, prov

from rlspaace import store
from rlspaace.store import RunRecord, Signal


def _evaluation(tmp_path):
    t = np.arange(400) * 1e-4
    run = RunRecord(
        "baseline",
        t,
        {
            "IBR1/x": Signal(np.sin(t * 1e3), "pu"),
            "IBR1/x_sp": Signal(np.ones(400), "pu"),
            "IBR1/x_sp_issued": Signal(np.ones(400), "pu"),
        },
        {"controller": "baseline"},
    )
    rows = [
        {"controller": "baseline", "inverter": "IBR1", "event": "increase", "peak_excursion_pct": 65.7, "s_e": 9.01}
    ]
    return store.save_results(
        tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation", runs=[run], metrics=rows
    )


def _datasets(path):
    out = []
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda n, o: (
                out.append((n, o.chunks, o.fletcher32, o.compression, o.shuffle))
                if isinstance(o, h5py.Dataset)
                else None
            )
        )
    return out


def test_every_dataset_is_chunked_compressed_and_checksummed(tmp_path, training_h5):
    for path in (training_h5, _evaluation(tmp_path)):
        got = _datasets(path)
        assert len(got) >= 5
        for name, chunks, fletcher32, compression, shuffle in got:
            assert chunks and fletcher32 and compression == "gzip" and shuffle, name
    assert store.verify(training_h5, "training") > 50


def _flip(path, dataset, at=0.5):
    """Flip one bit inside the stored (compressed) bytes of the dataset's first chunk."""
    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(0)
    off = info.byte_offset + int(info.size * at)
    with open(path, "r+b") as fh:
        fh.seek(off)
        b = fh.read(1)
        fh.seek(off)
        fh.write(bytes([b[0] ^ 0x10]))


@pytest.mark.parametrize(
    "dataset",
    [
        "agents/IBR2/increase/q",
        "agents/IBR3/disturbance/reward_sum",
        "agents/IBR2/decrease/transitions/pool_index",
        "agents/IBR3/increase/visits",
    ],
)
def test_a_flipped_bit_in_the_tables_is_a_read_error(training_h5, dataset):
    before = store.read_tables(training_h5)
    assert before.n_agents == 2
    _flip(training_h5, dataset)
    with pytest.raises(store.ResultFileError, match="checksum") as err:
        store.read_tables(training_h5)
    assert str(training_h5) in str(err.value)


@pytest.mark.parametrize("dataset", ["runs/baseline/time_s", "runs/baseline/IBR1/x", "metrics"])
def test_a_flipped_bit_in_an_evaluation_file_is_a_read_error(tmp_path, dataset):
    path = _evaluation(tmp_path)
    store.verify(path)
    _flip(path, dataset, at=0.2)
    with pytest.raises(store.ResultFileError, match="checksum"):
        store.verify(path)
    reader = store.read_metrics if dataset == "metrics" else lambda p: store.read_run(p, "baseline")
    with pytest.raises(store.ResultFileError, match="checksum"):
        reader(path)


@pytest.mark.parametrize(
    "needle,problem",
    [
        (b"name: t", "attribute checksum"),
        (b"step_size", "attribute checksum"),
        (b"pool_used", "attribute checksum"),
        (b"dm_changes", "attribute checksum"),
        (b"IBR3", "not a readable"),
    ],
)
def test_a_changed_attribute_or_name_is_a_read_error(training_h5, needle, problem):
    """Attributes (provenance, bin ranges, pool sizes) and object names are outside HDF5's
    data checksums: the store's attribute digest (or HDF5's own structure checks) catch them."""
    data = training_h5.read_bytes()
    at = data.find(needle)
    assert at > 0
    training_h5.write_bytes(data[:at] + bytes([data[at] ^ 0x01]) + data[at + 1 :])
    with pytest.raises(store.ResultFileError, match=problem):
        store.read_tables(training_h5)


@pytest.mark.parametrize(
    "dataset,value",
    [
        ("agents/IBR2/increase/q", np.nan),
        ("agents/IBR3/decrease/reward_sum", np.inf),
        ("agents/IBR3/disturbance/q", -np.inf),
    ],
)
def test_nan_or_inf_in_the_tables_is_a_read_error(training_h5, dataset, value):
    with h5py.File(training_h5, "r+") as f:  # as a buggy writer would leave it: checksums fine
        arr = f[dataset][()]
        arr[2, 1] = value
        f[dataset][...] = arr
    with pytest.raises(store.ResultFileError, match="NaN or inf") as err:
        store.read_tables(training_h5)
    assert dataset.split("/")[-1] in str(err.value)


def test_random_bit_flips_never_give_a_silently_different_policy(tmp_path, trained_tables):
    """Flip one bit at 150 random offsets of a training file: each read gives the very same
    tables or the store's error, never another exception or different numbers."""
    path = tmp_path / "training.h5"
    store.write_training(
        path, provenance=prov(), hyperparameters={}, tables=trained_tables, agents=metas(), curve=curve()
    )
    good = path.read_bytes()
    rng = np.random.default_rng(11)
    n_errors = 0
    used = int(trained_tables.pool_used.max())
    for off in rng.choice(len(good), 150, replace=False):
        bad = bytearray(good)
        bad[off] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(bad))
        try:
            t = store.read_tables(path, extra_capacity=0)
        except store.ResultFileError:
            n_errors += 1
            continue
        for f in ("q", "n_sa", "r_sum", "head", "pool_used"):
            assert np.array_equal(getattr(t, f), getattr(trained_tables, f)), (off, f)
        for f in ("succ_state", "succ_count", "succ_next"):
            assert np.array_equal(getattr(t, f)[:, :used], getattr(trained_tables, f)[:, :used]), (off, f)
    assert n_errors >= 10  # most of the file is chunk padding and free space; the rest is guarded
