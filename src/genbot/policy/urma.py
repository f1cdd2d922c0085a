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

    def _encode_segments(
        self, ds: list[torch.Tensor], joint_obs: list[torch.Tensor], general_obs: torch.Tensor, masks: list[torch.Tensor | None]
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """(z_action of all segments' rows [sum B, core], per segment the joint-state latents [B, J, heads * L]).

        The pooled latent [B, heads * M * L] is linear in the joint-state latents, so for one robot's
        segment (shared d) the core's first layer can be folded into the attention: per head,
        K[j, l, :] = sum_m attention[j, m] W[:, m, l], computed once per segment (one matrix product
        for all segments), and then each sample costs a [heads * J * L] x core product instead of
        [heads * M * L] x core (paper size, 12 joints: 288 against 3,072). A segment is folded only
        where that costs less (batch > J / (1 - J / M)); both orders give the same numbers to float
        rounding. The first layer's weight is split once (not sliced per use, whose backward would
        zero-fill a full-size gradient per slice).
        """
        heads, m, latent = len(self.heads), self.cfg.mask_dim, self.cfg.joint_latent_dim
        first = self.core[0]
        w, w_general = first.weight.split([heads * m * latent, self.cfg.general_latent_dim], 1)
        attentions = [[head.attention(d) for head in self.heads] for d in ds]  # per head [(B,) J, M]
        fold = [d.dim() == 2 and o.shape[1] < m and o.shape[0] * (1 - o.shape[1] / m) > o.shape[1] for d, o in zip(ds, joint_obs)]
        folded: list[torch.Tensor] = []
        if any(fold):  # [heads, sum J, M] @ [heads, M, L * out], split back per segment
            w_by_head = w.view(-1, heads, m, latent).permute(1, 2, 3, 0).reshape(heads, m, -1)
            k = torch.cat([torch.stack(a) for a, f in zip(attentions, fold) if f], 1) @ w_by_head
            folded = list(k.split([o.shape[1] for o, f in zip(joint_obs, fold) if f], 1))
        projected, states = [], []
        for attention, o, mask, f in zip(attentions, joint_obs, masks, fold):
            state = [F.elu(head.state(o)) for head in self.heads]  # [B, J, L] each
            weighted = state if mask is None else [s * mask.to(o.dtype)[..., None] for s in state]
            if f:
                projected.append(torch.stack(weighted, 1).flatten(1) @ folded.pop(0).reshape(-1, w.shape[0]))
            else:
                equation = "jm,bjl->bml" if attention[0].dim() == 2 else "bjm,bjl->bml"
                pooled = torch.cat([torch.einsum(equation, a, s).flatten(1) for a, s in zip(attention, weighted)], -1)
                projected.append(pooled @ w.T)
            states.append(torch.cat(state, -1))
        x = torch.cat(projected) + F.linear(self.general(general_obs), w_general, first.bias)
        for layer in list(self.core)[1:]:
            x = layer(x)
        return x, states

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
        z, [states] = self._encode_segments([d], [joint_obs], general_obs, [mask])
        return z, states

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
        z, states = self._encode_segments(list(ds), list(joint_obs), torch.cat(general_obs), [None] * len(ds))
        out, start = [], 0
        for segment, d in zip(states, ds):
            out.append(self._decode(z[start : start + len(segment)], segment, d, None))
            start += len(segment)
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
