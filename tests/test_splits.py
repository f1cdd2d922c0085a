import pytest

from genbot.errors import GenbotError
from genbot.generate import splits
from genbot.generate.splits import FRACTIONS, fraction_subset, select, training_pool


def test_pools_are_complements():
    for cls, n, pool in (("humanoid", 348, 278), ("quadruped", 332, 265), ("hexapod", 332, 265)):
        train, test = set(training_pool(cls)), set(splits.test_set(cls))
        assert not train & test and len(train | test) == n and len(train) == pool


def test_fraction_subsets_are_nested_deterministic_and_sized():
    for cls in ("humanoid", "quadruped", "hexapod"):
        previous: set[int] = set()
        for f in FRACTIONS:
            subset = set(fraction_subset(cls, f))
            assert previous <= subset
            assert len(subset) == round(f * len(training_pool(cls)))
            assert subset <= set(training_pool(cls))
            previous = subset
        assert fraction_subset(cls, 0.2) == fraction_subset(cls, 0.2)
        assert fraction_subset(cls, 0.2, seed=1) != fraction_subset(cls, 0.2)
    assert len(fraction_subset("quadruped", 0.05)) == 13


def test_select_grammar():
    assert len(select("quadruped:train")) == 265
    combined = select("all:train@0.2")
    assert len(combined) == sum(len(fraction_subset(c, 0.2)) for c in ("humanoid", "quadruped", "hexapod"))
    assert [r.id for r in select("quadruped/8,humanoid/12,quadruped/0008")] == ["humanoid/0012", "quadruped/0008"]
    assert len(select("all:test")) == 204
    assert len(select("hexapod")) == 332


@pytest.mark.parametrize("bad", ["quadrupeds:train", "all:test@0.2", "all:train@1.5", "quadruped/999", "all:validation"])
def test_select_errors(bad):
    with pytest.raises(GenbotError):
        select(bad)
