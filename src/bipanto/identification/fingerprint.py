"""Fingerprints of identification problems (checkpoint validity)."""

from __future__ import annotations

import hashlib

import numpy as np

from ..experiments.recordings import DataSet
from ..modelspec import ModelSpec
from .cost import CostSettings


def dataset_digest(dataset: DataSet) -> str:
    """SHA-256 of everything in a data set that enters the cost (specimens and records)."""
    h = hashlib.sha256()
    for r in dataset:
        h.update(repr(r.build_args).encode())
        for a in (r.displacement, r.force):
            h.update(np.ascontiguousarray(a, float).tobytes())
        if r.shapes is not None:
            for a in (r.shapes.displacement, r.shapes.row, r.shapes.col, r.shapes.xy):
                h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def problem_fingerprint(dataset: DataSet, spec: ModelSpec, settings: CostSettings) -> dict:
    """What determines the value of an evaluation at given parameters.

    The optimiser, its start and tolerances are not part of it: a cached
    evaluation is valid for any of them (keys are exact parameter values).
    """
    return {
        "data": dataset_digest(dataset),
        "experiments": dataset.names,
        "spec": f"{spec.name}: {spec!r}",
        "parameters": list(spec.parameters),
        "settings": settings.to_dict(),
    }
