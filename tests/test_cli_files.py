"""`splineopt avoid` / `splineopt check` on user files: a URDF, a scene file and a trajectory file."""

from __future__ import annotations

import json

import numpy as np
import pytest

import splineopt as so
from splineopt import cli, models
from splineopt.cli_files import EXIT_CODES


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("arm7")
    d = tmp_path_factory.mktemp("user")
    so.io.save(d / "trajectory.json", st.trajectory)
    c = st.centre.tolist()
    (d / "scene.yaml").write_text(
        "obstacles:\n"
        f"  - {{name: ball, type: sphere, radius: {st.spec.radius}, pose: {{xyz: {c}}}}}\n"
        "  - {name: far, type: box, size: [0.1, 0.1, 0.1], pose: {xyz: [3.0, 3.0, 0.0]}}\n")
    return d, st


def test_avoid_writes_outputs_and_exit_code(files, capsys):
    d, st = files
    out = d / "out"
    code = cli.main(["avoid", "--robot", str(models.path("arm7.urdf")), "--srdf", str(models.path("arm7.srdf")),
                     "--trajectory", str(d / "trajectory.json"), "--scene", str(d / "scene.yaml"),
                     "--t-now", str(st.spec.t_now), "--margin", "0.02", "--out", str(out), "-q"])
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"trajectory.json", "report.md", "report.json", "clearance.png", "view.html"}
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "MODIFIED" and rep["certified"] is True and rep["exit_code"] == 0
    new = so.io.load(out / "trajectory.json")
    # independent: dense clearance of the written trajectory against the scene built in Python
    scene = so.Scene([so.Obstacle.sphere(st.spec.radius, pose=_at(st.centre))])
    ts = np.linspace(st.spec.t_now, float(new.times[-1]), 300)
    assert min(so.clearance(st.robot, scene, q) for q in new(ts)) >= 0.02 - 1e-6
    assert "MODIFIED" in capsys.readouterr().out
    # the result checks certified; the input does not
    assert cli.main(["check", "--robot", "arm7", "--trajectory", str(out / "trajectory.json"), "--scene",
                     str(d / "scene.yaml"), "--t-now", str(st.spec.t_now)]) == 0
    assert "certified clear: yes" in capsys.readouterr().out
    assert cli.main(["check", "--robot", "arm7", "--trajectory", str(d / "trajectory.json"), "--scene",
                     str(d / "scene.yaml"), "--t-now", str(st.spec.t_now)]) == 1
    assert "conflict: " in capsys.readouterr().out


def _at(xyz):
    H = np.eye(4)
    H[:3, 3] = xyz
    return H


def test_csv_trajectory_and_start_in_collision(files, tmp_path, capsys):
    d, st = files
    jt = so.io.to_joint_trajectory(st.trajectory, dt=0.05)
    so.io.save(tmp_path / "traj.csv", jt)
    q0 = st.trajectory(np.array([0.0]))[0]
    link = st.robot.fk(q0)
    x = np.asarray(link[st.robot.collision_links[-1]])[:3, 3]
    (tmp_path / "s.yaml").write_text(f"obstacles:\n  - {{name: hit, type: sphere, radius: 0.1, pose: {{xyz: "
                                     f"{x.tolist()}}}}}\n")
    code = cli.main(["avoid", "--robot", "arm7", "--trajectory", str(tmp_path / "traj.csv"), "--scene",
                     str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "-q"])
    assert code == EXIT_CODES[so.Status.START_IN_COLLISION] == 4
    assert json.loads((tmp_path / "o" / "report.json").read_text())["status"] == "START_IN_COLLISION"


@pytest.mark.parametrize("patch, match", [
    ({"--trajectory": "missing.json"}, "--trajectory: no such file"),
    ({"--scene": "missing.yaml"}, "--scene: no such file"),
    ({"--robot": "nothing.urdf"}, "--robot: no such URDF"),
    ({"--robot": "kuka"}, "--robot: expected one of"),
    ({"--scene": "bad.yaml"}, "obstacle 'b'.*radius"),
    ({"--trajectory": "bad.json"}, "not a valid JSON"),
])
def test_bad_input_is_one_line(files, tmp_path, capsys, patch, match):
    import re

    d, _ = files
    (tmp_path / "bad.yaml").write_text("obstacles:\n  - {name: b, type: sphere, radius: [1]}\n")
    (tmp_path / "bad.json").write_text("{not json")
    args = {"--robot": "arm7", "--trajectory": str(d / "trajectory.json"), "--scene": str(d / "scene.yaml")}
    args.update({k: (str(tmp_path / v) if not v.startswith("kuka") else v) for k, v in patch.items()})
    argv = ["check"] + [x for kv in args.items() for x in kv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.search(match, err), err


def test_help_shows_an_example(capsys):
    with pytest.raises(SystemExit):
        cli.main(["avoid", "--help"])
    text = capsys.readouterr().out
    assert "example:" in text and "splineopt avoid --robot" in text and "exit codes" in text


def test_readme_walkthrough_files(tmp_path, capsys):
    """The example files of the README's walk-through: the input conflicts, `avoid` fixes it (exit 0)."""
    root = models.path("arm7.urdf").parent.parent / "examples" / "user_files"
    if not root.is_dir():  # an installed (non-editable) copy has no examples folder
        pytest.skip("examples/user_files is not next to the package")
    common = ["--scene", str(root / "scene.yaml"), "--t-now", "2.0", "-q"]
    assert cli.main(["check", "--robot", "arm7", "--trajectory", str(root / "trajectory.json"), *common]) == 1
    assert cli.main(["avoid", "--robot", "arm7", "--trajectory", str(root / "trajectory.json"), "--out",
                     str(tmp_path), *common]) == 0
    assert "MODIFIED, certified yes" in capsys.readouterr().out
    assert so.io.load_scene(root / "scene.yaml").obstacles[2].kind == "points"
