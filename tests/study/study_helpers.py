"""Tiny study definitions shared by the study tests."""

from __future__ import annotations

from carpus.study.definition import parse_study


def static_study(samples: int = 12, chunk: int = 4, seed: int = 7, **study):
    """A static-opt study with PCSA, passive and moment-arm parameters (7-frame motion)."""
    return parse_study({
        "study": {"name": "tiny-so", "workflow": "static-opt", "samples": samples, "seed": seed,
                  "chunk_size": chunk, **study},
        "settings": {"rate": 6.0},
        "parameters": {
            "pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 12e-4},
            "passive.k_flexion": {"dist": "uniform", "low": 0.2, "high": 0.4},
            "moment_arm_scale.FCU": {"dist": "normal", "mean": 1.0, "sd": 0.05},
        },
    })


def tremor_study(samples: int = 6, chunk: int = 3, seed: int = 3):
    """A 1-s tremor study with two damping parameters."""
    return parse_study({
        "study": {"name": "tiny-tremor", "workflow": "tremor", "samples": samples, "seed": seed,
                  "chunk_size": chunk},
        "settings": {"duration": 1.0, "output_step": 0.004, "start": 0.2},
        "parameters": {
            "tremor.B_FE": {"dist": "lognormal", "median": 0.1, "sigma": 0.5},
            "tremor.Fmax_FCU": {"dist": "uniform", "low": 80.0, "high": 120.0},
        },
        "outputs": {"names": ["dominant_frequency_hz.flexion", "rms_deg.flexion"]},
    })


def emg_study(samples: int = 8, chunk: int = 4, seed: int = 5, trials=("trial4",), outputs=None,
              method: str = "lhs", **settings):
    """An emg study on the synthetic participant's shortest trial (8 s, 799 frames);
    keyword arguments are [settings]."""
    doc = {
        "study": {"name": "tiny-emg", "workflow": "emg", "samples": samples, "seed": seed,
                  "chunk_size": chunk, "method": method},
        "settings": {"trials": trials if isinstance(trials, str) else list(trials), **settings},
        "parameters": {
            "l_opt.FCR": {"dist": "uniform", "low": 0.05, "high": 0.075},
            "c1.ECU": {"dist": "uniform", "low": -0.8, "high": -0.2},
            "f_max.FCU": {"dist": "uniform", "low": 350.0, "high": 600.0},
            "activation.delay": {"dist": "uniform", "low": 0.0, "high": 0.04},
        },
    }
    if outputs is not None:
        doc["outputs"] = {"names": list(outputs)}
    return parse_study(doc)
