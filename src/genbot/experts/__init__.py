"""Stage one: a PPO expert per robot (rsl-rl), its evaluation, and fan-out over many robots."""
