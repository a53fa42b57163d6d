"""Draw what the Foxglove layout's panels show, from what a viewer receives: a preview image for
docs/live_view.md made by the project (not a screenshot of the Foxglove app, which needs its web
or desktop app and a display).

    .venv/bin/python scripts/view_preview.py bags/paper_case4_adaptive_high/adaptive_ii \
        docs/foxglove/rig_layout_preview.png

Runs ``rig view BAG`` on a free port, receives its messages with the Foxglove-protocol client of
the tests (tests/helpers/foxglove_client.py), decodes them from the advertised schemas (mcap-ros2) and
plots the six panels of docs/foxglove/rig_layout.json (the same paths, read from the layout
file) over the receive time, as Foxglove's Plot panels do.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from foxglove_client import FoxgloveClient  # noqa: E402

LAYOUT = REPO / "docs" / "foxglove" / "rig_layout.json"


def panels(node: Any) -> list[dict[str, Any]]:
    if isinstance(node, dict):
        if node.get("panelType") == "Plot":
            return [node]
        return [p for v in node.values() for p in panels(v)]
    if isinstance(node, list):
        return [p for v in node for p in panels(v)]
    return []


def main(bag: str, out: str, max_rate_hz: float = 1000.0, rate: float = 4.0) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots = panels(json.loads(LAYOUT.read_text()))
    topics = sorted({s["value"].split(".", 1)[0] for p in plots for s in p["config"]["paths"]})
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with FoxgloveClient(port, topics) as client:
        done = subprocess.run([sys.executable, "-m", "suspension_rig.cli", "view", bag, "--port", str(port),
                               "--rate", str(rate), "--max-rate-hz", str(max_rate_hz)],
                              capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        print(done.stderr, file=sys.stderr)
        return 1
    received = client.received
    data: dict[str, list[tuple[float, Any]]] = {}
    for topic in topics:
        if topic == "/view/reference":
            data[topic] = [(t / 1e9, json.loads(raw)) for t, raw in received.messages.get(topic, [])]
        else:
            data[topic] = [(t / 1e9, m) for t, m in received.decoded(topic)]
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for ax, panel in zip(axes.ravel(), plots):
        cfg = panel["config"]
        right = None
        for series in cfg["paths"]:
            topic, field = series["value"].split(".", 1)
            points = data.get(topic, [])
            t = [p[0] for p in points]
            y = [p[1][field] if isinstance(p[1], dict) else getattr(p[1], field) for p in points]
            target = ax
            if series.get("yAxisId"):
                right = right or ax.twinx()
                target = right
                right.set_ylabel(cfg["secondaryAxes"][0]["label"])
            style = {"dotted": ":", "dashed": "--"}.get(series.get("lineStyle", ""), "-")
            target.plot(t, y, style, color=series.get("color"), label=series.get("label"),
                        linewidth=series.get("lineSize", 1.4),
                        drawstyle="steps-post" if series.get("lineInterpolation") == "step" else "default")
        ax.set_title(panel["title"], fontsize=10)
        ax.set_ylabel(cfg.get("yAxisLabel", ""))
        ax.grid(True, alpha=0.3)
        handles = ax.get_legend_handles_labels()
        if right is not None:
            extra = right.get_legend_handles_labels()
            handles = (handles[0] + extra[0], handles[1] + extra[1])
        ax.legend(*handles, fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s] (sim time, the message's log time)")
    counts = ", ".join(f"{t} {len(v)}" for t, v in sorted(data.items()))
    fig.suptitle(f"rig view {Path(bag).relative_to(REPO) if Path(bag).is_absolute() else bag}: the layout's "
                 f"panels drawn from the messages a Foxglove client received\n({counts}; decimation "
                 f"{max_rate_hz:g} Hz) - a matplotlib rendering, not a Foxglove screenshot", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(f"wrote {out} ({counts})")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print("usage: view_preview.py BAG OUT.png", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
