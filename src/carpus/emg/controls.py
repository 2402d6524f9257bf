"""EMG-driven excitations for forward dynamics.

A trial's normalised group excitations (:class:`carpus.emg.forward.Trial`, the CEINMS
pipeline's input after filtering and normalisation, spec 2.2) become a
:class:`carpus.dynamics.controls.TableControls` of the model's muscles through the group
mapping (each muscle of a group gets the group's excitation, as in the EMG-driven
model), so :func:`carpus.simulate` can run the same excitations forward in time on any
model: the muscles' own activation dynamics then turn them into activations.

Departures from the published model
-----------------------------------
The HD-EMG paper drives an open-loop torque estimate with the measured kinematics; here
the same excitations drive the skeleton forward, so the motion is the model's, not the
participant's.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from carpus.dynamics.controls import TableControls
from carpus.emg.forward import Trial
from carpus.emg.mapping import GroupMapping
from carpus.errors import CarpusError

__all__ = ["excitation_controls"]


def excitation_controls(trial: Trial, mapping: GroupMapping | None = None, *,
                        model_muscles: Mapping[str, str] | None = None,
                        default: float = 0.0) -> TableControls:
    """The excitations of ``trial`` as controls of a model's muscles.

    Parameters
    ----------
    trial : a trial on its model grid (``time (n_t,)`` s, ``excitation (n_t, n_groups)``
        in [0, 1]).
    mapping : group → MTU names (default Table I of the HD-EMG paper).
    model_muscles : MTU name → the model's muscle name, for models that name them
        otherwise (``subject.json``'s ``model_muscles``); MTUs not listed keep their name.
    default : excitation of the model's muscles that no group drives.

    Returns
    -------
    TableControls
        Linearly interpolated between the trial's samples, one column per driven muscle;
        the simulation's span must lie within the trial's time.

    Raises
    ------
    CarpusError
        A group of the mapping that the trial does not have.
    """
    mapping = mapping or GroupMapping()
    rename = dict(model_muscles or {})
    missing = [g for g in mapping.group_names if g not in trial.groups]
    if missing:
        raise CarpusError(f"trial {trial.name}: no excitation group(s) {', '.join(missing)} "
                          f"(it has {', '.join(trial.groups)})")
    names: list[str] = []
    columns: list[np.ndarray] = []
    for group, muscles in mapping.groups.items():
        e = np.asarray(trial.excitation[:, trial.groups.index(group)], dtype=np.float64)
        for mtu in muscles:
            names.append(rename.get(mtu, mtu))
            columns.append(e)
    return TableControls(time=np.asarray(trial.time, dtype=np.float64),
                         values=np.stack(columns, axis=1), names=tuple(names),
                         default=default, source=f"EMG trial {trial.name}")
