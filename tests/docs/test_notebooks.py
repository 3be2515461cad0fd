"""The notebooks of ``docs/notebooks/`` run top to bottom (nbclient, a bounded time each).

Each is executed in a fresh kernel from a temporary working folder; a cell that raises fails
the test with the cell's error. The notebooks hold asserts of their own (the gradient's
values, the devices agreeing with the simulator). The outputs that matter are checked too: the
inline summary of a result and of a dataset, and the widget.
"""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel", reason="the notebooks need a Python kernel (ipykernel)")

NOTEBOOKS = Path(__file__).resolve().parents[2] / "docs" / "notebooks"
TIMEOUT_S = 120
"""The most one cell may take (the slowest notebook takes about a tenth of it here)."""


def _run(name: str, tmp_path: Path) -> nbformat.NotebookNode:
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    return nb


def _outputs(nb: nbformat.NotebookNode, mime: str) -> list[str]:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            data = o.get("data", {})
            if mime in data:
                out.append(data[mime] if isinstance(data[mime], str) else str(data[mime]))
    return out


def test_every_notebook_is_tested():
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == sorted(CASES)


def _first_program(nb):
    html = _outputs(nb, "text/html")
    assert any("SimulationResult" in h and "9" in h and "data:image/png" in h for h in html)
    widgets = _outputs(nb, "application/vnd.jupyter.widget-view+json")
    assert len(widgets) == 1  # result.show()


def _faults(nb):
    assert any("slot_error" in h for h in _outputs(nb, "text/html"))
    assert len(_outputs(nb, "application/vnd.jupyter.widget-view+json")) == 1
    assert len(_outputs(nb, "image/png")) >= 1  # the error over time


def _sweep(nb):
    html = _outputs(nb, "text/html")
    assert any("Dataset" in h and "loss" in h and "data:image/png" in h for h in html)


def _devices(nb):
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    assert "rounds" in text


CASES = {
    "first-program.ipynb": _first_program,
    "v-under-faults.ipynb": _faults,
    "sweep.ipynb": _sweep,
    "devices-loopback.ipynb": _devices,
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_notebook_runs(name, tmp_path):
    CASES[name](_run(name, tmp_path))
