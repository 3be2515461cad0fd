"""A reproduction's result as an object: :class:`Report` reads ``OUT/report.json``.

``Report.load("runs/repro")`` (the folder ``macroswarm reproduce`` wrote) gives the header and
the claims; in Jupyter it shows itself as a table of claims (verdict, measured, why) with the
count of verdicts drawn as bars (:func:`macroswarm.viz.notebook.report_html`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

FILE = "report.json"


@dataclass(frozen=True)
class Report:
    """A reproduction's ``report.json``.

    Attributes:
        folder: the reproduction's folder.
        header: what ran (preset, command, studies, wall time, version), as strings.
        claims: one dict per claim: ``id``, ``family``, ``paper``, ``metric``, ``studies``,
            ``cells``, ``values`` (cell → per-seed values), ``measured``, ``verdict``,
            ``why``, ``attribution``.
    """

    folder: Path
    header: dict[str, str]
    claims: list[dict[str, Any]]

    @classmethod
    def load(cls, folder: str | Path) -> Report:
        """Read ``folder/report.json``.

        Raises:
            FileNotFoundError: the folder holds no ``report.json`` (not a reproduction, or
                one still running).
            ValueError: the file is not a report (corrupt, or another JSON).
        """
        path = Path(folder) / FILE
        if not path.is_file():
            raise FileNotFoundError(f"{str(path)!r} does not exist: not a finished reproduction")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as e:
            raise ValueError(f"{str(path)!r} is not valid JSON ({e})") from None
        if not isinstance(data, dict) or not isinstance(data.get("claims"), list):
            raise ValueError(f"{str(path)!r} is not a reproduction report (no claims list)")
        return cls(Path(folder), dict(data.get("header", {})), list(data["claims"]))

    def verdicts(self) -> dict[str, str]:
        """Claim id → verdict."""
        return {str(c.get("id")): str(c.get("verdict", "")) for c in self.claims}

    def _repr_html_(self) -> str:
        from ...viz.notebook import report_html

        data = {"header": self.header, "claims": self.claims}
        return report_html(data, title=f"Reproduction: {self.folder}")


__all__ = ["Report"]
