"""`rlspaace sweep`: a grid of scenario variants x seeds, trained and evaluated on Dask.

A parameter is a dotted path into the scenario file (`simulation.comm_interval_s`,
`inverters.0.grid_following.current_kp_pu`; integers index lists) with a list of values.
Every point of the grid (the product of all parameters) and every seed is the scenario
file with those values set, re-validated as a whole, named `<name>-p<key>-s<seed>` where
`<key>` is a digest of the point's values: a point is identified by its values, never by
its index, so `--resume` with changed values runs the new points and keeps the finished
ones (the file's table grows by the new points). `--param seed=...` sets the seed of the
point (`--seeds K` then trains seed, seed+1, ...).
A point trains RL-SPAACE (if asked for) into `<out>/points/` and evaluates the named
controllers on the scenario's events. `<out>/sweep.h5` (store.write_sweep) holds the
metric table (point x seed x controller x inverter x event) and each point's scenario
text; it is rewritten atomically after every finished point, so `--resume` skips them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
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
        where = ".".join(keys[: i + 1])
        if isinstance(node, list):
            if not k.isdigit() or int(k) >= len(node):
                raise UserError(
                    f"--param {path}: `{where}` indexes a list of {len(node)} entries; use 0..{len(node) - 1}"
                )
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


def point_key(assignment: dict) -> str:
    """The identity of a point: its values (canonical JSON; numbers as floats, as the table
    stores them), whatever its index in a grid."""
    return json.dumps(
        {p: float(v) if isinstance(v, (int, float)) else str(v) for p, v in assignment.items()}, sort_keys=True
    )


def point_tag(assignment: dict) -> str:
    """8 hex digits of the point's key (part of its run names)."""
    return hashlib.sha256(point_key(assignment).encode()).hexdigest()[:8]


def point_seed(base_seed: int, assignment: dict, k: int) -> int:
    """The k-th seed of a point: from `--param seed=...` if swept, else the scenario's."""
    seed = assignment.get("seed", base_seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UserError(f"--param seed={seed!r}: a seed is an integer >= 0")
    return seed + k


def point_scenario(base_text: str, where: str, name: str, seed: int, assignment: dict):
    """The validated scenario of one point (a ScenarioError names the bad path and value)."""
    from rlspaace.scenario.load import parse_scenario

    doc = yaml.safe_load(base_text)
    for path, value in assignment.items():
        if path != "seed":  # the point's seed is `seed` (point_seed)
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


def sweep(
    base,
    *,
    params: list[Param],
    out_dir: Path,
    controllers: list[str],
    seeds: int = 1,
    max_episodes: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    metric: str = "peak_excursion_pct",
    progress=None,
) -> dict:
    """Run the grid (module docstring); {"file", "figure", "runs", "skipped", "kept"}."""
    from rlspaace import store
    from rlspaace.report import plots
    from rlspaace.store import provenance

    if base.source_text is None:
        raise UserError("a sweep needs a scenario loaded from a file (its text is the base of every point)")
    if seeds < 1:
        raise UserError(f"--seeds must be >= 1, got {seeds}")
    check_metric(metric)
    t0 = time.time()
    out_dir = Path(out_dir)
    path = out_dir / "sweep.h5"
    points = grid(params)
    n_asked = len(points)
    done: set = set()
    rows: list = []
    texts: dict = {}
    if resume and path.exists():
        points, done, rows, texts, params = _resumed(store.read_sweep(path), path, points, params)
    elif path.exists() and not resume:
        raise UserError(f"{path} exists: add --resume to continue that sweep, or choose another --out")
    jobs = []
    for i, assignment in enumerate(points):
        for k in range(seeds):
            seed = point_seed(base.seed, assignment, k)
            name = f"{base.name}-p{point_tag(assignment)}-s{seed}"
            s = point_scenario(base.source_text, str(base.source_path), name, seed, assignment)
            jobs.append((i, seed, assignment, s))
    todo = [j for j in jobs if (j[0], j[1]) not in done]
    for i, _, _, s in reversed(jobs):  # each point's first seed
        texts.setdefault(i, s.source_text)
    prov = provenance.from_scenario(base, command="sweep", wall_time_start_s=t0)

    def finish(job, point_rows):
        i, seed, assignment, _ = job
        for r in point_rows:
            rows.append(
                {
                    "point": i,
                    "seed": seed,
                    **{
                        f"param:{p}": float(v) if isinstance(v, (int, float)) else str(v) for p, v in assignment.items()
                    },
                    **r,
                }
            )
        done.add((i, seed))
        store.write_sweep(
            path,
            provenance=prov,
            params={p.path: list(p.values) for p in params},
            rows=rows,
            point_texts=texts,
            finished=sorted(done),
        )
        if progress is not None:
            progress({"point": i, "seed": seed, **assignment, "finished": len(done), "of": len(jobs)})

    points_dir = out_dir / "points"
    with store.results_lock(out_dir, "rlspaace sweep"):
        try:
            _run(todo, finish, controllers, points_dir, max_episodes, workers, scheduler)
        except KeyboardInterrupt:
            raise Interrupted(
                f"sweep stopped with {len(done)} of {len(jobs)} runs finished, kept in {path}; run the "
                "same command with --resume to do the rest"
            ) from None
        if not path.exists():  # everything was done already and nothing rewrote the file
            raise UserError(f"{path}: nothing to do")
        fig = plots.plot_sweep(path, out_dir / f"sweep-{metric}.png", param=params[0].path, metric=metric)
    asked = [j for j in jobs if j[0] < n_asked]
    return {
        "file": str(path),
        "figure": str(fig),
        "runs": len(asked),
        "skipped": sum(1 for j in asked if j not in todo),
        "kept": len(jobs) - len(asked),
    }  # finished before, not in this grid: still in the table


def check_metric(metric: str) -> None:
    """A numeric metric column of the sweep table, or a UserError listing them (before any run)."""
    from rlspaace.analysis.metrics import FIELD_UNITS

    numeric = sorted(k for k, unit in FIELD_UNITS.items() if unit and k not in ("paradigm",))
    if metric not in numeric:
        raise UserError(f"--metric {metric!r} is not a numeric metric of the sweep table; expected one of {numeric}")


def _resumed(old: dict, path: Path, points: list[dict], params: list[Param]):
    """Match a sweep file's finished runs to this grid by their values: (points, done, rows,
    texts, params) where points are this grid's, then the file's points not in it (kept)."""
    old_params = [Param(p, tuple(v)) for p, v in old["params"].items()]
    if [p.path for p in old_params] != [p.path for p in params]:
        raise UserError(
            f"{path} sweeps {[p.path for p in old_params]}, this command {[p.path for p in params]}: "
            "--resume continues a sweep of the same parameters; choose another --out"
        )
    # each finished point's values, from its rows (a point is its values, not its index)
    old_points: dict[int, dict] = {}
    for r in old["rows"]:
        old_points.setdefault(int(r["point"]), {p.path: r[f"param:{p.path}"] for p in params})
    index = {point_key(a): i for i, a in enumerate(points)}
    points = list(points)
    remap = {}
    for i, a in sorted(old_points.items()):
        key = point_key(a)
        if key not in index:  # finished before, not asked for now: kept in the table
            index[key] = len(points)
            points.append(a)
        remap[i] = index[key]
    done = {(remap[i], seed) for i, seed in old["finished"] if i in remap}
    rows = [{**r, "point": remap[int(r["point"])]} for r in old["rows"] if int(r["point"]) in remap]
    texts = {remap[i]: t for i, t in old["point_texts"].items() if i in remap}
    merged = []
    for p, o in zip(params, old_params):
        merged.append(Param(p.path, tuple(dict.fromkeys(list(p.values) + list(o.values)))))
    return points, done, rows, texts, merged


def _run(todo, finish, controllers, points_dir, max_episodes, workers, scheduler) -> None:
    """Every job of `todo` through run_point, on Dask if asked; `finish(job, rows)` as each ends."""
    from rlspaace.workflows import parallel

    if parallel.wants_cluster(workers, scheduler) and todo:
        from distributed import as_completed

        recorded: set = set()

        def take(futures: dict) -> None:  # every finished job is recorded as soon as it is seen
            for k, f in list(futures.items()):
                if k not in recorded and (isinstance(f, parallel.Outcome) or f.done()):
                    recorded.add(k)
                    finish(todo[k], f.result())

        with parallel.task_pool(workers=workers, scheduler=scheduler, soon=True) as (client, share):
            calls = [(run_point, (j[3], controllers, points_dir, max_episodes), {}) for j in todo]
            futs = parallel.side_by_side(client, calls, share, between=take)
            rest = {f: k for k, f in enumerate(futs) if k not in recorded}
            for fut in as_completed(list(rest)):
                finish(todo[rest[fut]], fut.result())
    else:
        for j in todo:
            finish(j, run_point(j[3], controllers, points_dir, max_episodes))
