"""Offered QoS profiles as rosbag2 stores them (``offered_qos_profiles``, version-9 spelling:
policy names, durations as sec/nsec), in the MCAP channel metadata and in metadata.yaml."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

from suspension_bags.errors import BagFormatError
from suspension_bags.yaml_style import dump_yaml

# RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}: what DDS reports for "no deadline" etc.
INFINITE_DURATION_NS = 9223372036 * 1_000_000_000 + 854775807

_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}
_QOS_POLICIES = {
    "history": _HISTORY,
    "reliability": _RELIABILITY,
    "durability": _DURABILITY,
    "liveliness": _LIVELINESS,
}


@dataclasses.dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile in rosbag2's version-9 spelling (policy names, durations in ns)."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_DURATION_NS
    lifespan_ns: int = INFINITE_DURATION_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_DURATION_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for policy, names in _QOS_POLICIES.items():
            if getattr(self, policy) not in names.values():
                raise ValueError(
                    f"QoS {policy} {getattr(self, policy)!r} is not one of {sorted(names.values())}"
                )

    @staticmethod
    def policy_name(policy: str, value: int | str) -> str:
        """rmw enum value (int) -> the version-9 name; names pass through after a check."""
        names = _QOS_POLICIES[policy]
        if isinstance(value, str):
            return value if value in names.values() else "unknown"
        return names.get(int(value), "unknown")

    @staticmethod
    def policy_value(policy: str, name: str) -> int:
        """Version-9 name -> rmw enum value."""
        for value, candidate in _QOS_POLICIES[policy].items():
            if candidate == name:
                return value
        raise ValueError(f"unknown QoS {policy} {name!r}")

    def as_dict(self) -> dict[str, Any]:
        """The yaml-cpp node rosbag2 writes for one profile (key order as rosbag2)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration_dict(self.deadline_ns),
            "lifespan": _duration_dict(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration_dict(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> QosProfile:
        """Parse a profile written by rosbag2 (version 9 names or older integer values)."""
        return cls(
            history=cls.policy_name("history", item.get("history", 3)),
            depth=int(item.get("depth", 0)),
            reliability=cls.policy_name("reliability", item.get("reliability", 1)),
            durability=cls.policy_name("durability", item.get("durability", 2)),
            deadline_ns=_duration_ns(item.get("deadline")),
            lifespan_ns=_duration_ns(item.get("lifespan")),
            liveliness=cls.policy_name("liveliness", item.get("liveliness", 1)),
            liveliness_lease_duration_ns=_duration_ns(item.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions", False)),
        )


def _duration_dict(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_ns(item: Mapping[str, Any] | None) -> int:
    if not item:
        return INFINITE_DURATION_NS
    return int(item.get("sec", 0)) * 1_000_000_000 + int(item.get("nsec", 0))


def qos_profiles_yaml(profiles: Sequence[QosProfile]) -> str:
    """The channel metadata ``offered_qos_profiles`` string (``YAML::Dump`` of the list)."""
    if not profiles:
        return "[]"
    return dump_yaml([p.as_dict() for p in profiles]).rstrip("\n")


def parse_qos_profiles(value: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Offered QoS from a channel's YAML string or metadata.yaml's version-9 list."""
    import yaml

    if value is None or value == "":
        return []
    items = yaml.safe_load(value) if isinstance(value, str) else value
    if not items:
        return []
    if not isinstance(items, list):
        raise BagFormatError(f"offered_qos_profiles is not a list: {value!r}")
    return [QosProfile.from_dict(item) for item in items]
