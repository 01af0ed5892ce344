"""ICM stops at a local minimum with respect to single-node changes."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_grid_problem

from energy_stereo import Problem, Smoothness, evaluate
from solvers import solve


def is_local_minimum(problem: Problem, labels: np.ndarray) -> bool:
    base = evaluate(problem, labels).total
    flat = labels.reshape(-1)
    for p in range(flat.size):
        for l in range(problem.n_labels):
            trial = flat.copy()
            trial[p] = l
            if evaluate(problem, trial.reshape(labels.shape)).total < base:
                return False
    return True


@pytest.mark.parametrize("schedule", ["sequential", "checkerboard"])
@pytest.mark.parametrize("neighborhood", [4, 8])
def test_converges_to_local_minimum(schedule, neighborhood):
    rng = np.random.default_rng(neighborhood)
    for _ in range(3):
        problem = random_grid_problem(rng, (5, 6), 4, Smoothness.truncated_linear(2), neighborhood)
        result = solve(problem, "icm", schedule=schedule, init="zeros")
        assert result.status == "converged"
        assert is_local_minimum(problem, result.labels)


def test_checkerboard_needs_grid():
    problem = Problem.from_edges(np.zeros((3, 2)), [[0, 1], [1, 2]])
    with pytest.raises(ValueError, match="grid"):
        solve(problem, "icm", schedule="checkerboard")
    assert solve(problem, "icm").status == "converged"


def test_icm_improves_wta_on_smooth_problem():
    rng = np.random.default_rng(0)
    truth = np.repeat(np.arange(4), 5)[None, :].repeat(6, axis=0)
    unary = rng.integers(5, 15, size=(6, 20, 4)).astype(np.int32)
    unary[np.arange(6)[:, None], np.arange(20)[None, :], truth] -= 6
    problem = Problem(unary, Smoothness.truncated_linear(2), 4)
    wta, icm = solve(problem, "wta"), solve(problem, "icm")
    assert icm.energy.total < wta.energy.total
    assert (icm.labels == truth).mean() >= (wta.labels == truth).mean()


def test_lowest_ties_option():
    problem = Problem(np.zeros((2, 3, 3), np.int32), "potts", 1)
    keep = solve(problem, "icm", init=np.full((2, 3), 2))
    lowest = solve(problem, "icm", init=np.full((2, 3), 2), ties="lowest")
    assert np.all(keep.labels == 2)  # every label is tied; keep stays
    assert lowest.energy.total == keep.energy.total == 0
    with pytest.raises(ValueError, match="ties"):
        solve(problem, "icm", ties="random")


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, energy", [("tsukuba", 2_412_321), ("venus", 12_347_398), ("teddy", 3_132_733)]
)
def test_reproduces_middlebury_library_icm(data_root, name, energy):
    from energy_stereo import mrf2008, mrf2008_reference

    problem = mrf2008(name, data_root)
    result = solve(problem, "icm", ties="lowest")  # from WTA, raster order, like the MRF library
    assert result.energy.total == energy
    assert np.array_equal(result.labels, mrf2008_reference(name, "icm", data_root))
