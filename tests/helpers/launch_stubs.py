"""rig.launch.py on stubs of launch/launch_ros (not installable here): the stubs record the actions
the file constructs (tests/suspension_rig/test_launch_file.py and suspension_view/test_live_view.py)."""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any, Callable

import pytest

from suspension_rig import graph_nodes
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE

REPO = Path(__file__).resolve().parents[2]
LAUNCH_FILE = REPO / "src" / "suspension_rig" / "launch" / "rig.launch.py"
SCENARIOS = sorted(p.stem for p in (REPO / "ros2_ws" / "scenarios").glob("*.yaml"))
RECORDER = graph_nodes.RECORDER_NODE
THREE = {ROAD_NODE, CONTROLLER_NODE, PLANT_NODE}

# ---- stubs with the real constructor signatures ---------------------------------------------------

# ExecuteProcess / ExecuteLocal keyword arguments a Node forwards (launch 3.4)
EXECUTE_KWARGS = {"shell", "sigterm_timeout", "sigkill_timeout", "emulate_tty", "output", "output_format",
                  "cached_output", "log_cmd", "on_exit", "respawn", "respawn_delay", "respawn_max_retries",
                  "cwd", "env", "additional_env", "prefix", "condition"}


class Action:
    def __init__(self, **kwargs: Any) -> None:
        assert set(kwargs) <= {"condition"}, f"{type(self).__name__}: unexpected {sorted(kwargs)}"


class DeclareLaunchArgument(Action):
    def __init__(self, name: str, *, default_value: Any = None, description: str | None = None,
                 choices: list[str] | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.name, self.default_value, self.description = name, default_value, description


class EmitEvent(Action):
    def __init__(self, *, event: Any) -> None:
        super().__init__()
        assert isinstance(event, Event), event
        self.event = event


class LogInfo(Action):
    def __init__(self, *, msg: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.msg = msg


class OpaqueFunction(Action):
    def __init__(self, *, function: Callable, args: Any = None, kwargs: dict | None = None) -> None:
        super().__init__()
        self.function = function


class RegisterEventHandler(Action):
    def __init__(self, event_handler: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.event_handler = event_handler


class OnProcessExit:
    def __init__(self, *, target_action: Any = None, on_exit: Any, **kwargs: Any) -> None:
        assert target_action is None or isinstance(target_action, Node) or callable(target_action)
        self.target_action, self.on_exit = target_action, on_exit


class Event:
    pass


class Shutdown(Event):
    def __init__(self, *, reason: str = "reason not given", due_to_sigint: bool = False) -> None:
        self.reason, self.due_to_sigint = reason, due_to_sigint


class ShutdownProcess(Event):
    def __init__(self, *, process_matcher: Callable[[Any], bool]) -> None:
        self.process_matcher = process_matcher


def matches_action(target_action: Any) -> Callable[[Any], bool]:
    return lambda action: action == target_action


class LaunchConfiguration:
    def __init__(self, variable_name: str, *, default: Any = None) -> None:
        self.variable_name = variable_name

    def perform(self, context: FakeContext) -> str:
        return context.launch_configurations[self.variable_name]


class Node(Action):
    def __init__(self, *, executable: str, package: str | None = None, name: str | None = None,
                 namespace: str | None = None, exec_name: str | None = None, parameters: list | None = None,
                 remappings: list | None = None, ros_arguments: list | None = None,
                 arguments: list | None = None, **kwargs: Any) -> None:
        super().__init__()
        unknown = set(kwargs) - EXECUTE_KWARGS
        assert not unknown, f"Node: not ExecuteProcess arguments: {unknown}"
        assert parameters is None or isinstance(parameters, list)  # launch_ros insists on a list
        self.executable, self.package, self.name, self.parameters = executable, package, name, parameters
        self.kwargs = kwargs


class LaunchDescription:
    def __init__(self, initial_entities: list | None = None, *, deprecated_reason: str | None = None) -> None:
        self.entities = list(initial_entities or [])


class LaunchContext:
    pass


@dataclass
class FakeContext:
    launch_configurations: dict[str, str]
    is_shutdown: bool = False


@dataclass
class FakeExit:  # launch.events.process.ProcessExited: .action and .returncode
    action: Node
    returncode: int


def _module(name: str, **members: Any) -> ModuleType:
    module = ModuleType(name)
    module.__dict__.update(members)
    return module


@pytest.fixture
def rig_launch(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """rig.launch.py loaded with the stubs in sys.modules (removed again after the test)."""
    stubs = {
        "launch": _module("launch", LaunchContext=LaunchContext, LaunchDescription=LaunchDescription),
        "launch.actions": _module("launch.actions", DeclareLaunchArgument=DeclareLaunchArgument,
                                  EmitEvent=EmitEvent, LogInfo=LogInfo, OpaqueFunction=OpaqueFunction,
                                  RegisterEventHandler=RegisterEventHandler),
        "launch.event_handlers": _module("launch.event_handlers", OnProcessExit=OnProcessExit),
        "launch.events": _module("launch.events", Shutdown=Shutdown, matches_action=matches_action),
        "launch.events.process": _module("launch.events.process", ShutdownProcess=ShutdownProcess),
        # launch.logging.launch_config.log_dir: the launch's log directory under ROS_LOG_DIR
        "launch.logging": _module("launch.logging", launch_config=SimpleNamespace(log_dir="")),
        "launch.substitutions": _module("launch.substitutions", LaunchConfiguration=LaunchConfiguration),
        "launch_ros": _module("launch_ros"),
        "launch_ros.actions": _module("launch_ros.actions", Node=Node),
    }
    for name, module in stubs.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("rig_launch_under_test", LAUNCH_FILE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclass
class Launched:
    """What the OpaqueFunction returned, and a way to play process exits through the handlers."""

    actions: list
    context: FakeContext
    nodes: dict[str, Node] = field(init=False)
    handlers: dict[str, OnProcessExit] = field(init=False)

    def __post_init__(self) -> None:
        self.nodes = {a.name: a for a in self.actions if isinstance(a, Node)}
        self.handlers = {}
        for action in self.actions:
            if isinstance(action, RegisterEventHandler) and isinstance(action.event_handler, OnProcessExit):
                target = action.event_handler.target_action
                name = next(n for n, node in self.nodes.items() if node is target)
                self.handlers[name] = action.event_handler

    def exit(self, name: str, returncode: int = 0) -> list:
        return list(self.handlers[name].on_exit(FakeExit(self.nodes[name], returncode), self.context) or [])

    def stopped(self, actions: list) -> set[str]:
        """The nodes the ShutdownProcess events among ``actions`` target."""
        events = [a.event for a in actions
                  if isinstance(a, EmitEvent) and isinstance(a.event, ShutdownProcess)]
        return {n for n, node in self.nodes.items() for e in events if e.process_matcher(node)}


def _launch(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, **arguments: str
) -> Launched:
    # the params file goes into the launch's log directory (here the test's tmp dir), never /tmp
    monkeypatch.setattr(rig_launch.launch_config, "log_dir", str(tmp_path / "launch_log"))
    description = rig_launch.generate_launch_description()
    context = FakeContext(dict(arguments))
    for entity in description.entities:  # as DeclareLaunchArgument.execute: the default if not given
        if isinstance(entity, DeclareLaunchArgument):
            context.launch_configurations.setdefault(entity.name, entity.default_value)
    (opaque,) = [e for e in description.entities if isinstance(e, OpaqueFunction)]
    return Launched(opaque.function(context), context)


def _shutdowns(actions: list) -> list[Shutdown]:
    return [a.event for a in actions if isinstance(a, EmitEvent) and isinstance(a.event, Shutdown)]


def _logs(actions: list) -> list[str]:
    return [a.msg for a in actions if isinstance(a, LogInfo)]


def _console_scripts(package: str) -> dict[str, str]:
    script = REPO / "scripts" / "install_ament_data.py"
    spec = importlib.util.spec_from_file_location("install_ament_data", script)
    assert spec is not None and spec.loader is not None
    ament_data = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ament_data)
    return ament_data.console_scripts(ament_data.read_setup_kwargs(REPO / "src" / package))


# ---- the node set and parameters --------------------------------------------------------------------
