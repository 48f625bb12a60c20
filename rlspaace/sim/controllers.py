"""The supplementary controllers: one registry read by every layer above the kernels.

An entry names the controller once (`name`, the spelling shown to the user; `aliases`
accepted on input), says which kernel kind its supervised inverters run
(rlspaace.slots.KIND_NAMES), where the scenario keeps its settings, how its settings row
is built (`row_keywords`, used by rlspaace.sim.build.controller_rows), what it needs to
run (trained tables, a tuning record), whether a run of it can stream to its file above
the memory limit, and how tables and figures show it. A controller of an existing kernel
kind is one entry here; a new kernel kind is its kernel file plus three small edits, listed
and tested in docs/extending.md.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from rlspaace.errors import UserError
from rlspaace.scenario.schema import PARADIGMS
from rlspaace.slots import DIST_SCALE_FIXED, DIST_SCALE_SETPOINT, SPAACE_KEYWORDS


@dataclass(frozen=True)
class PlotStyle:
    color: str | None  # None: the next colour of matplotlib's cycle
    linestyle: str
    zorder: int  # drawn above the lower ones


def rl_spaace_keywords(rl) -> dict:
    """make_par keywords of RL-SPAACE settings (rlspaace.scenario.controllers.RlSpaaceSettings);
    every row carries them (the paradigm classifier and the reward read them for any kind)."""
    pars = [getattr(rl.paradigms, p) for p in PARADIGMS]
    return dict(
        settle_band=rl.settle_band,
        trigger_band=rl.trigger_band,
        trigger_t_pred_s=rl.trigger_t_pred_s,
        onset_state=rl.onset_state,
        settle_count=rl.settle_hold_decisions,
        limit_band=rl.limit_band,
        limit_of_step=rl.limit_reference == "setpoint_or_step",
        pass_in_band=rl.pass_through_in_band,
        violation_terminal=rl.violation_terminal,
        dist_scale_mode=DIST_SCALE_SETPOINT
        if rl.paradigms.disturbance.normalise_by == "setpoint"
        else DIST_SCALE_FIXED,
        lam=rl.penalty_lambda,
        gamma=rl.gamma,
        violation_reward=rl.violation_reward,
        n_e=rl.n_e_bins,
        n_de=rl.n_de_bins,
        e_range=tuple(tuple(p.e_range) for p in pars),
        de_range_per_s=tuple(tuple(p.de_dt_range_per_s) for p in pars),
        m_values=tuple(tuple(p.actions_m) for p in pars),
        action_of_scale=tuple(p.action_reference == "scale" for p in pars),
    )


def spaace_keywords(sp, override: dict | None = None) -> dict:
    """make_par keywords of SPAACE settings (rlspaace.scenario.controllers.SpaaceSettings),
    `override` of m / t_pred_s taking precedence (spaace-tuned)."""
    settings = {"m": sp.m, "t_pred_s": sp.t_pred_s, **(override or {})}
    return dict(
        spaace_m=settings["m"],
        spaace_t_pred_s=settings["t_pred_s"],
        spaace_relative=sp.limits_relative,
        spaace_x_min=sp.x_min_pu,
        spaace_x_max=sp.x_max_pu,
    )


def _no_keywords(s, inv, comm_interval_s: float, override: dict | None) -> tuple[dict, float]:
    """A kind without settings of its own: the SPAACE slots stay empty."""
    return dict.fromkeys(SPAACE_KEYWORDS), comm_interval_s


def _spaace_keywords(s, inv, comm_interval_s: float, override: dict | None) -> tuple[dict, float]:
    """SPAACE's (m, t_pred) and limits, `override` taking precedence (spaace-tuned); its own
    communication interval if it sets one."""
    sp = s.spaace_of(inv.name)
    if sp is None:
        raise ValueError(f"the scenario has no SPAACE settings for {inv.name} (controllers.spaace is null)")
    return spaace_keywords(sp, override), sp.comm_interval_s or comm_interval_s


@dataclass(frozen=True)
class Controller:
    name: str  # the one spelling shown to the user (CLI, result files, tables)
    display_name: str  # legends and figure labels
    kernel_kind: str  # rlspaace.slots.KIND_NAMES key of a supervised inverter's row
    settings: str | None  # field of Scenario.controllers holding its settings (None: none needed)
    row_keywords: Callable  # (scenario, inverter, comm_interval_s, override) -> (make_par keywords, comm)
    needs_tables: bool  # runs the trained RL-SPAACE tables
    needs_tuning: bool  # runs the tuned settings of `rlspaace tune spaace`
    streamable: bool  # one run per scenario, so it can stream to its file (rlspaace.workflows.streaming)
    style: PlotStyle
    aliases: tuple[str, ...] = ()

    def available(self, s) -> bool:
        """The scenario has this controller's settings."""
        return self.settings is None or getattr(s.controllers, self.settings) is not None


#: in display order: tables, figures' legends and evaluation runs follow it
REGISTRY: tuple[Controller, ...] = (
    Controller(
        "baseline",
        "baseline",
        "baseline",
        None,
        _no_keywords,
        needs_tables=False,
        needs_tuning=False,
        streamable=True,
        style=PlotStyle("tab:gray", "-", 1),
        aliases=("none",),
    ),
    Controller(
        "spaace",
        "SPAACE",
        "spaace",
        "spaace",
        _spaace_keywords,
        needs_tables=False,
        needs_tuning=False,
        streamable=True,
        style=PlotStyle("tab:blue", "--", 2),
    ),
    Controller(
        "rl-spaace",
        "RL-SPAACE",
        "rl_spaace",
        "rl_spaace",
        _no_keywords,
        needs_tables=True,
        needs_tuning=False,
        streamable=True,
        style=PlotStyle("tab:red", "-", 4),
        aliases=("rl_spaace", "rlspaace", "rl"),
    ),
    Controller(
        "spaace-tuned",
        "SPAACE (tuned)",
        "spaace",
        "spaace",
        _spaace_keywords,
        needs_tables=False,
        needs_tuning=True,
        streamable=False,
        style=PlotStyle("tab:green", "-.", 3),
        aliases=("spaace_tuned", "tuned"),
    ),
)
CONTROLLERS: tuple[str, ...] = tuple(c.name for c in REGISTRY)
_BY_NAME = {c.name: c for c in REGISTRY}
_ALIASES = {a: c.name for c in REGISTRY for a in c.aliases}


def controller(name: str) -> Controller:
    """The entry of `name` (any case, an alias accepted); a UserError with the nearest name."""
    key = name.strip().lower()
    if key in _BY_NAME:
        return _BY_NAME[key]
    if key in _ALIASES:
        return _BY_NAME[_ALIASES[key]]
    close = difflib.get_close_matches(key, list(_BY_NAME) + list(_ALIASES), n=1, cutoff=0.4)
    hint = f"; did you mean {_ALIASES.get(close[0], close[0])!r}?" if close else ""
    raise UserError(f"unknown controller {name!r}{hint} (controllers: {', '.join(CONTROLLERS)})")


def canonical(name: str) -> str:
    """The one spelling of a controller name (see `controller`)."""
    return controller(name).name


def rank(name: str) -> int:
    """Display position of a controller (unknown names after the registry's)."""
    return CONTROLLERS.index(name) if name in _BY_NAME else len(CONTROLLERS)


def style(name: str) -> PlotStyle:
    """Colour, line style and z-order of a controller's curves (others, e.g. the deep-RL
    agents: dotted, each in the next colour of the cycle)."""
    return _BY_NAME[name].style if name in _BY_NAME else PlotStyle(None, ":", 0)


def display_name(name: str) -> str:
    return _BY_NAME[name].display_name if name in _BY_NAME else name
