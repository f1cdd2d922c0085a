"""The browser viewer (issue 29) in a real headless Chromium: the page connects, the canvas is drawn,
the policy drives the robot and the panel shows its joints."""

import re
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from browser import find_chromium, visit


@pytest.mark.slow
def test_viewer_serves_a_drawn_scene_with_a_policy(tmp_path):
    browser = find_chromium()
    if browser is None:
        pytest.skip("no Chromium and no apt-get as root to install it")
    server = subprocess.Popen([sys.executable, "-m", "genbot.cli", "view", "quadruped/11", "--policy", "zoo:expert/quadruped/0011",
                               "--port", "0", "--seconds", "150"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        url = None
        for line in server.stdout:
            match = re.search(r"genbot view: \S+ at (http://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url, "the viewer printed no URL"
        page = visit(browser, url, 20.0, tmp_path / "viewer.png")
    finally:
        server.terminate()
        server.wait(timeout=60)
    assert any("Connected" in line for line in page["console"]), page["console"]
    assert page["canvases"] >= 1
    assert "quadruped/11" in page["text"] and "front_left_knee_joint" in page["text"]
    steps = [int(s) for s in re.findall(r"step (\d+)", page["text"])]
    assert steps and steps[0] > 0  # the policy stepped the env
    image = np.asarray(Image.open(tmp_path / "viewer.png").convert("L"), dtype=float)
    scene = image[100:650, 200:900]  # the 3D view, left of the panel
    assert scene.std() > 1.0 and (scene < 245).mean() > 0.005  # drawn (floor grid, robot); a blank page is 255 throughout
