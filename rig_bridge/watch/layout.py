"""The Foxglove layout shipped with the project (``docs/foxglove/rig-test.json``), built with
``foxglove-sdk``'s own layout types from the rig log's topics (one definition of the names):

- the hysteresis loop, measured ``Fx`` and the twin's ``Fx_total`` against the measured ``ux``;
- ``Fx``, ``ux`` (with the setpoint) and ``W`` against time;
- the twin's friction coefficient ``mu`` against the measured velocity ``vx``;
- the events (:data:`~bearing_model.io.rig_log.EVENT_TOPIC`): their kinds along the time axis,
  and the latest one in full;
- the position in the protocol: the latest setpoint (``seq``, ``t``, ``mode``, ``cycle``).

Every topic it names is one that every rig log holds (a replay's and a hybrid test's: the test
``test_layout_topics_are_in_every_log`` checks both) and that the live server serves, so the
layout works on a saved log as on a live run. The live-only topics (``foxglove.Log`` on
:data:`~rig_bridge.watch.live.LOG_TOPIC`, the progress on
:data:`~rig_bridge.watch.live.STATUS_TOPIC`) are for a layout of the user's own.

Series of an XY plot pair the y path's messages with the x path's one by one; the live stream
(and the log) carry the measurement and the prediction of the same ticks, so the twin's points
sit at the measured displacement of their tick. Units are the schemas' (SI: m, m/s, N).

``python -m rig_bridge.watch.layout`` prints the layout (the shipped file is that output).
"""

from __future__ import annotations

import json
from typing import Any

from bearing_model.io.rig_log import (
    EVENT_TOPIC,
    MEASUREMENT_TOPIC,
    PREDICTION_TOPIC,
    SETPOINT_TOPIC,
)

MEAS, TWIN = "#1f77b4", "#d62728"


def _path(topic: str, field: str) -> str:
    return f"{topic}.{field}"


def rig_test_layout() -> dict[str, Any]:
    """The layout as a JSON value (Foxglove layout format, version 1)."""
    import foxglove.layouts as fl

    def series(topic: str, field: str, label: str, color: str, x: str | None = None,
               dashed: bool = False) -> Any:
        return fl.PlotSeries(value=_path(topic, field), label=label, color=color,
                             enabled=True, x_value_path=x, line_size=1.5,
                             line_style="dashed" if dashed else None)

    def time_plot(title: str, ylabel: str, *paths: Any) -> Any:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=list(paths), x_axis_val="timestamp", y_axis_label=ylabel,
            x_axis_label="time [s]", show_legend=True, legend_display="floating",
            time_window_mode="sliding", following_view_width=30.0))

    ux = _path(MEASUREMENT_TOPIC, "ux")
    vx = _path(MEASUREMENT_TOPIC, "vx")
    hysteresis = fl.PlotPanel(title="Hysteresis: Fx against ux", config=fl.PlotConfig(
        paths=[series(MEASUREMENT_TOPIC, "Fx", "measured Fx [N]", MEAS, ux),
               series(PREDICTION_TOPIC, "Fx_total", "twin Fx (with rig effects) [N]", TWIN, ux,
                      dashed=True)],
        x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=ux, enabled=True),
        x_axis_label="ux [m]", y_axis_label="Fx [N]", show_legend=True,
        legend_display="floating", time_range="all"))
    force = time_plot("Force against time", "Fx [N]",
                      series(MEASUREMENT_TOPIC, "Fx", "measured", MEAS),
                      series(PREDICTION_TOPIC, "Fx_total", "twin", TWIN, dashed=True))
    disp = time_plot("Displacement against time", "ux [m]",
                     series(MEASUREMENT_TOPIC, "ux", "measured", MEAS),
                     series(SETPOINT_TOPIC, "ux", "setpoint", "#7f7f7f", dashed=True))
    load = time_plot("Vertical load against time", "W [N] (compression +)",
                     series(MEASUREMENT_TOPIC, "W", "measured", "#2ca02c"))
    friction = fl.PlotPanel(title="Friction against velocity", config=fl.PlotConfig(
        paths=[series(PREDICTION_TOPIC, "mu", "twin mu [-]", TWIN, vx)],
        x_axis_val="custom", x_axis_path=fl.PlotXAxisPath(value=vx, enabled=True),
        x_axis_label="vx [m/s]", y_axis_label="mu [-]", show_legend=True, time_range="all"))
    events = fl.StateTransitionsPanel(title="Events by kind", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=_path(EVENT_TOPIC, "kind"), label="event",
                                         enabled=True)],
        show_points=True, x_axis_label="time [s]"))
    last_event = fl.RawMessagesPanel(title="Latest event", config=fl.RawMessagesConfig(
        topic_path=EVENT_TOPIC, font_size=14, expansion="all"))
    status = fl.RawMessagesPanel(title="Position in the protocol (latest setpoint)",
                                 config=fl.RawMessagesConfig(topic_path=SETPOINT_TOPIC,
                                                             font_size=14, expansion="all"))

    def row(*items: tuple[float, Any]) -> Any:
        return fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=p, content=c) for p, c in items])

    def column(*items: tuple[float, Any]) -> Any:
        return fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=p, content=c) for p, c in items])

    layout = fl.Layout(content=row(
        (1.2, column((2, hysteresis), (0.6, events), (0.6, last_event))),
        (1.8, column((1, row((1, force), (1, disp))), (1, row((1, load), (1, friction))),
                     (0.6, status)))))
    return json.loads(layout.to_json())


def field_paths(layout: Any) -> list[str]:
    """Every message path (``/topic.field``) and topic a layout names."""
    out: list[str] = []

    def walk(v: Any, key: str = "") -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, k)
        elif isinstance(v, list):
            for x in v:
                walk(x, key)
        elif isinstance(v, str) and key in ("value", "xValuePath", "topicPath", "topicToRender"):
            out.append(v)

    walk(layout)
    return out


def main() -> None:
    print(json.dumps(rig_test_layout(), indent=2))


if __name__ == "__main__":
    main()


__all__ = ["field_paths", "rig_test_layout"]
