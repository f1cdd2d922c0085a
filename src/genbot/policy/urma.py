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
A batch is computed as groups (`_Group`): robots of one joint count stacked, so that a mixed
batch of many robots costs a few passes, not one per robot. The ELUs run in place, so their
backward reads their output instead of recomputing an exponential.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
        x = torch.tanh(self.desc_out(F.elu(self.desc_norm(self.desc_in(d)), inplace=True)))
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
        layers: list[nn.Module] = [nn.Linear(dims[0], dims[1]), nn.LayerNorm(dims[1], eps=LN_EPS), nn.ELU(inplace=True)]
        for i in range(1, len(dims) - 1):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i < len(dims) - 2:
                layers.append(nn.ELU(inplace=True))
        self.core = nn.Sequential(*layers)
        a = cfg.action_description_dim
        self.action_description = nn.Sequential(
            nn.Linear(cfg.description_dim, a), nn.LayerNorm(a, eps=LN_EPS), nn.ELU(inplace=True), nn.Linear(a, a)
        )
        self.decoder_in = nn.Linear(cfg.core_dims[-1] + cfg.heads * cfg.joint_latent_dim + a, cfg.decoder_dim)
        self.decoder_norm = nn.LayerNorm(cfg.decoder_dim, eps=LN_EPS)
        self.decoder_out = nn.Linear(cfg.decoder_dim, 1)
        self.log_std = nn.Linear(a, 1) if cfg.with_log_std else None

    # ------------------------------------------------------------------ parts
    def description_latents(self, d: torch.Tensor) -> torch.Tensor:
        """f_phi^h(d_j) of every head, [..., J, heads * mask_dim]."""
        return torch.cat([h.description_latent(d) for h in self.heads], -1)

    def _encode_groups(
        self, groups: list["_Group"], general_obs: torch.Tensor
    ) -> tuple[torch.Tensor, list[torch.Tensor], torch.Tensor]:
        """(z_action [N, core] of the batch's N rows in batch order, per group the joint-state
        latents [R, B, J, heads * L], the descriptors of all groups' robots and joints [sum R * J, 18]).

        The pooled latent [B, heads * M * L] is linear in the joint-state latents, so for a robot's
        rows (shared d) the core's first layer can be folded into the attention: per head,
        K[j, l, :] = sum_m attention[j, m] W[:, m, l], computed once per robot, and then each sample
        costs a [heads * J * L] x core product instead of [heads * M * L] x core (paper size, 12
        joints: 288 against 3,072). A group is folded only where that costs less (rows per robot
        > J / (1 - J / M)); both orders give the same numbers to float rounding. Everything that
        depends on d alone (the attention, the fold) runs once for all groups' robots, as one
        product per layer. The first layer's weight is transposed once, as a whole: each head's
        block is then a plain [M, L * core] matrix and the gradient returns in one transpose
        (splitting it first and permuting a block made the backward gather it element by element:
        13 ms of a 108 ms paper-size step, benchmarks/distill.py --profile).
        """
        heads, m, latent = len(self.heads), self.cfg.mask_dim, self.cfg.joint_latent_dim
        first = self.core[0]
        wt, wt_general = first.weight.t().contiguous().split([heads * m * latent, self.cfg.general_latent_dim])
        d = torch.cat([g.d.flatten(0, 1) for g in groups])
        attention = torch.stack([head.attention(d) for head in self.heads])  # [heads, sum R * J, M]
        per_group = attention.split([g.descriptor_rows for g in groups], 1)
        folds = [j < m and b * (1 - j / m) > j for b, j in (g.joint_obs.shape[1:3] for g in groups)]
        if any(folds):  # [heads, rows, M] @ [heads, M, L * out]: K of every folded robot, one product
            folded = attention if all(folds) else torch.cat([a for a, f in zip(per_group, folds) if f], 1)
            ks = iter((folded @ wt.view(heads, m, -1)).split([a.shape[1] for a, f in zip(per_group, folds) if f], 1))
        projected, states, rows = [], [], []
        for g, a, fold in zip(groups, per_group, folds):
            state = [F.elu(head.state(g.joint_obs), inplace=True) for head in self.heads]  # [R, B, J, L] each
            if g.mask is not None:
                state = [s * g.mask.to(s.dtype)[..., None] for s in state]
            r, b, j = g.joint_obs.shape[:3]
            if fold:  # sum over heads of [R, B, J * L] @ K_h [R, J * L, out], K_h a view of the one product
                k = next(ks).view(heads, r, j * latent, -1).unbind()
                x = state[0].flatten(2) @ k[0]
                for s, k_head in zip(state[1:], k[1:]):
                    x = torch.baddbmm(x, s.flatten(2), k_head)
            else:
                a = a.view(heads, r, j, m)
                x = torch.cat([torch.einsum("rjm,rbjl->rbml", a[h], s).flatten(2) for h, s in enumerate(state)], -1) @ wt
            projected.append(x.flatten(0, 1) if g.keep is None else x[g.keep])
            states.append(torch.cat(state, -1))
            rows.append(g.rows)
        x = torch.cat(projected)
        if len(groups) > 1:  # back into batch order
            x = x[torch.argsort(torch.cat(rows))]
        x = x + torch.addmm(first.bias, self.general(general_obs), wt_general)
        for layer in list(self.core)[1:]:
            x = layer(x)
        return x, states, d

    def _decode(self, z: torch.Tensor, groups: list["_Group"], states: list[torch.Tensor], d: torch.Tensor) -> list[torch.Tensor]:
        """Actions [R, B, J] per group (padding rows hold garbage) from z_action [N, core].

        decoder_in([z, states, g(d)]) runs as a sum of three products, each at its own rate: z per
        row, the joint states per row and joint, g(d) (with the bias) per robot and joint, once for
        all groups' robots. Its weight is split once (slicing it per group would zero-fill a
        full-size gradient each)."""
        c, s = self.cfg.core_dims[-1], self.cfg.heads * self.cfg.joint_latent_dim
        w_z, w_states, w_description = self.decoder_in.weight.split([c, s, self.cfg.action_description_dim], 1)
        zw = z @ w_z.T
        descriptions = F.linear(self.action_description(d), w_description, self.decoder_in.bias).split(
            [g.descriptor_rows for g in groups])
        out = []
        for g, state, description in zip(groups, states, descriptions):
            r, rows, j = g.joint_obs.shape[:3]
            z_rows = zw.view(r, rows, -1) if g.padded_rows is None else zw[g.padded_rows]
            hidden = torch.addmm((z_rows[:, :, None, :] + description.view(r, 1, j, -1)).flatten(0, 2),
                                 state.detach().flatten(0, 2), w_states.T)
            actions = self.decoder_out(F.elu(self.decoder_norm(hidden), inplace=True)).view(r, rows, j)
            actions = actions.clamp(-spec.ACTION_CLIP, spec.ACTION_CLIP)
            out.append(actions if g.mask is None else actions * g.mask.to(actions.dtype))
        return out

    def encode(
        self, d: torch.Tensor, joint_obs: torch.Tensor, general_obs: torch.Tensor, mask: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(z_action [B, core], joint-state latents [B, J, heads * 8])."""
        z, [states], _ = self._encode_groups([_Group.of_batch(d, joint_obs, mask)], general_obs)
        return z, states.flatten(0, 1)

    def forward(
        self, d: torch.Tensor, joint_obs: torch.Tensor, general_obs: torch.Tensor, mask: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Actions [B, J] for descriptors d ([J, 18] shared or [B, J, 18]), o_j [B, J, 3], o_g [B, 20];
        given lists (one entry per robot), `forward_segments`."""
        if isinstance(d, (list, tuple)):
            return self.forward_segments(d, joint_obs, general_obs)
        g = _Group.of_batch(d, joint_obs, mask)
        z, states, descriptors = self._encode_groups([g], general_obs)
        return self._decode(z, [g], states, descriptors)[0].flatten(0, 1)

    def forward_segments(
        self, ds: list[torch.Tensor], joint_obs: list[torch.Tensor], general_obs: list[torch.Tensor]
    ) -> list[torch.Tensor]:
        """A batch that mixes robots as one segment per robot: actions [B_s, J_s] per segment.

        Segments of one joint count run stacked, as one group ([robots, rows, J, ...], rows padded
        to the group's largest segment): every layer then runs once per joint count, not once per
        robot, and descriptor-only parts (attention, action-description encoding) once per robot.
        With the CPU study's 24 quadrupeds in a batch of 512 that is 4 passes instead of 24: against
        one pass per robot, 1.4-1.7x the optimizer steps per second at 24 robots (`cpu` URMA; 1.3x
        paper-size), 1.5-2.1x at 48, a one-robot batch unchanged within the host's noise
        (`benchmarks/results/segments_2026-12-24.txt`). The core MLP runs once on all rows.
        The same numbers as `forward` on each segment alone.
        """
        groups = _Group.of_segments(list(ds), list(joint_obs))
        z, states, descriptors = self._encode_groups(groups, torch.cat(list(general_obs)))
        out: list[torch.Tensor] = [torch.empty(0)] * len(ds)
        for g, actions in zip(groups, self._decode(z, groups, states, descriptors)):
            for k, (i, n) in enumerate(zip(g.segments, g.sizes)):
                out[i] = actions[k, :n]
        return out

    def action_log_std(self, d: torch.Tensor) -> torch.Tensor:
        """Per-joint log-std from the description encoding (for RL fine-tuning; unused by BC)."""
        if self.log_std is None:
            raise RuntimeError("this URMA was built without the log-std head")
        return self.log_std(self.action_description(d)).squeeze(-1)


@dataclass(eq=False)
class _Group:
    """Rows that share a joint count J, stacked as R robots x B rows: d [R, J, 18], joint_obs
    [R, B, J, 3], mask [R, B, J] (real joints; None: all). A mixed batch's group pads each robot's
    rows to its largest segment: `keep` [R, B] marks real rows, `rows` gives their positions in the
    batch, `padded_rows` [R, B] the same with 0 at the padding. A plain batch is one group, R = 1
    with shared descriptors, or R = B robots of one row each with per-sample ones."""

    d: torch.Tensor
    joint_obs: torch.Tensor
    mask: torch.Tensor | None = None
    segments: tuple[int, ...] = (0,)
    sizes: tuple[int, ...] = ()
    """Per stacked robot: its segment's index in the batch and its real rows (`forward_segments`)."""
    keep: torch.Tensor | None = None
    rows: torch.Tensor | None = None
    padded_rows: torch.Tensor | None = None

    @property
    def descriptor_rows(self) -> int:
        """Its robots' joints, R * J: its share of the batch's descriptor rows."""
        return self.d.shape[0] * self.d.shape[1]

    @staticmethod
    def of_batch(d: torch.Tensor, joint_obs: torch.Tensor, mask: torch.Tensor | None) -> "_Group":
        if d.dim() == 2:
            return _Group(d[None], joint_obs[None], None if mask is None else mask[None], sizes=(len(joint_obs),))
        return _Group(d, joint_obs[:, None], None if mask is None else mask[:, None])

    @staticmethod
    def of_segments(ds: list[torch.Tensor], joint_obs: list[torch.Tensor]) -> list["_Group"]:
        if len(ds) == 1:
            return [_Group.of_batch(ds[0], joint_obs[0], None)]
        starts = [0]
        for o in joint_obs:
            starts.append(starts[-1] + len(o))
        by_joints: dict[int, list[int]] = {}
        for i, d in enumerate(ds):
            by_joints.setdefault(d.shape[0], []).append(i)
        groups = []
        for segments in by_joints.values():
            sizes = [len(joint_obs[i]) for i in segments]
            b = max(sizes)
            o = torch.stack([F.pad(joint_obs[i], (0, 0, 0, 0, 0, b - n)) for i, n in zip(segments, sizes)])
            keep = torch.arange(b, device=o.device)[None] < torch.tensor(sizes, device=o.device)[:, None]
            padded_rows = torch.tensor(starts, device=o.device)[list(segments)][:, None] + torch.arange(b, device=o.device)
            groups.append(_Group(torch.stack([ds[i] for i in segments]), o, None, tuple(segments), tuple(sizes), keep,
                                 padded_rows[keep], padded_rows * keep))
        return groups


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
