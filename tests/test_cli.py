"""Tests of the ``splineopt`` command line and the paper demo it runs."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from splineopt import cli

EXPECTED_PNGS = [
    "engines_position.png", "engines_velocity.png", "engines_acceleration.png",
    "fig1_small_position.png", "fig2_small_velocity.png", "fig3_small_acceleration.png",
    "fig4_large_position.png", "fig5_large_velocity.png", "fig6_large_acceleration.png",
]
TABLES = ["engines", "small", "large"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _one_point_effect() -> float:
    """max over k = 1, 3 of N_2(t_k) / N_2(t_2) for the knots 0, 2, 5, 8, 10, evaluated with scipy."""
    from scipy.interpolate import BSpline

    tk = np.array([0, 0, 0, 0, 2, 5, 8, 10, 10, 10, 10], dtype=float)
    basis = BSpline.basis_element(tk[3:8], extrapolate=False)  # d_2's basis function, support [0, 10]
    return float(max(basis(2.0), basis(8.0)) / basis(5.0))


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    status = cli.main(["demo", "paper", "--out", str(out), "--quiet"])
    assert status == 0
    return out


def test_demo_paper_writes_figures_and_tables(paper_out, capsys):
    for name in EXPECTED_PNGS:
        data = (paper_out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000  # a real, non-empty image
    for name in TABLES:
        md = (paper_out / f"table_{name}.md").read_text(encoding="utf-8")
        assert md.count("\n|") >= 3
        with (paper_out / f"table_{name}.csv").open(encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        assert rows
    assert len(list(paper_out.glob("*.csv"))) == 3


def test_demo_paper_tables_agree_with_the_paper_setup(paper_out):
    with (paper_out / "table_engines.csv").open(encoding="utf-8") as fh:
        engines = {r["method"]: r for r in csv.DictReader(fh)}
    assert set(engines) == {"bspline", "cubic", "trig3", "trig4"}
    # the B-spline equals the clamped cubic spline (math.md §3)
    for col in ("max |v| [deg/s]", "∫j² [deg²/s⁵]"):
        assert float(engines["bspline"][col]) == pytest.approx(float(engines["cubic"][col]), rel=1e-10)
    # a full trig spline overshoots more than the cubic one (paper 2.2)
    assert float(engines["trig3"]["overshoot [deg]"]) > float(engines["cubic"]["overshoot [deg]"])
    for name, new_q2 in (("small", 90.0), ("large", 130.0)):
        with (paper_out / f"table_{name}.csv").open(encoding="utf-8") as fh:
            rows = {r["method"]: r for r in csv.DictReader(fh)}
        assert len(rows) == 10
        # the local patches keep every other knot exactly and change (t_1, t_3) = (2, 8) s only
        for label in ("cubic + trig3", "cubic + trig4", "quintic patch"):
            assert float(rows[label]["dev [deg]"]) == 0.0
            assert rows[label]["changed span [s]"] == "2.0 8.0"
            assert rows[label]["segments touched"] == "2"
        # one-point (eq. 11) moves d_2 by m / N_2(t_2), so q_1 and q_3 move by N_2(t_1,3) / N_2(t_2) * m
        m = new_q2 - 80.0
        one = rows["B-spline one-point (eq. 11)"]
        assert float(one["dev [deg]"]) == pytest.approx(_one_point_effect() * m, rel=1e-9)
        assert one["control points moved"] == "1"
        assert rows["B-spline three-point (eq. 16)"]["control points moved"] == "3"
        assert "not applicable" in rows["B-spline five-point (Theorem 1)"]["note"]
        assert rows["B-spline five-point (Theorem 1)"]["dev [deg]"] == ""


def test_demo_paper_prints_the_tables(tmp_path, capsys):
    assert cli.main(["demo", "paper", "--out", str(tmp_path), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "Small change q_2 := 90 deg" in printed and "Large change q_2 := 130 deg" in printed
    assert "B-spline optimal minmax" in printed


def test_parser_accepts_both_demo_forms():
    parser = cli.build_parser()
    a = parser.parse_args(["demo", "--robot", "arm7", "--method", "optimal", "--margin", "0.05",
                           "--out", "d"])
    assert (a.target, a.robot, a.method, a.margin, a.out) == (None, "arm7", "optimal", 0.05, "d")
    b = parser.parse_args(["demo", "paper", "--out", "p"])
    assert (b.target, b.out, b.robot) == ("paper", "p", None)
    assert parser.parse_args(["demo"]).out is None  # each demo picks its own default folder


def test_paper_rejects_avoidance_options(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["demo", "paper", "--robot", "arm7"])
    assert exc.value.code == 2
    assert "--robot" in capsys.readouterr().err


def test_unknown_target_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "nonsense"])
    assert "invalid choice" in capsys.readouterr().err


def test_avoid_demo_missing_gives_a_clear_message(capsys, tmp_path, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "splineopt.demo.avoid" else real(name, *a))
    assert cli.main(["demo", "--out", str(tmp_path)]) == 2
    assert "splineopt.demo.avoid" in capsys.readouterr().err


def test_avoid_demo_gets_only_the_given_options(monkeypatch, capsys):
    calls = []

    class Result:
        ok = False
        out = "somewhere"
        files = ["a.png", "b.json"]

    fake = types.ModuleType("splineopt.demo.avoid")
    fake.run = lambda **kw: calls.append(kw) or Result()
    monkeypatch.setitem(sys.modules, "splineopt.demo.avoid", fake)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object())
    assert cli.main(["demo", "--robot", "planar4", "--margin", "0.03"]) == 1  # not ok -> status 1
    assert calls == [{"robot": "planar4", "margin": 0.03}]
    assert "a.png" in capsys.readouterr().out
    Result.ok = True
    assert cli.main(["demo", "--method", "one-point", "--out", "d"]) == 0
    assert calls[-1] == {"method": "one-point", "out": Path("d")}


def test_python_dash_m_runs_the_same_cli():
    res = subprocess.run([sys.executable, "-m", "splineopt", "demo", "--help"], capture_output=True,
                         text=True, timeout=60, check=False)
    assert res.returncode == 0
    assert "paper" in res.stdout and "--margin" in res.stdout


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 2
    assert "demo" in capsys.readouterr().out
