"""energy-stereo: stereo matching as energy minimisation.

The library is built around one immutable :class:`Problem` (data costs, smoothness, graph) and
one evaluator, :func:`evaluate`. Solvers live in the sibling package ``solvers`` behind one
front door, ``solvers.solve(problem, method, ...)``.
"""

from __future__ import annotations

from .benchmarks import mrf2008, mrf2008_reference, mrf2008_scene
from .costs import (
    aggregate_box,
    birchfield_tomasi,
    contrast_weights,
    cost_volume,
    gradient_weights,
    pixel_cost,
)
from .data import Scene, compute_masks, find_data_root, list_middlebury, load_middlebury
from .energy import EnergyTerms, Problem, Smoothness, check_labels, evaluate
from .errors import EnergyStereoError, InputError, OptionError
from .evaluation import Scores, bad_pixel_rate, score_disparity
from .io import read_disparity, read_image, write_disparity, write_image
from .stereo import make_smoothness, stereo_problem

__version__ = "0.1.0"

__all__ = [
    "EnergyStereoError",
    "EnergyTerms",
    "InputError",
    "OptionError",
    "Problem",
    "Scene",
    "Scores",
    "Smoothness",
    "__version__",
    "aggregate_box",
    "bad_pixel_rate",
    "birchfield_tomasi",
    "check_labels",
    "compute_masks",
    "contrast_weights",
    "cost_volume",
    "evaluate",
    "find_data_root",
    "gradient_weights",
    "list_middlebury",
    "load_middlebury",
    "make_smoothness",
    "mrf2008",
    "mrf2008_reference",
    "mrf2008_scene",
    "pixel_cost",
    "read_disparity",
    "read_image",
    "score_disparity",
    "stereo_problem",
    "write_disparity",
    "write_image",
]
