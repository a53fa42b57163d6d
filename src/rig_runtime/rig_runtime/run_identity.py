"""Which run a message belongs to: one rig per graph, even when two share a ROS_DOMAIN_ID.

Pure logic, no ROS. Every rig message carries ``run_id``. The launcher gives all nodes of a run
the same id; a node started by hand with an empty ``run_id`` follows the first run it hears from
(the plant, which makes one up when it has none, is the source). A message of any other run is
foreign traffic: a second rig on the same domain, which would otherwise consume this rig's states
and commands in silence. The node then says so and fails (``FOREIGN_TRAFFIC_EXIT``).
"""

from __future__ import annotations

import secrets

FOREIGN_TRAFFIC_EXIT = 5  # exit code of a node that saw another run's messages


def new_run_id() -> str:
    """A short random id (48 bits): two rigs started by hand never pick the same one."""
    return "run-" + secrets.token_hex(6)  # never read as a number from a params file


class RunIdentity:
    """The run a node belongs to, and the check of every message it receives."""

    def __init__(self, run_id: str = "") -> None:
        self.run_id = run_id
        self.foreign = 0  # messages of another run seen
        self.first_foreign = ""  # the first such run id

    def check(self, received: str, what: str) -> str:
        """"" if ``received`` is this run (adopting it when the node has none yet), else the reason.

        An empty ``received`` is accepted: only a publisher outside the rig (a hand-made test
        publisher, a timer-driven road started without a run_id) sends none, and every node a
        launcher starts has one, so two launched rigs always tell each other apart.
        """
        if not received:
            return ""
        if not self.run_id:
            self.run_id = received
            return ""
        if received == self.run_id:
            return ""
        self.foreign += 1
        if not self.first_foreign:
            self.first_foreign = received
        return (
            f"foreign traffic: {what} of run {received} while this node belongs to run "
            f"{self.run_id}; is another rig running on this ROS_DOMAIN_ID?"
        )
