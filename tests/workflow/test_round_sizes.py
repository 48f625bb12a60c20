"""Learning per round size (issue 18): the summary's rules and a small real study."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app
from rlspaace.studies import round_sizes as R

CASE1 = Path(__file__).resolve().parents[2] / "scenarios" / "case1.yaml"


def _rows(rounds, event, peaks, inverter="IBR1"):
    return [
        {
            "param:training.round_episodes": float(rounds),
            "seed": 101 + k,
            "inverter": inverter,
            "event": event,
            "controller": "rl-spaace",
            "peak_excursion_pct": p,
            "s_e": 1.0,
        }
        for k, p in enumerate(peaks)
    ]


def test_a_seed_above_the_band_or_a_wide_spread_is_a_miss():
    # Case 1 increase: mean 10.1, band max(3, 1.5) = 3 -> a seed at 13.2 misses, 13.0 passes
    ok, miss = R.summarise("case1", _rows(16, "increase", [9.0, 13.0]) + _rows(64, "increase", [9.0, 13.2]))
    assert (ok["rounds"], ok["within"], miss["rounds"], miss["within"]) == (16, True, 64, False)
    assert ok["std_ok"] and ok["worst_pct"] == 13.0 and ok["mean_pct"] == pytest.approx(11.0)
    # the Case 1 decrease may spread 3 points, every other event 2
    (dec,) = R.summarise("case1", _rows(4, "decrease", [20.0, 25.6]))
    (inc,) = R.summarise("case1", _rows(4, "increase", [8.0, 12.2]))
    assert dec["std_ok"] and dec["within"] and not inc["std_ok"]
    # a seed that never reached its target (NaN peak) is no pass
    (nan,) = R.summarise("case1", _rows(4, "increase", [9.0, float("nan")]))
    assert nan["within"] is False
    assert "**no**" in "\n".join(R.markdown([miss]))


def test_a_small_study_trains_every_round_size_and_seed(tmp_path):
    f = R.run(CASE1, tmp_path, [4, 8], 101, 2, max_episodes=8)
    summary = R.summarise_file("case1", f)
    assert [(r["rounds"], r["event"], r["seeds"]) for r in summary] == [
        (4, "decrease", [101, 102]),
        (4, "increase", [101, 102]),
        (8, "decrease", [101, 102]),
        (8, "increase", [101, 102]),
    ]
    again = R.run(CASE1, tmp_path, [4, 8], 101, 2, max_episodes=8)  # finished: resumed, nothing retrained
    assert R.summarise_file("case1", again) == summary


def test_reproduce_refuses_malformed_round_sizes(tmp_path):
    r = CliRunner().invoke(app, ["reproduce", "--results-dir", str(tmp_path), "--round-sizes", "4,x"])
    assert r.exit_code == 2 and "--round-sizes '4,x': expected integers separated by commas" in r.output
    r = CliRunner().invoke(app, ["reproduce", "--results-dir", str(tmp_path), "--round-sizes", "0,16"])
    assert r.exit_code == 2 and "expected round sizes >= 1" in r.output
