"""YAML in yaml-cpp's block style, as rosbag2 writes metadata.yaml and the channels'
``offered_qos_profiles``: PyYAML's safe dumper with sequences indented under their key, ``~``
for null, double quotes where a string needs quoting, and no line folding."""

from __future__ import annotations

import re
from typing import Any

import yaml


class YamlCppDumper(yaml.SafeDumper):
    """A SafeDumper writing what yaml-cpp's emitter writes for rosbag2's nodes.

    PyYAML puts a block sequence at its key's column (``key:\\n- a``); yaml-cpp indents it
    (``key:\\n  - a``), and ``ros2 bag`` and rosbags read both, but the files stay comparable
    with the ones rosbag2 writes."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)

    def ignore_aliases(self, data: Any) -> bool:
        return True  # no anchors (&id001): yaml-cpp writes every node out, rosbag2 expects that

    def choose_scalar_style(self) -> str:
        # yaml-cpp quotes with double quotes; PyYAML would pick single quotes where it quotes.
        style = super().choose_scalar_style()
        return '"' if style == "'" else style


# Strings a YAML 1.2 reader (yaml-cpp, ruamel in rosbags) resolves as something else (1e9 a float,
# 0x1f an int) though PyYAML's YAML 1.1 resolver reads them as text: quoted, so custom_data and
# the other string values read back as strings everywhere.
_RESOLVES_ELSEWHERE = re.compile(
    r"^(?:~|null|true|false|yes|no|on|off|y|n|[-+]?\.?(?:inf|nan)|0x[0-9a-f]+|0o[0-7]+"
    r"|[-+]?(?:\d[\d_]*)?(?:\.\d*)?(?:e[-+]?\d+)?)$",
    re.IGNORECASE,
)


def _represent_str(dumper: yaml.SafeDumper, data: str) -> yaml.ScalarNode:
    style = '"' if _RESOLVES_ELSEWHERE.match(data) else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", data, style=style)


def _represent_none(dumper: yaml.SafeDumper, _data: None) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:null", "~")


YamlCppDumper.add_representer(type(None), _represent_none)
YamlCppDumper.add_representer(str, _represent_str)


def dump_yaml(node: Any) -> str:
    """Block-style YAML text of ``node`` (mappings keep their key order), ending in a newline."""
    return yaml.dump(
        node,
        Dumper=YamlCppDumper,
        default_flow_style=False,
        sort_keys=False,
        allow_unicode=True,
        width=1 << 30,  # never fold a long string (a verdict's reasons) over lines
    )
