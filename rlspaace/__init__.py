"""rlspaace: transient response shaping for microgrid inverters (RL-SPAACE, SPAACE, baseline).

The public API (rlspaace.api, docs/api.md):

    import rlspaace
    s = rlspaace.load_scenario("scenarios/case1.yaml")
    trace = rlspaace.simulate(s, controller="spaace")
    tables = rlspaace.train(s, seed=3)
    rows = rlspaace.evaluate(s, tables)

`import rlspaace` does no work: the API's modules load on first use, and the numba cache
is set up where numba first compiles (rlspaace.runtime).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rlspaace.runtime import __version__

if TYPE_CHECKING:  # for editors and type checkers; at run time __getattr__ loads them
    from rlspaace.api import evaluate, load_scenario, simulate, train

__all__ = ["__version__", "evaluate", "load_scenario", "simulate", "train"]
_API = ("evaluate", "load_scenario", "simulate", "train")


def __getattr__(name: str):
    if name in _API:
        from rlspaace import api

        return getattr(api, name)
    raise AttributeError(f"module 'rlspaace' has no attribute {name!r}")
