"""Sensitivity and population studies: sample, run in chunks (locally or on Dask), analyse.

See ``docs/study.md``. A TOML definition (:func:`read_study`) names the workflow, the
parameters with their distributions and the design; :func:`run_study` runs or resumes
it into a folder (:class:`StudyStore`, Parquet chunk files); :func:`analyse` gives
quantiles and Sobol' or correlation sensitivity indices.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
__getattr__, __dir__ = lazy_exports(__name__, globals())

if TYPE_CHECKING:
    from carpus.study.analysis import StudyReport, analyse
    from carpus.study.definition import (
        Distribution,
        Parameter,
        StudyDefinition,
        parse_study,
        read_study,
    )
    from carpus.study.runner import (
        ResourceEstimate,
        RunSummary,
        check_resources,
        estimate_resources,
        run_study,
    )
    from carpus.study.store import StudyLock, StudyStore, StudyWarning

    __all__ = ["Distribution", "Parameter", "StudyDefinition", "parse_study", "read_study",
               "RunSummary", "run_study", "ResourceEstimate", "check_resources",
               "estimate_resources", "StudyStore", "StudyLock", "StudyWarning", "StudyReport",
               "analyse"]
