"""`rlspaace migrate`: rewrite a format-1 scenario file as format 2, keeping its comments.

Format 2 renames keys whose meaning was ambiguous, and keeps every result the same:
* training.settle_time_s -> training.pre_event_s, with the value the runner really used,
  min(settle_time_s, 1 ms) (format 1 capped it silently);
* training.episode_length_s -> training.post_event_s (an episode ran this long after its event);
* events: load t_off_s (absolute) -> off_after_s (after t_s); fault clear_t_s -> clear_after_s;
  fault phase -> phases;
* `format_version: 2` is written at the top.
Edits are made on the text at the YAML nodes' positions, so comments and layout stay.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from rlspaace.errors import ScenarioError

#: format 1 capped the pre-event time at this (rlspaace 0.1 episodes.PRE_EVENT_S)
FORMAT1_PRE_EVENT_CAP_S = 1e-3


def _mapping(node, key):
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if k.value == key:
                return k, v
    return None, None


def _num(text: str) -> str:
    return repr(float(text)) if "e" not in repr(float(text)) else f"{float(text):.10g}"


def migrate_text(text: str, where: str = "<scenario>") -> tuple[str, list[str]]:
    """Format-2 text of a format-1 scenario, and a line per change. Format 2 is returned unchanged."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{where}: YAML error: {exc}") from None
    if not isinstance(root, yaml.MappingNode):
        raise ScenarioError(f"{where}: a scenario must be a YAML mapping")
    _, version = _mapping(root, "format_version")
    if version is not None and version.value == "2":
        return text, []
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement) in character offsets
    notes: list[str] = []

    def rename(key_node, new: str):
        edits.append((key_node.start_mark.index, key_node.end_mark.index, new))

    def revalue(value_node, new: str):
        edits.append((value_node.start_mark.index, value_node.end_mark.index, new))

    _, training = _mapping(root, "training")
    if training is not None:
        k, v = _mapping(training, "settle_time_s")
        if k is not None:
            value = min(float(v.value), FORMAT1_PRE_EVENT_CAP_S)
            rename(k, "pre_event_s")
            revalue(v, f"{value:g}")
            notes.append(f"training.settle_time_s {v.value} -> pre_event_s {value:g} (the value format 1 used)")
        k, v = _mapping(training, "episode_length_s")
        if k is not None:
            rename(k, "post_event_s")
            notes.append("training.episode_length_s -> post_event_s")
        if _mapping(training, "settle_time_s")[0] is None and _mapping(training, "pre_event_s")[0] is None:
            pass  # the defaults of both formats give the same pre-event time (1 ms)
    _, events = _mapping(root, "events")
    if isinstance(events, yaml.SequenceNode):
        for i, ev in enumerate(events.value):
            _, t = _mapping(ev, "t_s")
            for old, new in (("t_off_s", "off_after_s"), ("clear_t_s", "clear_after_s")):
                k, v = _mapping(ev, old)
                if k is not None and v.value not in ("null", "~", ""):
                    rename(k, new)
                    after = float(v.value) - float(t.value)
                    revalue(v, f"{after:.10g}")
                    notes.append(f"events[{i}].{old} {v.value} -> {new} {after:.10g}")
                elif k is not None:
                    rename(k, new)
            k, v = _mapping(ev, "phase")
            if k is not None:
                rename(k, "phases")
                notes.append(f"events[{i}].phase -> phases")
    out = text
    for start, end, new in sorted(edits, reverse=True):
        out = out[:start] + new + out[end:]
    k, _ = _mapping(root, "name")
    at = k.start_mark.index if k is not None else 0
    if version is None:
        out = out[:at] + "format_version: 2\n" + out[at:]
    else:
        out = out[: version.start_mark.index] + "2" + out[version.end_mark.index :]
    notes.append("format_version: 2")
    return out, notes


def migrate_file(path: Path) -> tuple[str, list[str]]:
    """Format-2 text of the scenario file `path` (validated) and a line per change; the
    caller writes it (rlspaace.workflows.migrate, through the store's write layer)."""
    from rlspaace.scenario.load import MAX_YAML_NODES, parse_scenario, read_scenario_text, yaml_node_count

    p = Path(path)
    text, _ = read_scenario_text(p)  # bounded: size, regular file
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        root = None  # migrate_text reports it
    if root is not None and yaml_node_count(root, MAX_YAML_NODES) > MAX_YAML_NODES:
        raise ScenarioError(
            f"{p}: more than {MAX_YAML_NODES} YAML nodes (counting each alias as the copy it "
            "expands to); a scenario is far smaller: is this a YAML alias bomb?"
        )
    new, notes = migrate_text(text, str(p))
    parse_scenario(new, f"{p} (migrated)")  # refuse to write a file that does not validate
    return new, notes
