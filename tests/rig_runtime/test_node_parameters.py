"""ParamSpec string arrays and the one rule that spells parameters as ``-p name:=value``.

The rule is checked twice: as text, and read back by rcl itself (a context initialised with the
arguments, a node declaring what it was given), which is what decides a parameter's type.
"""

from __future__ import annotations

import math

import pytest

from parameter_schema.spec import ParamSpec
from rig_runtime.node_parameters import check_values, ros_arguments, ros_value, spec_table


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (1.0, "1.0"),  # `1` would be an integer, which a double parameter rejects
        (-2.0, "-2.0"),
        (1e9, "1000000000.0"),
        (1e16, "1e+16"),
        (1.5e-05, "1.5e-05"),
        (math.inf, ".inf"),
        (-math.inf, "-.inf"),
        (math.nan, ".nan"),
        (3, "3"),
        (True, "true"),
        (False, "false"),
        ("plain", '"plain"'),
        ("a b: c", '"a b: c"'),
        ("/from:=/to", '"/from:=/to"'),
        ("1.5", '"1.5"'),  # a string of digits stays a string
        ("true", '"true"'),
        ("", '""'),
        ('say "hi" \\ there', '"say \\"hi\\" \\\\ there"'),
        (["/a b", "x:=y"], '["/a b", "x:=y"]'),
        ((1.0, 2), "[1.0, 2.0]"),  # ROS arrays hold one type: the int becomes a double
        ([1, 2], "[1, 2]"),
        ([True, False], "[true, false]"),
    ],
)
def test_ros_value_spells_each_type(value: object, text: str) -> None:
    assert ros_value(value) == text


def test_ros_value_refuses_what_rcl_cannot_type() -> None:
    with pytest.raises(ValueError, match="empty list"):
        ros_value([])
    with pytest.raises(TypeError, match="one type"):
        ros_value(["a", 1])
    with pytest.raises(TypeError, match="one type"):
        ros_value([True, 1])
    with pytest.raises(TypeError, match="dict"):
        ros_value({"a": 1})
    with pytest.raises(TypeError, match="NoneType"):
        ros_value(None)


def test_ros_arguments_name_the_parameter_in_errors() -> None:
    assert ros_arguments({"rate_hz": 1000.0, "output": "bags/1"}) == [
        "-p", "rate_hz:=1000.0", "-p", 'output:="bags/1"']
    with pytest.raises(ValueError, match="parameter topics: an empty list"):
        ros_arguments({"topics": []})


# ---- ParamSpec: string arrays --------------------------------------------------------------


def test_string_array_spec_coerces_validates_and_keeps_its_kind_when_empty() -> None:
    empty = ParamSpec("topics", (), "", "topics", array_of="str")
    full = ParamSpec("exclude", ("/rosout",), "", "left out", array_of="str", length=1)
    assert empty.kind == full.kind == "str_array"
    assert ParamSpec("state", (0.0, 1.0), "m", "x").kind == "float_array"
    assert empty.check(["/a", "/b"]) == ("/a", "/b")
    with pytest.raises(ValueError, match="topics must be str_array"):
        empty.check([1.0])
    with pytest.raises(ValueError, match="topics must be str_array"):
        empty.check("/a")
    assert full.validate(("/a", "/b")) == "exclude needs 1 values, got 2"
    table = spec_table([empty])
    assert check_values(table, {"topics": ["/x"]}, "recorder") == {"topics": ("/x",)}


def test_a_spec_whose_default_breaks_its_own_type_is_refused() -> None:
    with pytest.raises(ValueError, match="must be str_array"):
        ParamSpec("topics", (1.0,), "", "topics", array_of="str")
    with pytest.raises(ValueError, match="must be float_array"):
        ParamSpec("state", ("a",), "m", "x")
    with pytest.raises(ValueError, match="array_of must be one of float, str"):
        ParamSpec("flags", (), "", "x", array_of="bool")


# ---- read back by rcl -----------------------------------------------------------------------


def _overrides(ros_domain_id: int, arguments: list[str]) -> dict[str, object]:
    """What rcl makes of ``arguments``: name -> (ROS type name, value)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    context = Context()
    rclpy.init(args=["test", "--ros-args", *arguments], context=context, domain_id=ros_domain_id)
    try:
        node = Node("overrides", context=context, automatically_declare_parameters_from_overrides=True)
        try:
            return {name: (p.type_.name, p.value) for name, p in node._parameters.items()
                    if name not in ("use_sim_time", "start_type_description_service")}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.ros
def test_rcl_reads_every_value_back_as_its_type(ros_domain_id: int) -> None:
    values = {
        "gain": 1.0,
        "big": 1e9,
        "count": 3,
        "flag": True,
        "off": False,
        "path": "bags/run 1: first",
        "digits": "0042",
        "empty": "",
        "remaps": ["/test/header:=/again/header", "/a b:=/c"],
        "custom": ["theta_true=1.5e10", "note=it's \"quoted\""],
        "state": (0.0, 1, 2.5),
    }
    read = _overrides(ros_domain_id, ros_arguments(values))
    assert read == {
        "gain": ("DOUBLE", 1.0),
        "big": ("DOUBLE", 1e9),
        "count": ("INTEGER", 3),
        "flag": ("BOOL", True),
        "off": ("BOOL", False),
        "path": ("STRING", "bags/run 1: first"),
        "digits": ("STRING", "0042"),
        "empty": ("STRING", ""),
        "remaps": ("STRING_ARRAY", ["/test/header:=/again/header", "/a b:=/c"]),
        "custom": ("STRING_ARRAY", ["theta_true=1.5e10", "note=it's \"quoted\""]),
        "state": ("DOUBLE_ARRAY", [0.0, 1.0, 2.5]),
    }


@pytest.mark.ros
def test_a_double_parameter_rejects_the_integer_spelling_the_rule_avoids(ros_domain_id: int) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.node import Node

    for arguments, accepted in ((ros_arguments({"gain": 1.0}), True), (["-p", "gain:=1"], False)):
        context = Context()
        rclpy.init(args=["test", "--ros-args", *arguments], context=context, domain_id=ros_domain_id)
        node = Node("double", context=context)
        try:
            if accepted:
                assert node.declare_parameter("gain", 0.5).value == 1.0
            else:
                with pytest.raises(InvalidParameterTypeException):
                    node.declare_parameter("gain", 0.5)
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)


@pytest.mark.ros
def test_declared_string_arrays_take_overrides_and_default_to_empty(ros_domain_id: int) -> None:
    import rclpy
    from rclpy.context import Context

    from rig_runtime.ros_runtime import RigNode, declare_from_specs

    specs = (
        ParamSpec("topics", (), "", "topics", array_of="str"),
        ParamSpec("exclude", ("/rosout", "/parameter_events"), "", "left out", array_of="str"),
        ParamSpec("custom", (), "", "entries", array_of="str"),
    )
    context = Context()
    arguments = ros_arguments({"topics": ["/a", "/b c"], "exclude": ["/x"]})
    rclpy.init(args=["test", "--ros-args", *arguments], context=context, domain_id=ros_domain_id)
    node = RigNode("arrays", context=context)
    try:
        assert declare_from_specs(node, specs) == {
            "topics": ("/a", "/b c"), "exclude": ("/x",), "custom": ()}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
