"""Fixtures shared by the tools/tests suites. Plain helpers (the ibb-sim locator, log writers,
scenario segment builders, replay) live in test_sim_cli.py, which the suites import."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT / "tools") not in sys.path:
    sys.path.insert(0, str(ROOT / "tools"))


@pytest.fixture(scope="session")
def scenario_log(tmp_path_factory):
    """scenario_log(scenario, seed) -> path of the native log of a scenario dict (docs/scenarios.md),
    written by ibb-scenario's generator with its truth files beside it (LOG.truth.csv,
    LOG.events.csv). Each call generates into a fresh directory."""
    from ibb.scenario import run as scenario_run, write_outputs

    def make(scenario, seed):
        d = tmp_path_factory.mktemp(scenario["name"])
        log = d / "drive.ibb"
        write_outputs(scenario_run(scenario=scenario, seed=seed), str(log))
        return log

    return make
