"""The controller contract's constants (docs/controller_contract.md describes the interface).

Pure, no ROS: the version a controller says it speaks, and the topics it owns. The launcher's
``--controller external``, ``rig check-controller`` and the example external controller use them.
"""

from __future__ import annotations

from rig_runtime.rig_topics import CONTROLLER_COMMAND, CONTROLLER_COMMAND_SAMPLED, CONTROLLER_STATUS

# docs/controller_contract.md's version; bumped when a rule or a field's meaning changes. A
# controller may declare the version it speaks as the read-only string parameter below.
CONTRACT_VERSION = "1"
CONTRACT_VERSION_PARAMETER = "controller_contract"
# the name `rig graph run --controller` takes for a controller the rig does not start
EXTERNAL_CONTROLLER = "external"
# what a controller publishes (the status and the sampled copy are optional)
CONTROLLER_TOPICS = (CONTROLLER_COMMAND, CONTROLLER_STATUS, CONTROLLER_COMMAND_SAMPLED)
