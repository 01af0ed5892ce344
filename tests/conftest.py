"""Shared fixtures: the slow marker, the Middlebury data and small random problems."""

from __future__ import annotations

import pytest

from energy_stereo.data import find_data_root


def pytest_addoption(parser):
    parser.addoption(
        "--run-slow",
        action="store_true",
        default=False,
        help="also run the tests marked slow (real data, long runs); CI does",
    )


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-slow"):
        return
    selected, deselected = [], []
    for item in items:
        (deselected if "slow" in item.keywords else selected).append(item)
    if deselected:
        config.hook.pytest_deselected(items=deselected)
        items[:] = selected


@pytest.fixture(scope="session")
def data_root():
    root = find_data_root()
    if root is None:
        pytest.skip(
            "Middlebury data not found: set ENERGY_STEREO_DATA or put shared/data/middlebury beside the repo"
        )
    return root
