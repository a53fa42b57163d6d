"""Declarative ROS-parameter tables for the rig's nodes (pure Python, no rclpy).

A node declares its parameters from a tuple of ``ParamSpec`` (``parameter_schema.spec``, the one
parameter schema); the scenario loader validates and type-coerces scenario files against the same
tables (``spec_table``, ``check_values``), and docs/parameters.md is generated from them. Keeping
one table per node means a parameter's name, default, unit and range live in one place; the rows
several nodes share are declared once in ``common_parameters``.

It lives in ``rig_runtime``, the package every node package depends on; the plant's model table
(one parameter per ``PlantParameters`` field) is ``quarter_car_plant.model_parameter_specs``.
"""

from __future__ import annotations

import json
import math
import numbers
import signal
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

from parameter_schema.spec import ParamSpec, ParamValue


class NodeConfigError(ValueError):
    """A node's parameters are invalid: the node prints this one line and exits 2."""


def spec_table(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """name -> spec; duplicate names are a programming error."""
    table: dict[str, ParamSpec] = {}
    for spec in specs:
        if spec.name in table:
            raise ValueError(f"parameter {spec.name} declared twice")
        table[spec.name] = spec
    return table


def check_values(
    specs: Mapping[str, ParamSpec], values: Mapping[str, Any], node: str
) -> dict[str, ParamValue]:
    """Validate a node's parameter mapping; unknown names are an error listing the known ones.

    ``use_sim_time`` is accepted for every node (rclpy declares it).
    """
    checked: dict[str, ParamValue] = {}
    for name, value in values.items():
        if name == "use_sim_time":
            if not isinstance(value, bool):
                raise ValueError(f"{node}: use_sim_time must be true or false, got {value!r}")
            checked[name] = value
            continue
        spec = specs.get(name)
        if spec is None:
            known = ", ".join(sorted(specs))
            raise ValueError(f"{node} has no parameter {name!r}; known: {known}")
        try:
            checked[name] = spec.check(value)
        except ValueError as exc:
            raise ValueError(f"{node}: {exc}") from None
    return checked


def names(specs: Sequence[ParamSpec]) -> list[str]:
    return [s.name for s in specs]


# --- parameters on a command line: ``--ros-args -p name:=value`` ---


def ros_value(value: Any) -> str:
    """``value`` as the text after ``name:=`` that rcl reads back as the same ROS type.

    rcl reads the text as YAML, so the type is in the spelling: a float keeps its point or
    exponent (``1`` would be an integer, which a double parameter rejects); a string is
    double-quoted (JSON's escapes are YAML's), so "1.5", "true", "" or "/a:=/b" stay strings; a
    bool is true/false; an array is a flow list of one item type (ROS arrays hold one type: ints
    among floats are written as floats). ``ValueError`` for an empty array (it has no ROS type on
    a command line: leave the parameter out), ``TypeError`` for anything else.
    """
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError("an empty list has no ROS type on the command line: leave the parameter out")
        if all(isinstance(v, bool) for v in value):
            kind: type = bool
        elif all(isinstance(v, numbers.Integral) and not isinstance(v, bool) for v in value):
            kind = int
        elif all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
            kind = float
        elif all(isinstance(v, str) for v in value):
            kind = str
        else:
            raise TypeError(f"a ROS array holds one type (bools, ints, floats or strings), "
                            f"got {list(value)!r}")
        return "[" + ", ".join(_scalar_text(kind(v)) for v in value) + "]"
    return _scalar_text(value)


def _scalar_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        number = float(value)
        if math.isnan(number):
            return ".nan"
        if math.isinf(number):
            return ".inf" if number > 0 else "-.inf"
        return repr(number)  # a finite float's repr always has a "." or an "e"
    if isinstance(value, str):
        return json.dumps(value)
    raise TypeError(f"cannot pass a {type(value).__name__} as a ROS parameter: {value!r}")


def ros_arguments(parameters: Mapping[str, Any]) -> list[str]:
    """``parameters`` as ``-p name:=value`` arguments (``ros_value``; the errors name the parameter)."""
    args: list[str] = []
    for name, value in parameters.items():
        try:
            text = ros_value(value)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"parameter {name}: {exc}") from None
        args += ["-p", f"{name}:={text}"]
    return args


# Every rig process prints all its threads' Python stacks to stderr (its log) on this signal
# (ros_runtime.start_rclpy); the launcher sends it to a node that does not stop on SIGINT.
STACK_DUMP_SIGNAL = signal.SIGUSR1

# --- process tuning of a node (scheduling, CPUs, garbage collector), set per process ---
# It is read from the environment, not from ROS parameters, because it must be applied before
# rclpy.init: the DDS threads created there inherit the scheduling policy of the main thread.
PROCESS_TUNING_VARIABLE = "RIG_PROCESS_TUNING"
FIFO_PRIORITY_RANGE = (1, 99)
NICE_RANGE = (-20, 19)


@dataclass(frozen=True)
class ProcessTuning:
    """What a node process asks of the OS scheduler; None = leave it alone.

    Text form (``RIG_PROCESS_TUNING``, the launcher's ``scheduling`` option): comma-separated
    items ``fifo=P`` (SCHED_FIFO priority 1..99), ``nice=N`` (-20..19; below the current value
    needs privileges), ``sched=idle`` (SCHED_IDLE: the process runs only on CPU time no other
    process wants, and any other process that wakes takes the CPU from it at once; no privileges
    needed), ``cpus=0+1`` or ``cpus=0-1`` (CPU affinity). Applied once the node is built (its
    DDS threads exist): ``dds=P`` (the process's other threads, the middleware's, on SCHED_FIFO P,
    the Python thread keeping ``fifo``) and ``gc=freeze`` (``gc.freeze()`` after start-up: the
    objects made until then are never scanned again by the collector). ``wait=set``: the plant and
    the controller take the loop's messages from a reused wait set instead of the executor's
    ``spin_once`` (``ros_runtime.LoopWaiter``; the executor still serves the rest, between steps).
    """

    fifo_priority: int | None = None
    nice: int | None = None
    cpus: tuple[int, ...] | None = None
    idle: bool = False
    dds_fifo_priority: int | None = None
    gc_freeze: bool = False
    wait_set: bool = False

    @property
    def empty(self) -> bool:
        return self == ProcessTuning()

    def text(self) -> str:
        """The text form, parsed back by ``parse``."""
        items = []
        if self.fifo_priority is not None:
            items.append(f"fifo={self.fifo_priority}")
        if self.nice is not None:
            items.append(f"nice={self.nice}")
        if self.idle:
            items.append("sched=idle")
        if self.cpus is not None:
            items.append("cpus=" + "+".join(str(c) for c in self.cpus))
        if self.dds_fifo_priority is not None:
            items.append(f"dds={self.dds_fifo_priority}")
        if self.gc_freeze:
            items.append("gc=freeze")
        if self.wait_set:
            items.append("wait=set")
        return ",".join(items)

    @classmethod
    def parse(cls, text: str | None) -> "ProcessTuning":
        """``ValueError`` naming the bad item; an empty or None text is no tuning."""
        fields: dict[str, Any] = {}
        for item in (text or "").split(","):
            item = item.strip()
            if not item:
                continue
            key, sep, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not sep or not value:
                raise ValueError(f"process tuning item {item!r} is not key=value")
            if key in fields:
                raise ValueError(f"process tuning item {key} given twice")
            if key == "fifo":
                fields["fifo_priority"] = _int_in(key, value, FIFO_PRIORITY_RANGE)
            elif key == "nice":
                fields["nice"] = _int_in(key, value, NICE_RANGE)
            elif key == "cpus":
                fields["cpus"] = _cpu_list(value)
            elif key == "sched":
                if value != "idle":
                    raise ValueError(f"process tuning sched must be idle (SCHED_IDLE), got {value!r}")
                fields["idle"] = True
            elif key == "dds":
                fields["dds_fifo_priority"] = _int_in(key, value, FIFO_PRIORITY_RANGE)
            elif key == "wait":
                if value != "set":
                    raise ValueError(f"process tuning wait must be set (a reused wait set), got {value!r}")
                fields["wait_set"] = True
            elif key == "gc":
                if value != "freeze":
                    raise ValueError(f"process tuning gc must be freeze (gc.freeze() after start-up), "
                                     f"got {value!r}")
                fields["gc_freeze"] = True
            else:
                raise ValueError(f"unknown process tuning item {key!r}; known: fifo, nice, sched, cpus, "
                                 "dds, gc, wait")
        if "fifo_priority" in fields and "nice" in fields:
            raise ValueError("process tuning: fifo and nice exclude each other (nice is for SCHED_OTHER)")
        if "idle" in fields and ("fifo_priority" in fields or "nice" in fields):
            raise ValueError("process tuning: sched=idle excludes fifo and nice (SCHED_IDLE has no priority)")
        return cls(**fields)


def _int_in(key: str, value: str, bounds: tuple[int, int]) -> int:
    try:
        number = int(value)
    except ValueError:
        raise ValueError(f"process tuning {key} must be an integer, got {value!r}") from None
    if not bounds[0] <= number <= bounds[1]:
        raise ValueError(f"process tuning {key} must be in {bounds[0]}..{bounds[1]}, got {number}")
    return number


def _cpu_list(value: str) -> tuple[int, ...]:
    cpus: set[int] = set()
    for part in value.split("+"):
        low, dash, high = part.strip().partition("-")
        try:
            first, last = int(low), int(high) if dash else int(low)
        except ValueError:
            raise ValueError(f"process tuning cpus must be like 1, 0-1 or 0+2, got {value!r}") from None
        if first < 0 or last < first:
            raise ValueError(f"process tuning cpus: bad range {part!r}")
        cpus.update(range(first, last + 1))
    return tuple(sorted(cpus))


# the line a node prints before its DDS teardown, with the exit code it means (launcher protocol)
TEARDOWN_MARK = "rig node finished; tearing down with exit code"


# the line a node prints at its exit with what it sent per topic (launcher protocol: the bag's
# completeness check): ``RIG sent {"/topic": {"count": N, "first_ns": t0, "last_ns": t1}, ...}``
SENT_MARK = "RIG sent"
# [s] in all, for a lagging recorder to acknowledge a run's messages before the plant's verdict (the
# plant waits this long only while the recorder is what lags; the launcher allows for it in its
# default wall timeout): docs/reliability.md, "A recorder under load"
RECORDER_FLUSH_LIMIT = 60.0


# the line a node prints at its exit with what it took during the run from publishers that say
# nothing at their exit (an external controller's commands), same form as SENT_MARK: what a
# complete bag must hold of a topic no rig node sent
HEARD_MARK = "RIG heard"


def declared_sent(log_text: str, mark: str = SENT_MARK) -> dict[str, dict[str, Any]] | None:
    """What a node said it sent per topic (its last ``SENT_MARK`` line; ``HEARD_MARK``: what it
    heard), None if it did not say."""
    lines = [line for line in log_text.splitlines() if line.startswith(mark + " ")]
    if not lines:
        return None
    try:
        record = json.loads(lines[-1][len(mark) + 1:])
    except ValueError:
        return None
    return {str(k): dict(v) for k, v in record.items() if isinstance(v, dict)} if isinstance(record, dict) \
        else None


def declared_exit_code(log_text: str) -> int | None:
    """The exit code a node declared before its teardown (``TEARDOWN_MARK``), None if it did not."""
    codes = [line.split(TEARDOWN_MARK, 1)[1].strip()
             for line in log_text.splitlines() if TEARDOWN_MARK in line]
    try:
        return int(codes[-1]) if codes else None
    except ValueError:
        return None
