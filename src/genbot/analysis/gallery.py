"""A gallery of GenBot-1K: one thumbnail per robot at its nominal pose, a contact sheet per class and
an `index.html` grid with each robot's id, knees, knee limit, geometry, size and mass.

Thumbnails come from MuJoCo's offscreen renderer (headless: `MUJOCO_GL=egl` or `osmesa`), one
worker process per core (each keeps its GL context). Each thumbnail and its facts are written
atomically as they finish, so a stopped gallery resumes where it stopped; the sheets and the page
are rebuilt from the finished thumbnails at the end.
"""

from __future__ import annotations

import html
import io
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable

from genbot.generate.variants import RobotId, parse_id
from genbot.host import die_with_parent
from genbot.io import atomic_write_bytes, atomic_write_json, atomic_write_text, read_json

THUMB = (240, 320)  # height, width
COLUMNS = 12


def _facts(robot_id: str, robot) -> dict[str, Any]:
    v, m = parse_id(robot_id), robot.measurements
    return {"id": v.id, "class": v.robot_class, "knees": v.knees, "knee_limit": v.joint_limit.name, "geometry": v.geometry.name,
            "joints": robot.description.num_joints, "size_m": [round(float(x), 3) for x in m.dimensions],
            "mass_kg": round(float(m.mass), 2)}


def render(robot_id: str, out: Path) -> dict[str, Any]:
    """Render one robot's thumbnail (PNG) and facts (JSON) into `out`, unless they exist."""
    import imageio.v2 as imageio
    import mujoco

    from genbot.generate.description import set_nominal
    from genbot.generate.importer import import_robot

    stem = out / RobotId.parse(robot_id).slug
    png, facts_file = stem.with_suffix(".png"), stem.with_suffix(".json")
    if png.is_file() and facts_file.is_file():
        return read_json(facts_file)
    robot = import_robot(robot_id)
    model = robot.model
    model.vis.headlight.ambient[:] = 0.45
    model.vis.headlight.diffuse[:] = 0.55
    data = mujoco.MjData(model)
    set_nominal(model, data, robot.description, robot.measurements.spawn_height)
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.distance = 2.2 * float(max(robot.measurements.dimensions))
    camera.elevation, camera.azimuth = -18.0, 135.0
    camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.5 * robot.measurements.spawn_height]
    renderer = mujoco.Renderer(model, *THUMB)  # one per model (a renderer is bound to its model)
    try:
        renderer.update_scene(data, camera)
        image = renderer.render()
    finally:
        renderer.close()
    buffer = io.BytesIO()
    imageio.imwrite(buffer, image, format="png")
    facts = _facts(robot_id, robot)
    atomic_write_bytes(png, buffer.getvalue())
    atomic_write_json(facts_file, facts)
    return facts


def _render_into(args: tuple[str, str]) -> dict[str, Any]:
    return render(args[0], Path(args[1]))


def contact_sheet(rows: list[dict[str, Any]], out: Path, path: Path) -> Path:
    """One PNG tiling the class's thumbnails, each labelled with its id."""
    from PIL import Image, ImageDraw

    h, w = THUMB
    n = len(rows)
    cols = min(COLUMNS, n)
    sheet = Image.new("RGB", (cols * w, -(-n // cols) * h), "white")
    draw = ImageDraw.Draw(sheet)
    for i, row in enumerate(rows):
        x, y = (i % cols) * w, (i // cols) * h
        with Image.open(out / f"{RobotId.parse(row['id']).slug}.png") as thumb:
            sheet.paste(thumb.convert("RGB"), (x, y))
        draw.text((x + 6, y + 4), row["id"], fill="white")
    buffer = io.BytesIO()
    sheet.save(buffer, format="PNG", optimize=True)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def index_html(rows: list[dict[str, Any]], sheets: dict[str, str]) -> str:
    cells = []
    for r in rows:
        size = " x ".join(f"{v:.2f}" for v in r["size_m"])
        cells.append(
            f'<figure><img src="thumbs/{html.escape(RobotId.parse(r["id"]).slug)}.png" loading="lazy" alt="{html.escape(r["id"])}">'
            f'<figcaption><b>{html.escape(r["id"])}</b><br>{r["knees"]} knee(s), limit {html.escape(r["knee_limit"])}<br>'
            f'{html.escape(r["geometry"])}, {r["joints"]} joints<br>{size} m, {r["mass_kg"]:.1f} kg</figcaption></figure>')
    links = " ".join(f'<a href="{html.escape(p)}">{html.escape(c)} sheet</a>' for c, p in sheets.items())
    return ("<!doctype html><html><head><meta charset='utf-8'><title>GenBot-1K gallery</title><style>"
            "body{font-family:sans-serif;margin:1em}main{display:grid;grid-template-columns:repeat(auto-fill,minmax(240px,1fr));gap:8px}"
            "figure{margin:0;border:1px solid #ddd}img{width:100%}figcaption{font-size:12px;padding:4px}</style></head><body>"
            f"<h1>GenBot-1K: {len(rows)} robots</h1><p>{links}</p><main>\n" + "\n".join(cells) + "\n</main></body></html>\n")


def gallery(robot_ids: list[str], out: Path, jobs: int | None = None, on_done: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Render `robot_ids` into `out/thumbs/`, then `out/<class>.png` sheets and `out/index.html`."""
    out = Path(out)
    thumbs = out / "thumbs"
    thumbs.mkdir(parents=True, exist_ok=True)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(robot_ids)))
    work = [(rid, str(thumbs)) for rid in robot_ids]
    rows: list[dict[str, Any]] = []
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp_context=spawn, initializer=die_with_parent) if jobs > 1 else nullcontext() as pool:
        for row in pool.map(_render_into, work, chunksize=4) if pool else map(_render_into, work):
            rows.append(row)
            if on_done:
                on_done(row)
    sheets = {}
    for robot_class in sorted({r["class"] for r in rows}):
        members = [r for r in rows if r["class"] == robot_class]
        sheets[robot_class] = contact_sheet(members, thumbs, out / f"{robot_class}.png").name
    atomic_write_text(out / "index.html", index_html(rows, sheets))
    return {"robots": len(rows), "sheets": sheets, "index": str(out / "index.html")}
