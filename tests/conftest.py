from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, settings

from gridmap.app.compute import bundled_recording
from tests.helpers import simulate

# On a developer's machine hypothesis explores new examples every run; CI runs a
# fixed set, so that its verdict does not depend on the draw.
# Draws are judged by what they hold, not how long a busy machine took to make them.
SLOW_IS_FINE = [HealthCheck.too_slow]
settings.register_profile("dev", max_examples=40, deadline=None, suppress_health_check=SLOW_IS_FINE)
settings.register_profile(
    "ci", max_examples=40, deadline=None, derandomize=True, database=None, suppress_health_check=SLOW_IS_FINE
)
# Mutation runs test thousands of mutants: a few fixed draws each sort the killed from the rest,
# and what is left alive is tested again under the full profile (scripts/mutate.py confirm).
# A failing draw is not shrunk: a mutant needs one failure, not the smallest.
settings.register_profile(
    "mutants",
    max_examples=8,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=SLOW_IS_FINE,
)


def pytest_configure(config: pytest.Config) -> None:
    profile = os.environ.get("GRIDMAP_HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI") else "dev")
    if profile not in ("dev", "ci", "mutants"):
        raise pytest.UsageError(f"GRIDMAP_HYPOTHESIS_PROFILE={profile!r}: choose dev, ci or mutants")
    settings.load_profile(profile)


@pytest.fixture(scope="session")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 steps of the default tour, seed 0."""
    return simulate(40, tmp_path_factory.mktemp("rec") / "small.mcap")


@pytest.fixture(scope="session")
def bundled() -> Path:
    return bundled_recording()
