"""The gallery (issue 29): real offscreen renders, a sheet per class, an index that lists every robot."""

import re

import numpy as np
from PIL import Image

from genbot.analysis.gallery import gallery


def test_gallery_renders_lists_and_resumes(tmp_path):
    ids = ["quadruped/0008", "quadruped/0071", "hexapod/0008"]
    result = gallery(ids, tmp_path, jobs=1)
    assert result["robots"] == 3 and set(result["sheets"]) == {"quadruped", "hexapod"}
    page = (tmp_path / "index.html").read_text()
    assert re.findall(r"<figcaption><b>([^<]+)</b>", page) == ids
    for rid in ids:
        image = np.asarray(Image.open(tmp_path / "thumbs" / f"{rid.replace('/', '_')}.png"))
        assert image.shape[:2] == (240, 320) and image.std() > 10  # drawn, not blank
    with Image.open(tmp_path / "quadruped.png") as sheet:
        assert sheet.size == (2 * 320, 240)
    stamp = (tmp_path / "thumbs" / "quadruped_0008.png").stat().st_mtime_ns
    gallery(ids, tmp_path, jobs=1)  # resumes: nothing is rendered again
    assert (tmp_path / "thumbs" / "quadruped_0008.png").stat().st_mtime_ns == stamp
