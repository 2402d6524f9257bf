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
