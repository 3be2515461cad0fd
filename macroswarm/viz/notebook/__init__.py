"""Runs in Jupyter: HTML summaries (``_repr_html_``) and the viewer as an inline widget.

* :func:`result_html`, :func:`dataset_html`, :func:`report_html` — what
  ``SimulationResult``, a sweep's ``Dataset`` and a reproduction's ``Report`` show as the
  value of a cell: a table of facts and a small picture;
* :class:`RunWidget` — ``macroswarm view`` inline (the same page and controls), for a run
  folder, a result, or a run still in progress (the ``--live`` stream); ``result.show()``
  returns one. It needs ``anywidget`` (imported on first use).

Importing this package plugs the renderer and the widget into
:class:`~macroswarm.sim.SimulationResult` (its ``_repr_html_`` and ``show()`` look them up as
the class's ``html_renderer`` and ``widget_factory``: the sim layer imports nothing above it).
"""

from __future__ import annotations

from typing import Any

from ...sim.recording.result import SimulationResult
from .html import dataset_html, report_html, result_html

__all__ = ["RunWidget", "dataset_html", "report_html", "result_html", "show"]


def __getattr__(name: str) -> Any:
    if name == "RunWidget":  # anywidget only when the widget is asked for
        from .widget import RunWidget

        return RunWidget
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _widget_of_result(result: Any, **kwargs: Any) -> Any:
    from .widget import RunWidget

    return RunWidget.from_result(result, **kwargs)


SimulationResult.html_renderer = staticmethod(result_html)  # type: ignore[attr-defined]
SimulationResult.widget_factory = staticmethod(_widget_of_result)  # type: ignore[attr-defined]


def show(source: Any, **kwargs: Any) -> Any:
    """A :class:`RunWidget` for ``source``: a run folder (a path), a ``SimulationResult``, a
    :class:`~macroswarm.viz.viewer.LiveFeed` or an object with a ``feed`` (``LiveRun``).

    Args:
        source: what to show.
        **kwargs: ``colour`` (a field's name), and ``max_bytes`` (finished runs) or ``wait``
            (live runs); see :class:`RunWidget`.
    """
    from pathlib import Path

    from ..viewer.live import LiveFeed
    from .widget import RunWidget

    if isinstance(source, str | Path):
        return RunWidget.from_folder(source, **kwargs)
    if isinstance(source, LiveFeed) or hasattr(source, "feed"):
        return RunWidget.from_live(source, **kwargs)
    return RunWidget.from_result(source, **kwargs)
