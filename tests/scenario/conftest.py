from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def case1_text() -> str:
    return (SCENARIOS / "case1.yaml").read_text()
