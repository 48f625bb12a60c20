"""`rlspaace sweep`: a grid of scenario variants x seeds, trained and evaluated on Dask.

A parameter is a dotted path into the scenario file (`simulation.comm_interval_s`,
`inverters.0.grid_following.current_kp_pu`; integers index lists) with a list of values.
Every point of the grid (the product of all parameters) and every seed is the scenario
file with those values set, re-validated as a whole, named `<name>-p<point>-s<seed>`.
A point trains RL-SPAACE (if asked for) into `<out>/points/` and evaluates the named
controllers on the scenario's events. `<out>/sweep.h5` (store.write_sweep) holds the
metric table (point x seed x controller x inverter x event) and each point's scenario
text; it is rewritten atomically after every finished point, so `--resume` skips them.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from rlspaace.errors import Interrupted, UserError


@dataclass(frozen=True)
class Param:
    path: str
    values: tuple


def parse_param(text: str) -> Param:
    """`PATH=V1,V2,...` -> Param (values read as YAML scalars: 1e-4, 10, true, name)."""
    if "=" not in text:
        raise UserError(f"--param {text!r}: expected PATH=V1,V2,... (e.g. simulation.comm_interval_s=1e-5,1e-4)")
    path, _, vals = text.partition("=")
    path = path.strip()
    values = tuple(_value(v.strip()) for v in vals.split(",") if v.strip())
    if not path or not values:
        raise UserError(f"--param {text!r}: needs a path and at least one value")
    return Param(path, values)


def _value(v: str):
    """A number if it reads as one (YAML 1.1 would keep `1e-5` a string), else a YAML scalar."""
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return yaml.safe_load(v)


def _set(doc: dict, path: str, value) -> None:
    keys = path.split(".")
    node = doc
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        where = ".".join(keys[:i + 1])
        if isinstance(node, list):
            if not k.isdigit() or int(k) >= len(node):
                raise UserError(f"--param {path}: `{where}` indexes a list of {len(node)} entries; use 0..{len(node) - 1}")
            k = int(k)
        elif isinstance(node, dict):
            if k not in node and not last:
                raise UserError(f"--param {path}: the scenario has no `{where}` (keys there: {sorted(node)})")
        else:
            raise UserError(f"--param {path}: `{'.'.join(keys[:i])}` is a value, not a section")
        if last:
            node[k] = value
        else:
            node = node[k]


def point_scenario(base_text: str, where: str, name: str, seed: int, assignment: dict):
    """The validated scenario of one point (a ScenarioError names the bad path and value)."""
    from rlspaace.scenario.load import parse_scenario

    doc = yaml.safe_load(base_text)
    for path, value in assignment.items():
        _set(doc, path, value)
    doc["name"], doc["seed"] = name, seed
    text = yaml.safe_dump(doc, sort_keys=False)
    label = ", ".join(f"{p}={v!r}" for p, v in assignment.items())
    return parse_scenario(text, where=f"{where} with {label}")


def grid(params: list[Param]) -> list[dict]:
    return [dict(zip([p.path for p in params], combo)) for combo in itertools.product(*[p.values for p in params])]


def run_point(s, controllers: list[str], results_dir: Path, max_episodes: int | None) -> list[dict]:
    """Train (if rl-spaace is asked for) and evaluate one point; its metric rows."""
    from rlspaace.sim import library as api
    from rlspaace.workflows import training as training_run

    tables = None
    if "rl-spaace" in controllers:
        training_run.train(s, results_dir=results_dir, max_episodes=max_episodes, command="sweep")
        tables = api.load_tables(s, results_dir)
    rows = []
    for c in controllers:
        if c == "spaace" and s.controllers.spaace is None:
            continue
        trace = api.run_scenario(s, c, tables if c == "rl-spaace" else None)
        rows.extend(api.trace_metrics(s, trace, c))
    return rows


def sweep(base, *, params: list[Param], out_dir: Path, controllers: list[str], seeds: int = 1,
          max_episodes: int | None = None, workers: int | None = None, scheduler: str | None = None,
          resume: bool = False, metric: str = "peak_excursion_pct", progress=None) -> dict:
    """Run the grid (module docstring); {"file", "figure", "points", "done", "skipped"}."""
    from rlspaace import store
    from rlspaace.report import plots
    from rlspaace.store import provenance

    if base.source_text is None:
        raise UserError("a sweep needs a scenario loaded from a file (its text is the base of every point)")
    if seeds < 1:
        raise UserError(f"--seeds must be >= 1, got {seeds}")
    t0 = time.time()
    out_dir = Path(out_dir)
    path = out_dir / "sweep.h5"
    points = grid(params)
    jobs = []
    for i, assignment in enumerate(points):
        for k in range(seeds):
            seed = base.seed + k
            s = point_scenario(base.source_text, str(base.source_path), f"{base.name}-p{i}-s{seed}", seed, assignment)
            jobs.append((i, seed, assignment, s))
    done: set = set()
    rows: list = []
    if resume and path.exists():
        old = store.read_sweep(path)
        done, rows = old["finished"], old["rows"]
    elif path.exists() and not resume:
        raise UserError(f"{path} exists: add --resume to continue that sweep, or choose another --out")
    todo = [j for j in jobs if (j[0], j[1]) not in done]
    texts = {i: s.source_text for i, _, _, s in reversed(jobs)}  # each point's first seed
    prov = provenance.from_scenario(base, command="sweep", wall_time_start_s=t0)

    def finish(job, point_rows):
        i, seed, assignment, _ = job
        for r in point_rows:
            rows.append({"point": i, "seed": seed, **{f"param:{p}": float(v) if isinstance(v, (int, float))
                                                     else str(v) for p, v in assignment.items()}, **r})
        done.add((i, seed))
        store.write_sweep(path, provenance=prov, params={p.path: list(p.values) for p in params}, rows=rows,
                          point_texts=texts, finished=sorted(done))
        if progress is not None:
            progress({"point": i, "seed": seed, **assignment, "finished": len(done), "of": len(jobs)})

    points_dir = out_dir / "points"
    with store.results_lock(out_dir, "rlspaace sweep"):
        try:
            _run(todo, finish, controllers, points_dir, max_episodes, workers, scheduler)
        except KeyboardInterrupt:
            raise Interrupted(f"sweep stopped with {len(done)} of {len(jobs)} runs finished, kept in {path}; run the "
                              "same command with --resume to do the rest") from None
        if not path.exists():  # everything was done already and nothing rewrote the file
            raise UserError(f"{path}: nothing to do")
        fig = plots.plot_sweep(path, out_dir / f"sweep-{metric}.png", param=params[0].path, metric=metric)
    return {"file": str(path), "figure": str(fig), "runs": len(jobs), "skipped": len(jobs) - len(todo)}


def _run(todo, finish, controllers, points_dir, max_episodes, workers, scheduler) -> None:
    """Every job of `todo` through run_point, on Dask if asked; `finish(job, rows)` as each ends."""
    from rlspaace.workflows import parallel

    if parallel.wants_cluster(workers, scheduler) and todo:
        from distributed import as_completed

        with parallel.cluster(workers=workers, scheduler=scheduler) as client:
            futs = {client.submit(run_point, j[3], controllers, points_dir, max_episodes, pure=False): j
                    for j in todo}
            for fut in as_completed(futs):
                finish(futs[fut], fut.result())
    else:
        for j in todo:
            finish(j, run_point(j[3], controllers, points_dir, max_episodes))
