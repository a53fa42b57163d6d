"""suspension_bags.qos: offered QoS profiles in yaml-cpp's layout, version-9 names, older integers."""

from __future__ import annotations

import yaml

from suspension_bags.qos import QosProfile, parse_qos_profiles, qos_profiles_yaml


def test_qos_yaml_is_yaml_cpp_layout_and_round_trips() -> None:
    profile = QosProfile(history="keep_last", depth=7, reliability="best_effort", deadline_ns=1_500_000_000)
    text = qos_profiles_yaml([profile, QosProfile()])
    assert text.startswith("- history: keep_last\n  depth: 7\n  reliability: best_effort\n")
    assert "  deadline:\n    sec: 1\n    nsec: 500000000\n" in text
    assert parse_qos_profiles(text) == [profile, QosProfile()]
    # older bags store integer policies (metadata version <= 8)
    legacy = yaml.safe_dump([{"history": 1, "depth": 5, "reliability": 2, "durability": 1, "liveliness": 1}])
    parsed = parse_qos_profiles(legacy)[0]
    assert (parsed.history, parsed.reliability, parsed.durability) == (
        "keep_last",
        "best_effort",
        "transient_local",
    )
