"""Train/test splits (paper Table 8) and nested training subsets; robot selection specs.

The test sets are the paper's, built in, so `humanoid/12` or `quadruped/8` is a test robot here
as in the paper. The training pool of a class is the complement of its test set (278 humanoids,
265 quadrupeds, 265 hexapods). Fraction subsets come from one seeded permutation of each pool,
so every subset is nested in the next larger one; the all-class subset at a fraction is the
union of the per-class subsets at that fraction (as in the released jobs, released-code note 5.7).
"""

from __future__ import annotations

import re

import numpy as np

from genbot.errors import GenbotError
from genbot.generate.tables import CLASSES
from genbot.generate.variants import RobotId, class_size, parse_id

_SHARED_TEST = (
    0, 7, 8, 20, 31, 32, 37, 41, 46, 47, 48, 50, 51, 55, 71, 72, 75, 97, 104, 111, 113, 122, 124, 128,
    132, 133, 144, 149, 154, 155, 158, 161, 163, 166, 169, 170, 181, 183, 197, 204, 207, 215, 222, 226,
    229, 241, 244, 248, 250, 252, 258, 260, 261, 266, 272, 278, 280, 282, 286, 290, 298, 308, 312, 313,
    316, 320, 327,
)
TEST_INDICES: dict[str, tuple[int, ...]] = {
    "humanoid": tuple(sorted(set(_SHARED_TEST) - {8} | {12, 63, 276, 342})),
    "quadruped": _SHARED_TEST,
    "hexapod": _SHARED_TEST,
}
"""Paper Table 8. Humanoids differ from the shared list by 8 -> 12 and 63, 276, 342 (70 in all)."""

FRACTIONS: tuple[float, ...] = (0.05, 0.2, 0.4, 0.6, 0.8, 1.0)
DEFAULT_SEED = 0


def split_of(robot_class: str, index: int) -> str:
    return "test" if index in TEST_INDICES[robot_class] else "train"


def test_set(robot_class: str) -> list[int]:
    return list(TEST_INDICES[robot_class])


def training_pool(robot_class: str) -> list[int]:
    test = set(TEST_INDICES[robot_class])
    return [i for i in range(class_size(robot_class)) if i not in test]


def fraction_subset(robot_class: str, fraction: float, seed: int = DEFAULT_SEED) -> list[int]:
    """The first round(fraction * pool) robots of a seeded permutation of the pool (sorted)."""
    if not 0.0 < fraction <= 1.0:
        raise GenbotError(f"fraction {fraction}: expected a number in (0, 1]")
    pool = training_pool(robot_class)
    # One permutation per (class, seed): every fraction takes a prefix, hence nesting.
    rng = np.random.default_rng([seed, CLASSES.index(robot_class)])
    order = rng.permutation(len(pool))
    count = max(1, int(round(fraction * len(pool))))
    return sorted(pool[i] for i in order[:count])


_SPEC = re.compile(r"^(all|humanoid|quadruped|hexapod)(?::(train|test|all))?(?:@([0-9.]+))?$")


def select(spec: str, seed: int = DEFAULT_SEED) -> list[RobotId]:
    """Robots named by a selection spec, in class-then-index order, without duplicates.

    Grammar (comma-separated terms): `CLASS[:SPLIT][@FRACTION]` or an explicit id `CLASS/INDEX`;
    CLASS is humanoid, quadruped, hexapod or all; SPLIT is train, test or all (default all);
    FRACTION (train only) picks the nested training subset. Examples: `quadruped:train`,
    `all:train@0.2`, `humanoid/12,quadruped/8`.
    """
    chosen: set[tuple[str, int]] = set()
    for term in (t.strip() for t in spec.split(",")):
        if "/" in term:
            v = parse_id(term)
            chosen.add((v.robot_class, v.index))
            continue
        match = _SPEC.match(term)
        if not match:
            raise GenbotError(
                f"robot selection {term!r}: expected CLASS[:train|test|all][@FRACTION] or CLASS/INDEX"
            )
        cls, split, fraction = match.group(1), match.group(2) or "all", match.group(3)
        if fraction is not None and split != "train":
            raise GenbotError(f"robot selection {term!r}: @FRACTION applies to the training split only")
        for c in CLASSES if cls == "all" else (cls,):
            if fraction is not None:
                indices = fraction_subset(c, float(fraction), seed)
            elif split == "train":
                indices = training_pool(c)
            elif split == "test":
                indices = test_set(c)
            else:
                indices = list(range(class_size(c)))
            chosen.update((c, i) for i in indices)
    order = {c: k for k, c in enumerate(CLASSES)}
    return [RobotId(c, i) for c, i in sorted(chosen, key=lambda ci: (order[ci[0]], ci[1]))]
