"""Packaging: the ROS packages are valid for colcon/ament, their executables exist, the messages work.

The last test builds the whole workspace with colcon into a temp dir (about half a minute).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
INTERFACES = "suspension_interfaces"
# Every package directory with a setup.py is an ament_python package; the lists in setup.sh and
# pyproject.toml must name the same set (test_package_lists_agree).
PYTHON_PACKAGES = tuple(sorted(p.parent.name for p in SRC.glob("*/setup.py")))
# rclpy-free packages: the pure core of the rig's offline tools and the parameter schema every
# package uses (no node, no ROS dependency).
PURE_PACKAGES = ("parameter_schema", "suspension_sim", "suspension_baselines")
# the controller contract's example: a package from outside the rig, on rclpy and the messages only
EXAMPLE_PACKAGES = ("example_external_controller",)
ALL_PACKAGES = (INTERFACES, *PYTHON_PACKAGES)


def _load_script_module(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ament_data = _load_script_module("install_ament_data")


def _package_xml(package: str) -> ET.Element:
    return ET.parse(SRC / package / "package.xml").getroot()


def _dependencies(package: str) -> set[str]:
    root = _package_xml(package)
    tags = ("depend", "exec_depend", "build_depend", "build_export_depend", "buildtool_depend")
    return {element.text.strip() for tag in tags for element in root.iter(tag) if element.text}


def _setup_kwargs(package: str) -> dict[str, Any]:
    return ament_data.read_setup_kwargs(SRC / package)


def _entry_points() -> list[tuple[str, str, str]]:
    """(package, executable, 'module:function') for every console script of every package."""
    return [
        (package, executable, target)
        for package in PYTHON_PACKAGES
        for executable, target in ament_data.console_scripts(_setup_kwargs(package)).items()
    ]


def _architecture_executables() -> set[tuple[str, str, str]]:
    """The "Executables" table of docs/architecture.md as (package, executable, target) rows."""
    text = (REPO / "docs" / "architecture.md").read_text()
    section = text.split("### Executables", 1)[1].split("\n###", 1)[0]
    row = re.compile(r"^\|\s*(\w+)\s*\|\s*(\w+)\s*\|\s*`([\w.]+:\w+)`\s*\|\s*$", re.MULTILINE)
    return set(row.findall(section))


# ---- package.xml ------------------------------------------------------------------------------


@pytest.mark.parametrize("package", ALL_PACKAGES)
def test_package_xml_is_format_3_with_its_build_type(package: str) -> None:
    root = _package_xml(package)
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == package, "package.xml <name> must match the directory name"
    build_types = [e.text for e in root.iter("build_type")]
    expected = "ament_cmake" if package == INTERFACES else "ament_python"
    assert build_types == [expected]
    for required in ("version", "description", "maintainer", "license"):
        assert (root.findtext(required) or "").strip(), f"{package}/package.xml lacks <{required}>"


@pytest.mark.parametrize("package", [p for p in PYTHON_PACKAGES
                                     if p not in (*PURE_PACKAGES, *EXAMPLE_PACKAGES)])
def test_python_packages_depend_on_ros_runtime_and_messages(package: str) -> None:
    dependencies = _dependencies(package)
    assert {"rclpy", INTERFACES, "std_msgs", "python3-numpy"} <= dependencies


@pytest.mark.parametrize("package", EXAMPLE_PACKAGES)
def test_the_example_controller_depends_on_rclpy_and_the_messages_only(package: str) -> None:
    assert _dependencies(package) == {"rclpy", INTERFACES}


def test_package_lists_agree() -> None:
    import re
    import tomllib

    setup_sh = (REPO / "scripts" / "setup.sh").read_text()
    match = re.search(r"^PACKAGES=\((.*)\)$", setup_sh, re.MULTILINE)
    assert match, "scripts/setup.sh has no PACKAGES=(...) line"
    assert sorted(match.group(1).split()) == list(PYTHON_PACKAGES)
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["ruff"]
    assert sorted(Path(p).name for p in tool["src"] if p.startswith("src/")) == list(PYTHON_PACKAGES)
    assert set(tool["lint"]["isort"]["known-first-party"]) == {*PYTHON_PACKAGES, INTERFACES}


def test_dependency_direction_follows_the_architecture() -> None:
    assert "quarter_car_plant" in _dependencies("suspension_controllers")
    for package in set(PYTHON_PACKAGES) - {"rig_runtime", *PURE_PACKAGES, *EXAMPLE_PACKAGES}:
        assert "rig_runtime" in _dependencies(package), f"{package} runs on rig_runtime"
    assert set(PYTHON_PACKAGES) & _dependencies("rig_runtime") == {"parameter_schema"}, \
        "rig_runtime depends on no rig package but the parameter schema"
    assert not set(ALL_PACKAGES) & _dependencies("parameter_schema"), "the schema depends on no rig package"
    for package in PURE_PACKAGES:
        assert not {"rclpy", "rig_runtime"} & _dependencies(package), f"{package} must not depend on ROS"
    assert set(ALL_PACKAGES) - {"suspension_rig", *EXAMPLE_PACKAGES} <= _dependencies("suspension_rig")
    for package in ALL_PACKAGES:
        assert "suspension_rig" not in _dependencies(package), f"{package} must not depend on suspension_rig"
    assert "suspension_controllers" not in _dependencies("quarter_car_plant")


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_setup_py_version_matches_package_xml(package: str) -> None:
    assert _setup_kwargs(package)["version"] == _package_xml(package).findtext("version")


# ---- setup.py / setup.cfg: the ament_python layout ------------------------------------------------


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_setup_installs_ament_index_marker_and_package_xml(package: str) -> None:
    kwargs = _setup_kwargs(package)
    assert kwargs["name"] == package
    assert package in kwargs["packages"]
    data_files = {destination: list(files) for destination, files in kwargs["data_files"]}
    assert data_files["share/ament_index/resource_index/packages"] == [f"resource/{package}"]
    assert (SRC / package / "resource" / package).is_file()
    assert data_files[f"share/{package}"] == ["package.xml"]


def test_suspension_rig_installs_every_launch_and_scenario_file() -> None:
    data_files = {dest: set(files) for dest, files in _setup_kwargs("suspension_rig")["data_files"]}
    package_dir = SRC / "suspension_rig"
    launch = {str(p.relative_to(package_dir)) for p in package_dir.glob("launch/*.launch.py")}
    assert data_files.get("share/suspension_rig/launch", set()) == launch
    scenarios = {p.name for p in (REPO / "ros2_ws" / "scenarios").glob("*.yaml")}
    installed = {Path(f).name for f in data_files.get("share/suspension_rig/scenarios", set())}
    assert installed == scenarios


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_setup_cfg_puts_executables_where_ros2_run_looks(package: str) -> None:
    import configparser

    config = configparser.ConfigParser(interpolation=None)
    config.read(SRC / package / "setup.cfg")
    assert config["develop"]["script_dir"] == f"$base/lib/{package}"
    assert config["install"]["install_scripts"] == f"$base/lib/{package}"


def test_console_scripts_are_the_architecture_executables() -> None:
    declared = set(_entry_points())
    documented = _architecture_executables()
    assert documented, "docs/architecture.md has no Executables table rows"
    assert declared == documented


@pytest.mark.parametrize(("package", "executable", "target"), _entry_points())
def test_console_script_target_exists_and_is_callable(package: str, executable: str, target: str) -> None:
    module_name, function_name = target.split(":")
    # an alias (suspension_rig's recorder_node) may run another package's module
    module_path = SRC / module_name.split(".")[0] / module_name.replace(".", "/")
    module_file = module_path.with_suffix(".py")
    if not module_file.is_file():
        module_file = module_path / "__init__.py"  # a package (suspension_rig.cli)
    assert module_file.is_file(), f"{package}/{executable} -> {target}: {module_file} does not exist"
    module = importlib.import_module(module_name)
    assert callable(getattr(module, function_name, None)), f"{module_name} has no callable {function_name}"


def _venv_made_by_setup() -> bool:
    return (Path(sys.prefix) / ".rig-setup" / "packages.stamp").is_file()


@pytest.mark.skipif(not _venv_made_by_setup(), reason="not running in the venv made by scripts/setup.sh")
@pytest.mark.parametrize(("package", "executable", "target"), _entry_points())
def test_setup_installed_console_script_in_venv(package: str, executable: str, target: str) -> None:
    prefix = Path(sys.prefix)
    script = prefix / "bin" / executable
    assert script.is_file() and os.access(script, os.X_OK)
    assert target.split(":")[0] in script.read_text(), f"{script} does not run {target}"
    # The same place as on a ROS install, for code that looks executables up by package prefix.
    assert (prefix / "lib" / package / executable).resolve() == script.resolve()


def test_ament_index_finds_every_package() -> None:
    from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

    found = get_packages_with_prefixes()
    for package in ALL_PACKAGES:
        prefix_path = os.environ.get("AMENT_PREFIX_PATH")
        assert package in found, f"{package} not in the ament index (AMENT_PREFIX_PATH={prefix_path})"
        share = Path(get_package_share_directory(package))
        assert (share / "package.xml").is_file()


# ---- messages ---------------------------------------------------------------------------------

MSG_DIR = SRC / INTERFACES / "msg"
MESSAGE_NAMES = sorted(p.stem for p in MSG_DIR.glob("*.msg"))


def _msg_field_names(name: str) -> list[str]:
    fields = []
    for line in (MSG_DIR / f"{name}.msg").read_text().splitlines():
        code = line.split("#", 1)[0].strip()
        if code and "=" not in code.split()[1]:  # constants (TYPE NAME=value) are not fields
            fields.append(code.split()[1])
    return fields


def test_every_message_file_is_generated() -> None:
    cmake = (SRC / INTERFACES / "CMakeLists.txt").read_text()
    listed = set(re.findall(r'"msg/(\w+)\.msg"', cmake))
    assert listed == set(MESSAGE_NAMES)


def _sample_value(field_type: str, index: int) -> Any:
    """A non-default value of a ROS field type, different per field so swapped fields show."""
    if field_type.startswith("sequence<"):
        inner = field_type[len("sequence<") : -1]
        return [_sample_value(inner, index), _sample_value(inner, index + 1)]
    if field_type == "boolean":
        return index % 2 == 0
    if field_type in ("double", "float"):
        return 0.25 + index
    if field_type == "string":
        return f"value-{index}"
    if re.fullmatch(r"u?int\d+|octet|char|byte", field_type):
        return 3 + index
    return None  # a nested message: filled by _fill


def _fill(message: Any, start: int = 0) -> Any:
    for index, (field, field_type) in enumerate(message.get_fields_and_field_types().items(), start):
        value = _sample_value(field_type, index)
        if value is None:
            _fill(getattr(message, field), index * 10)
        else:
            setattr(message, field, value)
    return message


@pytest.mark.parametrize("name", MESSAGE_NAMES)
def test_message_matches_its_msg_file_and_round_trips(name: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    module = importlib.import_module(f"{INTERFACES}.msg")
    message_type = getattr(module, name)
    # A stale build (msg edited, setup not rerun) shows up as a field mismatch.
    assert list(message_type.get_fields_and_field_types()) == _msg_field_names(name)
    message = _fill(message_type())
    assert message != message_type()
    decoded = deserialize_message(serialize_message(message), message_type)
    assert decoded == message


# ---- colcon build of the workspace --------------------------------------------------------------


@pytest.mark.colcon
def test_colcon_build_of_workspace_creates_the_executables(tmp_path: Path) -> None:
    build_base, install_base, log_base = tmp_path / "build", tmp_path / "install", tmp_path / "log"
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.prefix) / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["CMAKE_PREFIX_PATH"] = sys.prefix
    # cwd ros2_ws: colcon reads ros2_ws/colcon_defaults.yaml (base-paths ../src), as a user would.
    command = [
        str(Path(sys.prefix) / "bin" / "colcon"),
        "--log-base", str(log_base),
        "build", "--symlink-install",
        "--build-base", str(build_base), "--install-base", str(install_base),
        "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF",
    ]  # fmt: skip
    result = subprocess.run(
        command, cwd=REPO / "ros2_ws", env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}"
    assert f"Summary: {len(ALL_PACKAGES)} packages finished" in result.stdout
    # A data file outside its package would be symlinked outside the build base.
    assert {p.name for p in tmp_path.iterdir()} == {"build", "install", "log"}

    for package, executable, _ in _entry_points():
        script = install_base / package / "lib" / package / executable
        assert script.is_file() and os.access(script, os.X_OK), f"{script} missing"
    for package in ALL_PACKAGES:
        assert (install_base / package / "share" / package / "package.xml").exists()
        marker = install_base / package / "share" / "ament_index" / "resource_index" / "packages" / package
        assert marker.exists()
    scenarios = {p.name for p in (REPO / "ros2_ws" / "scenarios").glob("*.yaml")}
    installed = install_base / "suspension_rig" / "share" / "suspension_rig" / "scenarios"
    assert {p.name for p in installed.glob("*.yaml")} == scenarios

    # With the workspace sourced, the messages come from the workspace, not from the venv.
    probe = subprocess.run(
        ["bash", "-c", f'source "{install_base}/setup.bash" && python -c '
         '"import suspension_interfaces.msg as m; print(m.__file__); '
         'from rig_runtime.ros_environment import RIG_DDS_PROFILES as p; print(p.is_file())"'],
        env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert probe.returncode == 0, probe.stderr
    messages, profile_found = probe.stdout.split()
    assert messages.startswith(str(install_base / INTERFACES)), probe.stdout
    assert profile_found == "True", "rig_runtime's fastdds_profiles.xml is not installed with it"
