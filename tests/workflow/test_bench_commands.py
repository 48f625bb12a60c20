"""The bench's whole-command row (rlspaace.studies.bench.parallel_train_command): which
commands it times, in which order, and its ratios; the commands themselves are not run."""

from __future__ import annotations

from rlspaace.studies import bench


def test_the_train_command_row_alternates_1_and_2_workers_and_reports_the_median_ratio(monkeypatch):
    walls = iter([9.0, 4.0, 5.0, 4.2, 6.0, 4.4, 5.0])  # warm-up, then (1w, 2w) pairs
    seen = []

    def timed(*commands):
        seen.extend(commands)
        return next(walls)

    monkeypatch.setattr(bench, "_timed", timed)
    row = bench.parallel_train_command(repeats=3)
    assert row["name"] == "parallel-train-command-case1"
    assert "--max-episodes" in seen[0]  # the warm-up writes numba's cache, untimed
    workers = [c[c.index("--workers") + 1] for c in seen[1:]]
    assert workers == ["1", "2", "1", "2", "1", "2"]
    assert row["wall_s_1w"] == [4.0, 4.2, 4.4] and row["wall_s_2w"] == [5.0, 6.0, 5.0]
    assert abs(row["speedup_2w"] - 0.8) < 1e-12  # the median of 0.8, 0.7 and 0.88
