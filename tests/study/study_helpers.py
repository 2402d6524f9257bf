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
