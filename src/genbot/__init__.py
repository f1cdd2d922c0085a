"""GenBot: cross-embodiment robot learning (GenBot-1K, experts, URMA, embodiment scaling)."""

import os

# OpenMP threads that spin at their barriers stall when another process holds a core: beside one
# busy process a PPO iteration took 3.8x its idle time with libgomp's default, 1.7x with PASSIVE
# (benchmarks/contention.py), and a study evaluation in a script that had not set it took 4 min
# instead of 17 s beside an expert. Set on import of the package, so the CLI, a benchmark, a worker
# and a user's script all get it, as long as genbot is imported before torch loads its OpenMP
# runtime; a user's own value wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
