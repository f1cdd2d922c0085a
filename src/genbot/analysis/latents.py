"""t-SNE, PCA and UMAP of URMA's latents (paper Sec. 4.3, Fig. 6, App. F).

Action latents z_action: one point per robot, from the robot's descriptors at a neutral state
(nominal pose, zero velocities and actions, zero command, gravity straight down), so the point
depends on the embodiment alone. Joint-description latents f_phi(d_j): one point per joint (all
heads concatenated). Points are coloured by class and by knee count; the raw embeddings are
saved beside the figures.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch

from genbot import spec
from genbot.generate.robot import RobotModel
from genbot.io import atomic_write_bytes
from genbot.policy.urma import URMA

METHODS = ("tsne", "pca", "umap")
CLASS_COLORS = {"humanoid": "tab:red", "quadruped": "tab:blue", "hexapod": "tab:green"}


def latents(model: URMA, robots: list[RobotModel]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z_action [R, 256], joint latents [sum J, 384], owner robot index per joint)."""
    zs, joints, owner = [], [], []
    model.eval()
    with torch.no_grad():
        for i, robot in enumerate(robots):
            d = torch.from_numpy(robot.joint_descriptors)
            j = d.shape[0]
            still = spec.general_varying(torch.zeros(1, 3), torch.zeros(1, 3), torch.tensor([[0.0, 0.0, -1.0]]))  # at rest, upright
            general = spec.general_obs(still, torch.from_numpy(robot.general_constants))
            z, _ = model.encode(d, torch.zeros(1, j, 3), general)
            zs.append(z[0].numpy())
            joints.append(model.description_latents(d).numpy())
            owner += [i] * j
    return np.stack(zs), np.concatenate(joints), np.asarray(owner)


def embed(x: np.ndarray, method: str, seed: int = 0) -> np.ndarray:
    if method == "pca":
        from sklearn.decomposition import PCA

        return PCA(n_components=2, random_state=seed).fit_transform(x)
    if method == "tsne":
        from sklearn.manifold import TSNE

        return TSNE(n_components=2, perplexity=min(30.0, max(2.0, (len(x) - 1) / 3)), random_state=seed, init="pca").fit_transform(x)
    if method == "umap":
        import umap

        return umap.UMAP(n_components=2, n_neighbors=min(15, max(2, len(x) - 1)), random_state=seed, n_jobs=1,
                         compatibility_layout=True).fit_transform(x)
    raise ValueError(method)


def plot(points: np.ndarray, classes: list[str], knees: list[int], title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for c, color in CLASS_COLORS.items():
        sel = np.array([k == c for k in classes])
        if sel.any():
            axes[0].scatter(points[sel, 0], points[sel, 1], s=12, color=color, label=c, alpha=0.7)
    axes[0].legend()
    axes[0].set_title(f"{title}: by class")
    sc = axes[1].scatter(points[:, 0], points[:, 1], s=12, c=knees, cmap="viridis", alpha=0.7)
    fig.colorbar(sc, ax=axes[1], label="knees per leg")
    axes[1].set_title(f"{title}: by knee count")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def analyse(model: URMA, robots: list[RobotModel], ids: list[str], classes: list[str], knees: list[int], out: Path,
            methods: tuple[str, ...] = METHODS) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    z, joint, owner = latents(model, robots)
    written, arrays = [], {"z_action": z, "joint_latents": joint, "joint_owner": owner, "robot_ids": np.array(ids)}
    for method in methods:
        for name, x, cls, kn in (
            ("action_latents", z, classes, knees),
            ("joint_latents", joint, [classes[i] for i in owner], [knees[i] for i in owner]),
        ):
            points = embed(x, method)
            arrays[f"{name}_{method}"] = points
            path = out / f"{name}_{method}.png"
            plot(points, cls, kn, f"{method.upper()} of {name.replace('_', ' ')}", path)
            written.append(path)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(out / "embeddings.npz", buffer.getvalue())
    return written
