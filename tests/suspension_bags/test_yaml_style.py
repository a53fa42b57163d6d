"""suspension_bags.yaml_style: PyYAML writing yaml-cpp's block style, as rosbag2's files have it."""

from __future__ import annotations

import yaml

from suspension_bags.yaml_style import dump_yaml


def test_sequences_are_indented_under_their_key_and_mappings_in_them_aligned() -> None:
    node = {"a": {"files": [{"path": "x_0.mcap", "count": 3}], "paths": ["x_0.mcap"]}}
    assert dump_yaml(node) == (
        "a:\n"
        "  files:\n"
        "    - path: x_0.mcap\n"
        "      count: 3\n"
        "  paths:\n"
        "    - x_0.mcap\n"
    )


def test_scalars_as_yaml_cpp_writes_them() -> None:
    node = {"none": None, "flag": True, "count": 7, "empty": "", "text": "[]", "d": {}, "l": [],
            "in_list": [{}]}  # fmt: skip
    text = dump_yaml(node)
    assert text == 'none: ~\nflag: true\ncount: 7\nempty: ""\ntext: "[]"\nd: {}\nl: []\nin_list:\n  - {}\n'
    assert yaml.safe_load(text) == node
    # a key that reads as a boolean (YAML 1.1 "n", "yes") is quoted like any such string
    assert dump_yaml({"yes": 1, "n": "x"}) == '"yes": 1\n"n": x\n'
    assert yaml.safe_load(text) == node


def test_a_node_used_twice_is_written_twice_without_anchors() -> None:
    shared = {"sec": 1, "nsec": 0}
    text = dump_yaml({"deadline": shared, "lifespan": shared})
    assert "&" not in text and "*" not in text
    assert text == "deadline:\n  sec: 1\n  nsec: 0\nlifespan:\n  sec: 1\n  nsec: 0\n"
