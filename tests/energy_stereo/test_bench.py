"""The shipped graph-cut benchmark runs and writes a record a script can check (slow)."""

from __future__ import annotations

import json

import pytest

from energy_stereo.bench import main

pytestmark = pytest.mark.slow


def test_bench_graphcut_tsukuba(data_root, tmp_path, capsys):
    out = tmp_path / "gc.json"
    assert main(["graphcut", "--energies", "tsukuba", "--methods", "expansion", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "tsukuba" in table and "energy-stereo" in table
    record = json.loads(out.read_text())
    ours = [
        r for r in record["rows"] if r["implementation"] == "energy-stereo" and r["energy_name"] == "tsukuba"
    ]
    assert ours and ours[0]["energy"] <= 370_803 and ours[0]["seconds"] > 0
    assert {"build_seconds", "maxflow_seconds"} <= set(ours[0]["extra"])
