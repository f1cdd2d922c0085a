"""A run's saved config tree, read back: the env (MDP) config an expert was trained in.

Training writes `config.json` with the whole `EnvConfig` (randomisation included) under `env` and
the PPO config under `expert`; a zoo entry keeps that file's content under `config`. `evaluate`,
`collect` and `play` rebuild the env from it, so what a run changed in the MDP (observations,
control, randomisation ranges, action delay, physics options) carries into them, and the
evaluation protocol is applied on top (`experts.protocol.EvalProtocol`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from genbot import spec
from genbot.config import from_dict
from genbot.envs import EnvConfig
from genbot.errors import GenbotError
from genbot.io import read_json

ENTRY_FILE = "entry.json"
"""A zoo entry's manifest, beside its weights (`zoo.store.ENTRY`): where a stored expert's training config is read."""

RETIRED_ENV_FIELDS: dict[str, Any] = {"action_clip": spec.ACTION_CLIP, "high_gain_kp": spec.HIGH_GAIN_KP,
                                      "high_gain_kd": spec.HIGH_GAIN_KD}
"""EnvConfig fields that became the observation contract (`genbot.spec`): older config files carry
them, and they are read only with the contract's value."""


def env_config_from(config: dict[str, Any], where: str = "config") -> EnvConfig:
    """The `env` part of a run's config.json as an EnvConfig (files from before the randomisation
    was recorded get the defaults they were trained with)."""
    env = config.get("env")
    if not isinstance(env, dict):
        raise GenbotError(f"{where}: has no env config")
    return from_dict(EnvConfig, env, f"{where}: env", ignore=RETIRED_ENV_FIELDS)


def config_file_near(path: Path) -> tuple[Path, str] | None:
    """The config that belongs to a policy file: a run folder's `config.json` (for `latest.pt`,
    `checkpoints/model_N.pt` or the folder), or a zoo entry's `entry.json` beside its actor."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    for candidate in (folder, folder.parent):
        if (candidate / "config.json").is_file():
            return candidate / "config.json", "run"
    if (folder / ENTRY_FILE).is_file():
        return folder / ENTRY_FILE, "entry"
    return None


def run_env_config(path: Path) -> EnvConfig | None:
    """The env config a policy at `path` was trained in, or None where none is recorded."""
    found = config_file_near(path)
    if found is None:
        return None
    file, kind = found
    data = read_json(file, "run config" if kind == "run" else "zoo entry")
    config = data if kind == "run" else data.get("config")
    if not isinstance(config, dict) or "env" not in config:
        return None
    return env_config_from(config, str(file))


def policy_env_config(policy, given: EnvConfig | None = None) -> EnvConfig:
    """The env config to run `policy` in: `given`, else the policy's own run config (experts record
    one), else the paper's MDP."""
    return given or getattr(policy, "env_config", None) or EnvConfig()
