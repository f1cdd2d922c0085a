"""Stage two's model: URMA, the embodiment-aware cross-robot policy."""

from genbot.policy.urma import URMA, URMAConfig, pad_batch, parameter_count

__all__ = ["URMA", "URMAConfig", "pad_batch", "parameter_count"]
