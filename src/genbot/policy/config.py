"""URMA's sizes as data (torch-free, so configs and the CLI read them without loading a model)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from genbot import spec

BEST_CHECKPOINT = "best.pt"
"""A distillation folder's student: the lowest validation loss (offline) or the highest validation return (online)."""
LATEST_CHECKPOINT = "latest.pt"
"""A distillation folder's last epoch or round, what a resumed run continues from."""


@dataclass(frozen=True)
class URMAConfig:
    description_dim: int = spec.DESCRIPTOR_DIM
    joint_obs_dim: int = spec.JOINT_OBS_DIM
    general_dim: int = spec.GENERAL_DIM
    heads: int = 3
    mask_dim: int = 128  # L_d, the softmax dimension
    joint_latent_dim: int = 8
    general_latent_dim: int = 128
    core_dims: tuple[int, ...] = (512, 256, 256)
    action_description_dim: int = 256
    decoder_dim: int = 256
    with_log_std: bool = True  # the released model's per-joint log-std head (256 -> 1)

    def to_dict(self) -> dict:
        return asdict(self)


URMA_PRESETS: dict[str, URMAConfig] = {
    "paper": URMAConfig(),
    "cpu": URMAConfig(mask_dim=64, general_latent_dim=64, core_dims=(256, 128, 128), action_description_dim=128, decoder_dim=128),
    "tiny": URMAConfig(mask_dim=32, joint_latent_dim=4, general_latent_dim=32, core_dims=(128, 64, 64),
                       action_description_dim=64, decoder_dim=64),
}
"""Student sizes: `paper` (2.1M parameters, the released model), `cpu` (the CPU study's students:
half the widths, a quarter of the pooled latent), `tiny` (smoke runs in minutes)."""
