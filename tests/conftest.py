"""Fixtures over the FMUs in dist/: SimplifiedDiesel must be there; the others are skipped until built."""

from __future__ import annotations

import pytest

from exercise import ALL_FMUS, DIST, ENGINES, REQUIRED
from spool.cosim import Fmu


def fmu_path(name: str):
    path = DIST / f"{name}.fmu"
    if not path.is_file():
        if name in REQUIRED:
            pytest.fail(f"{path} is missing: `make fmus` must build it")
        pytest.skip(f"{name}.fmu not built yet")
    return path


@pytest.fixture(params=ALL_FMUS)
def any_fmu(request) -> Fmu:
    """Each FMU of SPEC section 1 that is in dist/."""
    return Fmu.open(fmu_path(request.param))


@pytest.fixture(params=ENGINES)
def engine(request) -> Fmu:
    """Each engine FMU in dist/ (they share the engine interface of SPEC section 3)."""
    return Fmu.open(fmu_path(request.param))


@pytest.fixture
def simplified() -> Fmu:
    return Fmu.open(fmu_path("SimplifiedDiesel"))
