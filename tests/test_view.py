"""The browser view: written by splineopt.view, loaded in a real headless browser (Debian's chromium)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

import splineopt as so
from splineopt.demo.view import write_view

BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=820,640",
         "--enable-logging=stderr", "--v=0"]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("arm7")
    res = so.avoid(st.trajectory, st.robot, st.scene, margin=0.02, t_now=st.spec.t_now)
    path = tmp_path_factory.mktemp("view") / "view.html"
    write_view(path, st.robot, st.scene, {"original": st.trajectory, "modified": res.trajectory}, title="test")
    return path


def test_page_is_self_contained(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)  # nothing fetched from a network
    assert "fetch(" not in text and "XMLHttpRequest" not in text and "import(" not in text
    assert page.stat().st_size < 2_000_000


@pytest.mark.skipif(BROWSER is None, reason="no chromium found (CI installs it: .ci/run)")
def test_robot_drawn_in_headless_browser(page, tmp_path):
    import matplotlib.image as mpimg

    shot = tmp_path / "shot.png"
    run = subprocess.run([BROWSER, *FLAGS, f"--screenshot={shot}", page.as_uri()], capture_output=True,
                         text=True, timeout=120)
    assert shot.is_file(), run.stderr[-2000:]
    dom = subprocess.run([BROWSER, *FLAGS, "--dump-dom", page.as_uri()], capture_output=True, text=True,
                         timeout=120)
    for log in (run.stderr, dom.stderr):  # the page writes nothing to the console: any line is an error
        assert "CONSOLE" not in log, [line for line in log.splitlines() if "CONSOLE" in line]
    m = re.search(r"rendered (\d+) frames; robot bbox (-?\d+) (-?\d+) (-?\d+) (-?\d+); canvas at (\d+) (\d+)",
                  dom.stdout)
    assert m, re.findall(r'<pre id="status">[^<]*', dom.stdout)
    frames, x0, y0, x1, y1, cx, cy = map(int, m.groups())
    assert frames == 121
    assert 0 <= x0 < x1 <= 800 and 0 <= y0 < y1 <= 560 and x1 - x0 > 40 and y1 - y0 > 40
    img = mpimg.imread(shot)[..., :3]
    box = img[cy + y0:cy + y1, cx + x0:cx + x1]
    blue = (box[..., 2] - box[..., 0] > 0.25)  # the modified robot's colour (40, 110, 220), shaded
    assert blue.mean() > 0.15
    canvas = img[cy:cy + 560, cx:cx + 800]
    outside = np.ones(canvas.shape[:2], bool)
    outside[max(y0 - 5, 0):y1 + 5, max(x0 - 5, 0):x1 + 5] = False
    assert (canvas[..., 2] - canvas[..., 0] > 0.25)[outside].mean() < 0.01  # no robot outside its box
    red = (canvas[..., 0] - canvas[..., 2] > 0.25)  # the obstacle (200, 70, 60)
    assert red.sum() > 200
