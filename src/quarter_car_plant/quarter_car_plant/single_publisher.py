"""One publisher per input of the plant: the node the run started with, and nobody else.

Pure logic, no ROS. The plant integrates what arrives on /controller/command and /road; the
``run_id`` check keeps out another rig's messages, but a process on the same domain that read
the run's id (anyone can: DDS has no access control in the PyPI wheels) could still publish
commands that look like the controller's. ``SinglePublisher`` holds the number of publishers an
input had when the run started (one) and compares the ROS graph's count with it before every
message is used (``admit``) and every few steps (``observe_graph``, for a publisher that has not
sent anything yet). DDS matches a new writer with the plant's reader on discovery, when the
graph learns of it too, so its first message finds it counted.

rclpy's EventsExecutor hands a subscription callback no message info (no writer GID, no
sequence number), so once a second publisher exists the plant cannot tell, message by message,
which one is the run's: it trusts neither. The input is then *cut off* for the rest of the run
(the plant applies the safe command, or holds the road), every message that arrives on it is
counted and never reaches the integrator, and the run is invalid with the reason (which topic,
which node, from which step).
"""

from __future__ import annotations

from collections.abc import Sequence


class SinglePublisher:
    """The publisher an input topic started the run with; a second one cuts the input off."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.publishers: tuple[str, ...] = ()  # node names at the start (one)
        self.cut_off = False
        self.cut_off_at: int | None = None  # the first step without this input
        self.refused = 0  # messages never used: they arrived with, or after, a second publisher
        self._count = 0  # publishers counted at the cut-off
        self._newcomers: tuple[str, ...] = ()  # their nodes, once the graph names them

    def start(self, publishers: Sequence[str]) -> str:
        """Record the publishers at the start; "" if there is at most one, else the reason. With
        none yet (a plant started by hand that does not wait for its peers), the first one the
        graph shows becomes the run's."""
        self.publishers = tuple(publishers)
        if len(self.publishers) <= 1:
            return ""
        return (f"foreign traffic: {len(self.publishers)} publishers on {self.topic} at the start "
                f"({', '.join(self.publishers)}); a run takes it from one node only")

    def admit(self, publishers: int, step: int, names: Sequence[str] = ()) -> bool:
        """Whether a message that arrived while the graph counts ``publishers`` may be used at
        ``step`` (``names``: the publishers' nodes, for the reason; only read when it is not)."""
        self.observe_graph(publishers, step, names)
        if self.cut_off:
            self.refused += 1
            return False
        return True

    def observe_graph(self, publishers: int, step: int, names: Sequence[str] = ()) -> bool:
        """Count the topic's publishers at ``step``; True when this cut the input off."""
        if self.cut_off or publishers <= max(1, len(self.publishers)):
            if not self.publishers and publishers == 1:
                self.publishers = tuple(names[:1]) or ("the first publisher",)
            return False
        self.cut_off, self.cut_off_at, self._count = True, step, publishers
        self.name_newcomers(names)
        return True

    def name_newcomers(self, names: Sequence[str]) -> None:
        """The nodes publishing besides the run's one, when the graph knows their names (it counts a
        publisher as soon as DDS discovers it, and names its node a little later)."""
        known = [n for n in names if n not in self.publishers and "_UNKNOWN_" not in n]
        if known:
            self._newcomers = tuple(known)

    @property
    def reason(self) -> str:
        """Why the input was cut off (which topic, which nodes, from which step); "" while it is not."""
        if not self.cut_off:
            return ""
        new = ", ".join(self._newcomers) or "a node not yet named in the ROS graph"
        return (f"foreign traffic: a second publisher on {self.topic} from step {self.cut_off_at} "
                f"({self._count} publishers in the ROS graph, new: {new}; the run started with "
                f"{', '.join(self.publishers)}); no message on {self.topic} was used after it")
