"""The same policy content as the C header, as JSON, with its JSON Schema
(rlspaace export --format json)."""

from __future__ import annotations

from rlspaace.export.policy import Policy

FORMAT = "rlspaace-policy/2"  # 2: source is {file, sha256}, no longer a path

POLICY_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "rlspaace greedy RL-SPAACE policy",
    "description": "m = actions_m[a], a = decision_matrix[ie][ide] (the default action where -1 or inside the "
    "settle band with pass_in_band); ie, ide: equal half-open bins of e_range / de_dt_range_per_s, "
    "below lo (and NaN) bin 0, at or above hi the last bin.",
    "type": "object",
    "required": ["format", "source", "policies"],
    "additionalProperties": False,
    "properties": {
        "format": {"const": FORMAT},
        "source": {
            "type": "object",
            "description": "the training file, by name and content",
            "required": ["file", "sha256"],
            "additionalProperties": False,
            "properties": {"file": {"type": "string"}, "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"}},
        },
        "policies": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/policy"}},
    },
    "$defs": {
        "range": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
        "paradigm": {
            "type": "object",
            "required": [
                "paradigm",
                "index",
                "actions_m",
                "e_range",
                "de_dt_range_per_s",
                "n_e_bins",
                "n_de_bins",
                "default_action",
                "action_reference",
                "decision_matrix",
            ],
            "additionalProperties": False,
            "properties": {
                "paradigm": {"enum": ["increase", "decrease", "disturbance"]},
                "index": {"type": "integer", "minimum": 0, "maximum": 2},
                "actions_m": {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": 16},
                "e_range": {"$ref": "#/$defs/range"},
                "de_dt_range_per_s": {"$ref": "#/$defs/range"},
                "n_e_bins": {"type": "integer", "minimum": 1},
                "n_de_bins": {"type": "integer", "minimum": 1},
                "default_action": {"type": "integer", "minimum": 0},
                "action_reference": {"enum": ["setpoint", "scale"]},
                "decision_matrix": {
                    "type": "array",
                    "items": {"type": "array", "items": {"type": "integer", "minimum": -1, "maximum": 15}},
                },
            },
        },
        "policy": {
            "type": "object",
            "required": ["inverter", "settle_band", "pass_in_band", "paradigms"],
            "additionalProperties": False,
            "properties": {
                "inverter": {"type": "string"},
                "settle_band": {"type": "number", "exclusiveMinimum": 0},
                "pass_in_band": {"type": "boolean"},
                "paradigms": {"type": "array", "minItems": 3, "maxItems": 3, "items": {"$ref": "#/$defs/paradigm"}},
            },
        },
    },
}


def policy_document(policies: list[Policy], source: dict) -> dict:
    return {
        "format": FORMAT,
        "source": dict(source),
        "policies": [
            {
                "inverter": pol.inverter,
                "settle_band": pol.settle_band,
                "pass_in_band": pol.pass_in_band,
                "paradigms": [
                    {
                        "paradigm": pp.paradigm,
                        "index": i,
                        "actions_m": [float(m) for m in pp.actions_m],
                        "e_range": [float(v) for v in pp.e_range],
                        "de_dt_range_per_s": [float(v) for v in pp.de_dt_range_per_s],
                        "n_e_bins": int(pp.matrix.shape[0]),
                        "n_de_bins": int(pp.matrix.shape[1]),
                        "default_action": pp.default_action,
                        "action_reference": pp.action_reference,
                        "decision_matrix": pp.matrix.astype(int).tolist(),
                    }
                    for i, pp in enumerate(pol.paradigms)
                ],
            }
            for pol in policies
        ],
    }
