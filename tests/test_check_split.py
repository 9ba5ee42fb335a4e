"""Smoke test of ``benchmarks/check_split.py``: it keeps the suite events' checks, replays them with the driver
kernel timed, compares short spans swept apart and together, and leaves the library as it found it."""

from __future__ import annotations

import json

import pytest
from _oracles import load_benchmark

pytest.importorskip("numba")


def test_check_split_replays_the_events_checks_and_restores_the_library(tmp_path):
    cs = load_benchmark("check_split")
    from splineopt.geometry import certify, compiled_sweep
    from splineopt.planner import core, detection

    kernel = compiled_sweep._driver().drive_kernel
    calls = cs.capture(2)
    assert {c["kind"] for c in calls} == {"first", "re"}  # both scenes' events modify the trajectory
    assert core.check is certify.check and detection.check is certify.check
    split = cs.replay(calls, 1)
    for r in split.values():
        assert r["calls"] >= 1 and 0.0 < r["kernel_us"] < r["total_us"]
        assert r["python_us"] == pytest.approx(r["total_us"] - r["kernel_us"])
    assert compiled_sweep._driver().drive_kernel is kernel
    jobs = cs.windows(calls[:2])
    assert len(jobs) == 2 * len(cs.WINDOWS) * len(cs.WINDOW_AT)
    for j in jobs:
        u, v = j["kw"]["t_span"]
        assert 0.0 < v - u <= max(cs.WINDOWS) + 1e-9 < certify.SPLIT_MIN_SPAN and j["kw"]["self_collision"]
        assert "swept" not in j["kw"]
    short = cs.compare_short(jobs, 1)
    assert short["same_verdicts"] and short["windows"] == len(jobs)
    assert set(short["by_length"]) == {f"{x:g}" for x in cs.WINDOWS}
    assert certify.SPLIT_SWEEPS is True
    out = cs.main(["--scenes", "1", "--reps", "2", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "check_split.json").read_text())
    assert saved["replay"].keys() == out["replay"].keys() and saved["short_spans"]["same_verdicts"]
