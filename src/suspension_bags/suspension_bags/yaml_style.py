"""YAML in yaml-cpp's block style, as rosbag2 writes metadata.yaml and the channels'
``offered_qos_profiles`` (sequences indented under their key)."""

from __future__ import annotations

import json
import re
from typing import Any

_PLAIN_SCALAR = re.compile(r"^[A-Za-z0-9_/.][A-Za-z0-9_/.\-]*$")
_YAML_SPECIAL = re.compile(
    r"^(?:~|null|true|false|yes|no|on|off|[-+]?(?:\d[\d_]*)?(?:\.\d*)?(?:e[-+]?\d+)?)$", re.IGNORECASE
)


def _yaml_scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN_SCALAR.match(text) and not _YAML_SPECIAL.match(text):
        return text
    return json.dumps(text)


def _yaml_lines(node: Any, indent: int) -> str:
    """Block-style YAML with sequences indented under their key, like yaml-cpp writes."""
    pad = " " * indent
    if isinstance(node, dict):
        if not node:
            return pad + "{}\n"
        out = []
        for key, value in node.items():
            if isinstance(value, dict) and value:
                out.append(f"{pad}{key}:\n" + _yaml_lines(value, indent + 2))
            elif isinstance(value, list) and value:
                out.append(f"{pad}{key}:\n" + _yaml_lines(value, indent + 2))
            elif isinstance(value, (dict, list)):
                out.append(f"{pad}{key}: {'{}' if isinstance(value, dict) else '[]'}\n")
            else:
                out.append(f"{pad}{key}: {_yaml_scalar(value)}\n")
        return "".join(out)
    if isinstance(node, list):
        out = []
        for item in node:
            if isinstance(item, (dict, list)) and item:
                body = _yaml_lines(item, indent + 2)
                out.append(pad + "- " + body[indent + 2 :])
            else:
                out.append(f"{pad}- {_yaml_scalar(item) if not isinstance(item, (dict, list)) else '[]'}\n")
        return "".join(out)
    return pad + _yaml_scalar(node) + "\n"
