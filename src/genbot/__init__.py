"""GenBot: cross-embodiment robot learning (GenBot-1K, experts, URMA, embodiment scaling)."""

__version__ = "0.1.0"
