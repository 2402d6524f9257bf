"""Library warnings during a CLI run are printed once each, on one line, in plain words
(issue 17: scipy's RuntimeWarnings leaked to the console, many times, with source lines).

A command's library call is replaced by one that raises real warnings: numpy's
(``np.mean`` of nothing, from numpy's own code, and a ufunc's divide by zero, 50 times
each), scipy's (a constant input to ``pearsonr``), a library UserWarning twice and a
DeprecationWarning (for developers, not users). A ufunc's or scipy's warning is
attributed by Python to its caller, so it reads "a library"."""

from __future__ import annotations

import warnings

import numpy as np

import carpus.models
from carpus.cli.main import main


def _noisy_available_models():
    import scipy.stats

    with np.errstate(divide="warn", invalid="warn"):
        for _ in range(50):
            np.mean(np.array([]))                    # numpy: empty slice, 50 times
            np.log(np.zeros(3))                      # a ufunc: divide by zero, 50 times
        scipy.stats.pearsonr(np.ones(5), np.arange(5.0))  # scipy: constant input
    warnings.warn("a wrap object 'Torus7' is not supported; left out", UserWarning, stacklevel=1)
    warnings.warn("a wrap object 'Torus7' is not supported; left out", UserWarning, stacklevel=1)
    warnings.warn("old API", DeprecationWarning, stacklevel=1)
    return {"monsabert2018": "the wrist"}


def test_library_warnings_are_one_plain_line_each(monkeypatch, capsys):
    monkeypatch.setattr(carpus.models, "available_models", _noisy_available_models)
    assert main(["models"]) == 0
    cap = capsys.readouterr()
    assert "monsabert2018" in cap.out
    lines = cap.err.splitlines()
    assert all(ln.startswith("carpus: warning: ") for ln in lines), lines
    assert "Traceback" not in cap.err and "np.log" not in cap.err  # no source lines
    plain = "carpus: warning: a numerical step in {} reported '{}'; check the outputs for NaN"
    assert lines == [
        plain.format("numpy", "Mean of empty slice"),
        plain.format("numpy", "invalid value encountered in scalar divide"),
        plain.format("a library", "divide by zero encountered in log"),
        plain.format("a library", "An input array is constant; the correlation coefficient "
                                  "is not defined."),
        "carpus: warning: a wrap object 'Torus7' is not supported; left out",
    ]  # each once, in order of appearance; the DeprecationWarning is not shown
