"""The package's public names: every subpackage the README names is reachable from ``carpus``."""

from __future__ import annotations

import subprocess
import sys

import pytest

import carpus


@pytest.mark.parametrize("name", ["emg", "study", "plot", "models", "geometry", "dynamics",
                                  "optimization", "io", "muscles", "activation"])
def test_subpackages_are_attributes(name):
    assert getattr(carpus, name).__name__ == f"carpus.{name}"


def test_emg_names_of_the_readme():
    assert callable(carpus.emg.EMGDrivenModel)


def test_unknown_attribute_is_a_plain_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        carpus.nonexistent  # noqa: B018


def test_import_carpus_does_not_load_dask():
    code = "import sys, carpus; print('dask' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_import_carpus_loads_neither_numba_nor_scipy_nor_matplotlib():
    """``python -X importtime -c "import carpus"`` lists every module the import loads
    (one ``import time:`` line each, on stderr): none of the heavy numerical libraries.
    A structural check; the wall time is measured by ``benchmarks/bench_import.py``."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", "import carpus"],
                         capture_output=True, text=True, check=True)
    loaded = {line.rpartition("|")[2].strip() for line in out.stderr.splitlines()
              if line.startswith("import time:")}
    assert "carpus" in loaded  # the listing is read as intended
    heavy = sorted(m for m in loaded if m.split(".")[0] in {"numba", "scipy", "matplotlib"})
    assert not heavy, f"import carpus loaded {heavy}"


#: The packages whose names are imported on first use, and the names of each.
LAZY_PACKAGES = ("carpus", "carpus.activation", "carpus.dynamics", "carpus.emg", "carpus.io",
                 "carpus.muscles", "carpus.optimization", "carpus.plot", "carpus.study")


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_every_public_name_of_a_lazy_package_resolves(package):
    """The ``if TYPE_CHECKING:`` imports of a lazy package are its ``__all__``, each name is
    the object its module defines, and asking for ``__all__`` imports them all."""
    import importlib

    from carpus._lazy import exports_of

    module = importlib.import_module(package)
    exports = exports_of(package, module.__file__)
    # the facade also makes carpus.cli, carpus.geometry and carpus.models attributes
    assert set(exports) - set(module.__all__) <= {"cli", "geometry", "models"}
    assert set(module.__all__) - {"__version__"} <= set(exports)
    for name, (defining, attribute) in sorted(exports.items()):
        value = getattr(module, name)
        target = importlib.import_module(defining)
        assert value is (target if attribute is None else getattr(target, attribute)), name
    assert set(module.__all__) <= set(dir(module))


def test_a_name_equal_to_its_submodule_stays_the_function():
    """``carpus.emg.forward`` and ``carpus.geometry.kinematics`` are functions although
    modules of those names exist (and are imported by other modules)."""
    import carpus.emg.forward
    import carpus.geometry.kinematics

    assert callable(carpus.emg.forward) and not isinstance(carpus.emg.forward, type(carpus))
    assert callable(carpus.geometry.kinematics)
    assert not isinstance(carpus.geometry.kinematics, type(carpus))


def test_a_submodule_is_an_attribute_on_first_use():
    code = "import carpus.dynamics as d; print(d.gravity.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "carpus.dynamics.gravity"


def test_every_registered_model_reader_resolves_and_reads_its_suffix(tmp_path):
    from carpus import _readers

    for suffix in list(_readers._READERS):
        assert callable(_readers.model_reader(f"model{suffix.upper()}"))
    with pytest.raises(carpus.CarpusError, match=r"model\.xyz: no reader for \.xyz files "
                       r"\(registered: \.osim\)"):
        carpus.load_model(str(tmp_path / "model.xyz"))


def test_load_model_of_a_file_does_not_need_carpus_io_imported_first():
    """The models layer reads a file through the registry the facade fills: a fresh
    interpreter that imports only ``carpus.models`` reads an .osim file."""
    from pathlib import Path

    osim = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "opensim" / "wrist.osim"
    if not osim.is_file():
        pytest.skip(f"{osim} not found")
    code = (f"import sys; from carpus.models import load_model; m = load_model({str(osim)!r}); "
            "print(m.n_muscles, 'carpus.io.osim' in sys.modules)")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                         text=True, check=True)
    n, loaded = out.stdout.split()
    assert int(n) > 0 and loaded == "True"


def test_all_is_served_lazily_and_imports_every_public_name():
    code = ("import sys, carpus.plot as p; before = 'carpus.plot.tremor' in sys.modules; "
            "names = p.__all__; print(before, 'carpus.plot.tremor' in sys.modules, "
            "'TremorDisplay' in vars(p), len(names))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "True", "3"]
