import re
from collections import Counter

import pytest

from genbot.errors import GenbotError
from genbot.generate.splits import TEST_INDICES
from genbot.generate.tables import TABLES
from genbot.generate.variants import REFERENCE_INDEX, all_variants, enumerate_class, parse_id

from conftest import PAPER, shared_file


def test_class_sizes_and_joint_counts():
    from genbot.generate.morphology import build_tree

    assert Counter(v.robot_class for v in all_variants()) == {"humanoid": 348, "quadruped": 332, "hexapod": 332}
    expected = {"quadruped": (8, 12, 16, 20), "hexapod": (12, 18, 24, 30), "humanoid": (17, 19, 21, 23)}
    for cls, counts in expected.items():
        for knees, n in zip(range(4), counts):
            v = next(v for v in enumerate_class(cls) if v.knees == knees)
            assert len(build_tree(v).actuated_joints) == n, (cls, knees)


@pytest.mark.parametrize("cls,base,per_knee,n_geo", [("quadruped", 8, 108, 12), ("hexapod", 8, 108, 12), ("humanoid", 12, 112, 16)])
def test_index_formula_matches_authors(cls, base, per_knee, n_geo):
    for v in enumerate_class(cls):
        if v.knees == 0:
            assert v.index < base and v.joint_limit_index == 0 and v.geometry.kind != "lengthen_calf"
        else:
            assert v.index == base + (v.knees - 1) * per_knee + v.joint_limit_index * n_geo + v.geometry_index


def test_reference_robots_are_go2_and_h1_like_and_in_test_set():
    for cls, index in REFERENCE_INDEX.items():
        v = parse_id(f"{cls}/{index}")
        assert (v.knees, v.joint_limit_index, v.geometry.name) == (1, 0, "scale_all_1")
        assert index in TEST_INDICES[cls]


def test_joint_limit_variants_restrict_the_documented_legs():
    assert parse_id("quadruped/20").joint_limit.legs == ("front_left",)  # 8 + 1*12
    assert parse_id("quadruped/104").joint_limit.legs == ("rear_right",)  # 8 + 8*12
    assert parse_id("hexapod/32").joint_limit.legs == ("leg_1",)
    assert parse_id("hexapod/92").joint_limit.legs == ("leg_6",)
    assert parse_id("humanoid/60").joint_limit.legs == ("left", "right")  # 12 + 3*16
    assert parse_id("humanoid/60").joint_limit.factor == 0.6
    assert all("leg_2" not in jl.legs and "leg_5" not in jl.legs for jl in TABLES["hexapod"].joint_limit_variants)


def test_bad_ids():
    for bad in ("robot/1", "quadruped/332", "quadruped", "humanoid/-1"):
        with pytest.raises(GenbotError):
            parse_id(bad)


def test_test_indices_are_the_papers_table_8():
    text = shared_file(PAPER).read_text()
    end = text.index(r"\label{tab:test_set_indices}")
    table = text[end - 4000 : end]
    for cls in ("Humanoid", "Quadruped", "Hexapod"):
        numbers = re.search(cls + r"\s*&\s*\[([0-9,\s]+)\]", table).group(1)
        assert tuple(int(x) for x in numbers.split(",")) == TEST_INDICES[cls.lower()]
    assert [len(TEST_INDICES[c]) for c in ("humanoid", "quadruped", "hexapod")] == [70, 67, 67]
