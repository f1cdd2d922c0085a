"""URMA with multi-head attention (paper Sec. 3.2, App. C.2), sized as the released model.

Per head h: a description encoder f_phi^h (18 -> 128, LayerNorm, ELU -> 128, tanh) whose output,
divided by a learnable temperature tau_h = exp(log tau_h) + 0.015, is a softmax over the 128
latent dimensions; a joint-state encoder f_psi^h (3 -> 8, ELU); the outer product of the two,
summed over joints, is the head's 128 x 8 embodiment-aware joint latent. The three heads' latents
and the encoded general observation (20 -> 128, LayerNorm) feed a core MLP (512 -> 256 -> 256)
whose output is the action latent z_action. A per-joint decoder maps [z_action, the heads'
joint-state encodings (detached, as released), an action-description encoding g_omega(d_j)
(18 -> 256 -> 256)] -> 256 -> 1, clipped to +-10. Default size: 2,107,365 parameters.

Batches may mix robots with different joint counts: joints are padded to the batch maximum and
a boolean mask marks real joints; padded joints contribute nothing (pooling is masked, their
actions are zero). Pooling is an einsum, never a B x J x M x F tensor. Descriptors may be shared
by the whole batch ([J, 18], one robot) or given per sample ([B, J, 18]); in the shared case
everything computed from d_j alone is computed once, and the decoder's first layer is split
into its three input blocks, so per sample and joint only the small latent product remains.
"""

from __future__ import annotations

import math
import torch
from torch import nn
from torch.nn import functional as F

from genbot import spec
from genbot.policy.config import URMAConfig

LN_EPS = 1e-6
TAU_MIN = 0.015


class _Head(nn.Module):
    def __init__(self, cfg: URMAConfig) -> None:
        super().__init__()
        self.desc_in = nn.Linear(cfg.description_dim, cfg.mask_dim)
        self.desc_norm = nn.LayerNorm(cfg.mask_dim, eps=LN_EPS)
        self.desc_out = nn.Linear(cfg.mask_dim, cfg.mask_dim)
        self.state = nn.Linear(cfg.joint_obs_dim, cfg.joint_latent_dim)
        self.log_tau = nn.Parameter(torch.tensor(math.log(1.0 - TAU_MIN)))

    def description_latent(self, d: torch.Tensor) -> torch.Tensor:
        """f_phi(d_j), the joint-description latent (what the analysis issue plots)."""
        x = torch.tanh(self.desc_out(F.elu(self.desc_norm(self.desc_in(d)))))
        return x.clamp(-1 + 1e-8, 1 - 1e-8)

    def attention(self, d: torch.Tensor) -> torch.Tensor:
        tau = torch.exp(self.log_tau) + TAU_MIN
        e = torch.exp(self.description_latent(d) / tau)  # |latent| < 1 and tau > 0.015: no overflow
        return e / (e.sum(-1, keepdim=True) + 1e-8)


class URMA(nn.Module):
    def __init__(self, cfg: URMAConfig = URMAConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        self.heads = nn.ModuleList(_Head(cfg) for _ in range(cfg.heads))
        self.general = nn.Sequential(nn.Linear(cfg.general_dim, cfg.general_latent_dim), nn.LayerNorm(cfg.general_latent_dim, eps=LN_EPS))
        pooled = cfg.heads * cfg.mask_dim * cfg.joint_latent_dim + cfg.general_latent_dim
        dims = (pooled, *cfg.core_dims)
        layers: list[nn.Module] = [nn.Linear(dims[0], dims[1]), nn.LayerNorm(dims[1], eps=LN_EPS), nn.ELU()]
        for i in range(1, len(dims) - 1):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i < len(dims) - 2:
                layers.append(nn.ELU())
        self.core = nn.Sequential(*layers)
        a = cfg.action_description_dim
        self.action_description = nn.Sequential(
            nn.Linear(cfg.description_dim, a), nn.LayerNorm(a, eps=LN_EPS), nn.ELU(), nn.Linear(a, a)
        )
        self.decoder_in = nn.Linear(cfg.core_dims[-1] + cfg.heads * cfg.joint_latent_dim + a, cfg.decoder_dim)
        self.decoder_norm = nn.LayerNorm(cfg.decoder_dim, eps=LN_EPS)
        self.decoder_out = nn.Linear(cfg.decoder_dim, 1)
        self.log_std = nn.Linear(a, 1) if cfg.with_log_std else None

    # ------------------------------------------------------------------ parts
    def description_latents(self, d: torch.Tensor) -> torch.Tensor:
        """f_phi^h(d_j) of every head, [..., J, heads * mask_dim]."""
        return torch.cat([h.description_latent(d) for h in self.heads], -1)

    def _pool(self, d: torch.Tensor, joint_obs: torch.Tensor, mask: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """(the heads' pooled joint latents [B, heads * M * L], joint-state latents [B, J, heads * L])."""
        shared = d.dim() == 2
        valid = None if mask is None else mask.to(joint_obs.dtype)
        pooled, states = [], []
        for head in self.heads:
            attention = head.attention(d)  # [J, M] or [B, J, M]
            state = F.elu(head.state(joint_obs))  # [B, J, L]
            states.append(state)
            weighted = state if valid is None else state * valid[..., None]
            equation = "jm,bjl->bml" if shared else "bjm,bjl->bml"
            pooled.append(torch.einsum(equation, attention, weighted).flatten(1))
        return torch.cat(pooled, -1), torch.cat(states, -1)

    def _decode(self, z: torch.Tensor, states: torch.Tensor, d: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        c, s = self.cfg.core_dims[-1], self.cfg.heads * self.cfg.joint_latent_dim
        w, b = self.decoder_in.weight, self.decoder_in.bias
        # decoder_in([z, states, g(d)]) as a sum of three products, each at its own rate.
        hidden = (
            (z @ w[:, :c].T)[:, None, :]
            + states.detach() @ w[:, c : c + s].T
            + self.action_description(d) @ w[:, c + s :].T
            + b
        )
        actions = self.decoder_out(F.elu(self.decoder_norm(hidden))).squeeze(-1).clamp(-spec.ACTION_CLIP, spec.ACTION_CLIP)
        return actions if mask is None else actions * mask.to(actions.dtype)

    def encode(
        self, d: torch.Tensor, joint_obs: torch.Tensor, general_obs: torch.Tensor, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(z_action [B, core], joint-state latents [B, J, heads * 8])."""
        pooled, states = self._pool(d, joint_obs, mask)
        return self.core(torch.cat([pooled, self.general(general_obs)], -1)), states

    def forward(
        self, d: torch.Tensor, joint_obs: torch.Tensor, general_obs: torch.Tensor, mask: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Actions [B, J] for descriptors d ([J, 18] shared or [B, J, 18]), o_j [B, J, 3], o_g [B, 20];
        given lists (one entry per robot), `forward_segments`."""
        if isinstance(d, (list, tuple)):
            return self.forward_segments(d, joint_obs, general_obs)
        z, states = self.encode(d, joint_obs, general_obs, mask)
        return self._decode(z, states, d, mask)

    def forward_segments(
        self, ds: list[torch.Tensor], joint_obs: list[torch.Tensor], general_obs: list[torch.Tensor]
    ) -> list[torch.Tensor]:
        """A batch that mixes robots as one segment per robot: actions [B_s, J_s] per segment.

        Every descriptor-only part (attention, action-description encoding) runs once per segment,
        as in a one-robot batch, and the core MLP runs once on all rows together; nothing is padded.
        The same numbers as `forward` on each segment alone.
        """
        parts = [self._pool(d, o, None) for d, o in zip(ds, joint_obs)]
        z = self.core(torch.cat([torch.cat([p for p, _ in parts]), self.general(torch.cat(general_obs))], -1))
        out, start = [], 0
        for (pooled, states), d in zip(parts, ds):
            out.append(self._decode(z[start : start + len(pooled)], states, d, None))
            start += len(pooled)
        return out

    def action_log_std(self, d: torch.Tensor) -> torch.Tensor:
        """Per-joint log-std from the description encoding (for RL fine-tuning; unused by BC)."""
        if self.log_std is None:
            raise RuntimeError("this URMA was built without the log-std head")
        return self.log_std(self.action_description(d)).squeeze(-1)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def pad_batch(items: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]):
    """[(d [J,18], o_j [B_i,J,3], o_g [B_i,20])] -> padded d [B,Jmax,18], o_j, o_g, mask [B,Jmax]."""
    jmax = max(d.shape[0] for d, _, _ in items)
    ds, os_, gs, masks = [], [], [], []
    for d, o, g in items:
        b, j = o.shape[0], d.shape[0]
        ds.append(F.pad(d, (0, 0, 0, jmax - j)).expand(b, jmax, d.shape[1]))
        os_.append(F.pad(o, (0, 0, 0, jmax - j)))
        gs.append(g)
        m = torch.zeros(b, jmax, dtype=torch.bool, device=o.device)
        m[:, :j] = True
        masks.append(m)
    return torch.cat(ds), torch.cat(os_), torch.cat(gs), torch.cat(masks)
