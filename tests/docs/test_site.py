"""The documentation site builds strictly, with its generated parts complete.

``mkdocs build --strict`` (the ``.ci/run`` line) into a temporary folder: no broken link, no
missing reference, no block without a picture. Then the generated parts are checked against
the code: a reference page per public module, a catalogue entry (signature, paper name,
picture) per block, the notebooks rendered.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs", reason="the site needs mkdocs (the [docs] extra)")
pytest.importorskip("mkdocstrings", reason="the site needs mkdocstrings")
pytest.importorskip("mkdocs_jupyter", reason="the site needs mkdocs-jupyter")

ROOT = Path(__file__).resolve().parents[2]


def _hook(name: str):
    spec = importlib.util.spec_from_file_location(
        f"site_{name}", ROOT / "docs" / "hooks" / f"{name}.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "-d", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=480)
    assert r.returncode == 0, f"mkdocs build --strict failed:\n{r.stdout}\n{r.stderr}"
    return out


def test_every_public_module_has_a_reference_page(site):
    mods = _hook("reference").modules(ROOT / "macroswarm")
    assert "macroswarm.sim" in mods and "macroswarm.viz.notebook" in mods
    assert not [m for m in mods if any(p.startswith("_") for p in m.split("."))]
    missing = [m for m in mods if not (site / "reference" / m / "index.html").is_file()]
    assert not missing, missing
    page = (site / "reference" / "macroswarm.swarm.movement" / "index.html").read_text()
    assert 'id="macroswarm.swarm.movement.go_to"' in page  # rendered from the docstring
    assert "Velocity field" in page


def test_every_block_is_in_the_catalogue_with_its_picture(site):
    blocks = _hook("catalogue").blocks()
    html = (site / "catalogue" / "index.html").read_text()
    functions = [b for b in blocks if b.kind == "function"]
    assert len(functions) > 60
    for b in functions:
        assert f"img/blocks/{b.name}.png" in html, b.name
        assert (site / "img" / "blocks" / f"{b.name}.png").is_file(), b.name
    assert "goTo" in html and "fastGradient" in html  # the paper's / ScaFi's names


def test_the_notebooks_and_guides_are_pages(site):
    for name in ("first-program", "v-under-faults", "sweep", "devices-loopback"):
        assert (site / "notebooks" / name / "index.html").is_file(), name
    for page in ("getting-started", "concepts", "tutorial", "howto", "runtime", "reproduction"):
        assert (site / page / "index.html").is_file(), page
    assert (site / "search" / "search_index.json").is_file()


def test_the_block_pictures_stay_small():
    total = sum(p.stat().st_size for p in (ROOT / "docs" / "img" / "blocks").glob("*.png"))
    assert total < 3 * 2**20, f"docs/img/blocks holds {total / 2**20:.1f} MB"


def test_paper_names_are_read_from_the_docstrings():
    cat = _hook("catalogue")
    assert cat.paper_name("Head to a point (MacroSwarm ``goTo``).") == "goTo"
    assert cat.paper_name("Collect-cast (ScaFi ``C``): aggregate") == "C"
    assert cat.paper_name("Every neighbour (``OneHopNeighbourhood``).") == "OneHopNeighbourhood"
    assert cat.paper_name("The hop metric: 1 to every neighbour.") is None
    doc = "Summary.\n\nArgs:\n    x: metres.\nReturns:\n    ``(B, N)`` m.\n\nExample:\n    >>> f()"
    assert cat.sections(doc) == {"Args": "x: metres.", "Returns": "``(B, N)`` m."}


def test_every_block_has_a_demo():
    r = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "make_blocks.py"), "--check"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
