"""docs/tutorial.md's figures are made by docs/make_figures.py; run it small, so it never goes stale."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_tutorial_figures_are_made_by_the_script(tmp_path):
    spec = importlib.util.spec_from_file_location("make_figures", DOCS / "make_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    paths = module.main(["--small", "--out", str(tmp_path)])
    made = {p.name for p in paths}
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
    shown = set(re.findall(r"\]\(figures/([^)]+\.png)\)", (DOCS / "tutorial.md").read_text()))
    assert shown and shown <= made, shown - made
    assert shown <= {p.name for p in (DOCS / "figures").glob("*.png")}  # and the committed ones exist
