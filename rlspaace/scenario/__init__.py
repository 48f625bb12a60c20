"""Scenario format (pydantic models) and loading."""

from rlspaace.scenario.load import load_scenario, parse_scenario, scenario_json_schema
from rlspaace.scenario.schema import Scenario

__all__ = ["Scenario", "load_scenario", "parse_scenario", "scenario_json_schema"]
