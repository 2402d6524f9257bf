"""The API reference, generated from the docstrings with pdoc, builds (issue 16).

``docs/api.md`` gives the command; this test runs the same build into a temporary
folder so that a docstring or an import that breaks it fails the suite. The pages are
the public packages (``carpus`` and its subpackages, plus the spec, model and errors
modules); numpydoc sections are rendered (``docformat="numpy"``). Measured: 19 pages,
about 11 s of CPU.

Known and listed, not failed: pdoc cannot evaluate annotations that name ``Any`` only
under ``TYPE_CHECKING`` (``carpus.muscles.fiber_dynamics``'s ``equilibrium_curves``); it
prints them as written. Names that a package re-exports lazily (a module
``__getattr__``) are not seen by pdoc; they are listed, and left out of the check that
every ``carpus.__all__`` name has an entry.
"""

from __future__ import annotations

import re
import warnings

import pytest

import carpus

pdoc = pytest.importorskip("pdoc", reason="pdoc (test extra) builds the API reference")

#: The modules given to pdoc; their subpackages follow from each package's ``__all__``.
API_MODULES = ("carpus", "carpus.geometry", "carpus.models", "carpus.emg.hdemg", "carpus.spec",
               "carpus.model", "carpus.errors", "carpus.status")
#: pdoc warnings accepted (regex): annotations it cannot evaluate are shown as written.
TOLERATED = (r"^Error parsing type annotation .* Import of \w+ failed",)


def _lazy(message: str) -> bool:
    """pdoc's "Found 'X' in M.__all__, but it does not resolve" for a name that does
    resolve at run time (a lazy module ``__getattr__`` re-export): listed, not failed."""
    import importlib

    m = re.match(r"^Found '(\w+)' in ([\w.]+)\.__all__, but it does not resolve", message)
    if not m:
        return False
    try:
        getattr(importlib.import_module(m.group(2)), m.group(1))
    except (AttributeError, ImportError):
        return False
    return True


@pytest.fixture(scope="module")
def api_dir(tmp_path_factory):
    import pdoc.render

    out = tmp_path_factory.mktemp("api")
    pdoc.render.configure(docformat="numpy", show_source=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*API_MODULES, output_directory=out)
    messages = sorted({str(w.message) for w in caught})
    bad = [m for m in messages if not any(re.search(t, m) for t in TOLERATED) and not _lazy(m)]
    assert not bad, "pdoc could not build the API reference cleanly:\n" + "\n".join(bad)
    return out, messages


def test_every_public_package_has_a_page(api_dir):
    out, messages = api_dir
    pages = {p.relative_to(out).as_posix() for p in out.rglob("*.html")}
    for name in ("carpus", "carpus/geometry", "carpus/muscles", "carpus/activation", "carpus/dynamics",
                 "carpus/optimization", "carpus/emg", "carpus/emg/hdemg", "carpus/io", "carpus/study",
                 "carpus/plot", "carpus/models", "carpus/spec", "carpus/model", "carpus/errors"):
        assert f"{name}.html" in pages, name
    print(f"\n{len(pages)} API pages; tolerated pdoc notes: {len(messages)}")


def test_the_top_level_api_is_documented_with_numpydoc_sections(api_dir):
    import types

    out, messages = api_dir
    html = (out / "carpus.html").read_text(encoding="utf-8")
    lazy = {re.match(r"^Found '(\w+)'", m).group(1) for m in messages if _lazy(m)}  # type: ignore[union-attr]
    names = [n for n in carpus.__all__ if not isinstance(getattr(carpus, n), types.ModuleType) and n not in lazy]
    missing = [n for n in names if f'id="{n}"' not in html]
    assert len(names) > 20 and not missing, f"carpus.__all__ names without an entry: {missing}"
    subpackages = [n for n in carpus.__all__ if isinstance(getattr(carpus, n), types.ModuleType)]
    assert all(f'href="carpus/{n}.html"' in html for n in subpackages), subpackages
    # numpydoc "Parameters" / "Returns" rendered as sections, not left as underlined text
    assert html.count("<h6 id=\"parameters\">Parameters</h6>") >= 5
    assert "----------" not in html
    model = (out / "carpus" / "model.html").read_text(encoding="utf-8")
    assert "Model" in model and "coordinate_range" in model
