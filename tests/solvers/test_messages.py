"""Belief propagation and TRW-S: exact on trees, valid monotone bounds, schedules, coarse-to-fine."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from helpers import SMOOTHNESS_CASES, brute_force, random_grid_problem, random_table

from energy_stereo import InputError, OptionError, Problem, Smoothness, evaluate
from solvers import solve
from solvers._messages import (
    Graph,
    decode_sequential,
    new_messages,
    run_pass,
    sequential_schedule,
    sweep_schedules,
)
from solvers.bp import coarsen

CASES = [*SMOOTHNESS_CASES, "table"]
BP_FORMS = [
    {"variant": "M"},
    {"variant": "S"},
    {"variant": "M", "decode": "beliefs"},
    {"variant": "S", "decode": "beliefs"},
    {"variant": "M", "damping": 0.0},
    {"variant": "S", "damping": 0.5},
]


def smoothness(case: str, rng: np.random.Generator, n_labels: int) -> Smoothness:
    return Smoothness.from_table(random_table(rng, n_labels)) if case == "table" else SMOOTHNESS_CASES[case]


def chain(case: str, seed: int, shape=(1, 7), n_labels=4) -> Problem:
    rng = np.random.default_rng(seed)
    return random_grid_problem(rng, shape, n_labels, smoothness(case, rng, n_labels), 4)


def random_tree(case: str, seed: int, n=8, n_labels=3) -> Problem:
    """A random tree as a general graph (each node joined to an earlier one)."""
    rng = np.random.default_rng(seed)
    parents = [int(rng.integers(0, i)) for i in range(1, n)]
    edges = np.array([[p, i] for i, p in zip(range(1, n), parents)])
    unary = rng.integers(0, 20, size=(n, n_labels))
    weights = rng.integers(1, 4, size=len(edges))
    return Problem.from_edges(unary, edges, smoothness(case, rng, n_labels), 2, edge_weights=weights)


@pytest.mark.parametrize("case", CASES)
def test_exact_on_chains_and_trees(case):
    for seed in range(3):
        for problem in (chain(case, seed), chain(case, seed, shape=(6, 1)), random_tree(case, seed)):
            optimum, _ = brute_force(problem)
            dp = solve(problem, "dp").energy.total if problem.is_grid and problem.shape[0] == 1 else optimum
            assert dp == optimum
            result = solve(problem, "trws")
            assert result.energy.total == optimum
            assert result.status == "converged", "the bound proves optimality on a tree"
            assert optimum - 1 < result.lower_bound <= optimum + 1e-6
            for form in BP_FORMS:
                result = solve(problem, "bp", **form)
                assert result.energy.total == optimum, form
                assert result.energy == evaluate(problem, result.labels)
                if result.info["damping"] == 0:
                    assert result.status == "converged" and result.iterations <= 3, form


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("neighborhood", [4, 8, None])
def test_trws_bound_is_valid_and_monotone(case, neighborhood):
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        grid = random_grid_problem(
            rng, (3, 3), 3, smoothness(case, rng, 3), neighborhood or 4, integer=seed != 3
        )
        if neighborhood is None:
            src, dst, w = grid.edges()
            edges = np.concatenate([np.stack([src, dst], 1), [[0, 8], [2, 6]]])
            grid = Problem.from_edges(
                grid.unary_flat(), edges, grid.smoothness, grid.lam, edge_weights=np.r_[w, 1, 2]
            )
        optimum, _ = brute_force(grid)
        result = solve(grid, "trws", max_iter=60)
        bounds = [h.bound for h in result.history if h.bound is not None]
        assert bounds, "a bound at every iteration"
        scale = 1e-9 * max(1.0, abs(optimum))
        assert all(b >= a - scale for a, b in itertools.pairwise(bounds)), "the bound never decreases"
        assert result.lower_bound <= optimum + scale <= result.energy.total + 2 * scale
        assert result.lower_bound == pytest.approx(max(bounds))
        assert result.energy == evaluate(grid, result.labels)
        for form in BP_FORMS[:2]:
            bp = solve(grid, "bp", max_iter=30, **form)
            assert bp.energy.total >= optimum - scale and bp.lower_bound is None


def test_trws_stops_at_a_gap_and_on_time():
    rng = np.random.default_rng(5)
    problem = random_grid_problem(rng, (12, 12), 6, Smoothness.truncated_linear(3), 4)
    loose = solve(problem, "trws", gap_tol=0.5)
    assert loose.status == "converged" and loose.iterations == 1
    assert loose.energy.total - loose.lower_bound <= 0.5 * loose.energy.total
    assert solve(problem, "trws", time_limit=0.0).iterations == 1
    zero = solve(problem, "trws", max_iter=0)
    assert zero.iterations == 0 and zero.lower_bound is None
    with pytest.raises(OptionError, match="gap_tol"):
        solve(problem, "trws", gap_tol=-1)


def test_bp_options_are_checked():
    problem = chain("potts", 0)
    for bad, match in (
        ({"variant": "X"}, "variant"),
        ({"damping": 1.0}, "damping"),
        ({"damping": "0.2"}, "damping"),
        ({"decode": "max"}, "decode"),
        ({"coarse_to_fine": -1}, "coarse_to_fine"),
        ({"coarse_iter": 0}, "coarse_iter"),
        ({"tol": -1}, "tol"),
    ):
        with pytest.raises(OptionError, match=match):
            solve(problem, "bp", **bad)
    with pytest.raises(InputError, match="grid"):
        solve(random_tree("potts", 0), "bp", coarse_to_fine=1)
    assert solve(problem, "bp", variant="m").options["variant"] == "m"


@pytest.mark.parametrize("neighborhood", [4, 8])
@pytest.mark.parametrize("shape", [(4, 6), (5, 7)])
def test_coarse_problem_is_the_block_constant_energy(neighborhood, shape):
    rng = np.random.default_rng(9)
    case = "table" if neighborhood == 4 else "truncated_quadratic"  # asymmetric tables are exact on 4-grids
    fine = random_grid_problem(rng, shape, 4, smoothness(case, rng, 4), neighborhood)
    table = fine.V.copy()
    np.fill_diagonal(table, rng.integers(0, 3, size=4))  # V(l, l) != 0 lands in the block costs
    if case == "table":
        fine = Problem(fine.unary, Smoothness.from_table(table), fine.lam, weights=fine.weights)
    coarse = coarsen(fine)
    assert coarse.shape == (-(-shape[0] // 2), -(-shape[1] // 2))
    for _ in range(5):
        block = rng.integers(0, 4, size=coarse.shape)
        upsampled = np.repeat(np.repeat(block, 2, 0), 2, 1)[: shape[0], : shape[1]]
        assert evaluate(coarse, block).total == evaluate(fine, upsampled).total


def test_coarse_to_fine_runs_and_helps_the_start():
    rng = np.random.default_rng(2)
    truth = np.repeat(np.repeat(rng.integers(0, 6, size=(4, 4)), 8, 0), 8, 1)
    unary = rng.integers(0, 30, size=(32, 32, 6))
    unary[np.arange(32)[:, None], np.arange(32)[None, :], truth] = 0
    problem = Problem(unary, Smoothness.truncated_linear(2), 10)
    flat = solve(problem, "bp", max_iter=1)
    pyramid = solve(problem, "bp", max_iter=1, coarse_to_fine=3)
    assert pyramid.info["levels"] == 4
    assert pyramid.energy.total <= flat.energy.total
    assert pyramid.energy == evaluate(problem, pyramid.labels)


def test_schedules_give_the_order_independent_result():
    """Parallel blocks reproduce raster order exactly on 4-grids; line bands never matter."""
    rng = np.random.default_rng(4)
    problem = random_grid_problem(rng, (23, 37), 5, Smoothness.truncated_linear(2), 4)
    graph = Graph.of(problem)
    results = []
    for strips in (1, 2, 3):
        schedule = sequential_schedule(problem, graph, strips=strips)
        if strips == 1:
            assert np.array_equal(schedule.order, np.arange(problem.n_nodes))
        msgs = new_messages(graph, 1)
        for _ in range(3):
            run_pass(graph, schedule, msgs, backward=False, gamma=schedule.gamma)
            bound, _ = run_pass(graph, schedule, msgs, backward=True, gamma=schedule.gamma, bound=True)
        results.append((bound, decode_sequential(graph, schedule, msgs)))
    assert all(r[0] == pytest.approx(results[0][0], rel=1e-12) for r in results)
    assert all(np.array_equal(r[1], results[0][1]) for r in results)
    swept = []
    for bands in (1, 16):
        msgs = new_messages(graph, 2)
        for schedule in sweep_schedules(problem, graph, bands=bands):
            for backward in (False, True):
                run_pass(graph, schedule, msgs, backward=backward, gamma=np.ones(problem.n_nodes))
        swept.append(msgs)
    assert np.array_equal(swept[0], swept[1])


def test_trws_gamma_counts_monotonic_chains():
    problem = random_grid_problem(np.random.default_rng(0), (3, 4), 2, Smoothness.potts(), 4)
    schedule = sequential_schedule(problem, Graph.of(problem))
    gamma = schedule.gamma.reshape(3, 4)
    assert gamma[1, 1] == 0.5 and gamma[0, 3] == 1.0 and gamma[2, 0] == 1.0 and gamma[0, 0] == 0.5


# --- the mrf2008 figures of the Middlebury library (shared/benchmarks.md), slow --------------------

LIBRARY_TRWS = {  # energy <=, bound >= (500 iterations)
    "tsukuba": (369_279, 369_217),
    "venus": (3_048_391, 3_047_927),
    "teddy": (1_345_305, 1_337_067),
}
# BP at least as low as the library; the iterations are enough to pass the best of 500
LIBRARY_BP = {
    ("tsukuba", "M"): (406_896, 200),
    ("tsukuba", "S"): (427_036, 100),
    ("venus", "M"): (3_099_752, 100),
    ("venus", "S"): (3_358_967, 50),
    ("teddy", "M"): (1_393_301, 100),
    ("teddy", "S"): (1_430_088, 50),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LIBRARY_TRWS))
def test_trws_reaches_the_library_on_mrf2008(name, data_root):
    from energy_stereo import mrf2008

    problem = mrf2008(name, data_root)
    result = solve(problem, "trws", max_iter=500)
    energy, bound = LIBRARY_TRWS[name]
    assert result.energy.total <= energy
    assert bound <= result.lower_bound <= result.energy.total
    bounds = [h.bound for h in result.history if h.bound is not None]
    assert [h.iteration for h in result.history[:500]] == list(range(1, 501))
    assert all(b >= a - 1e-9 * abs(a) for a, b in itertools.pairwise(bounds))


@pytest.mark.slow
@pytest.mark.parametrize("name, variant", list(LIBRARY_BP))
def test_bp_reaches_the_library_on_mrf2008(name, variant, data_root):
    from energy_stereo import mrf2008

    energy, iterations = LIBRARY_BP[name, variant]
    result = solve(mrf2008(name, data_root), "bp", variant=variant, max_iter=iterations)
    assert result.energy.total <= energy
