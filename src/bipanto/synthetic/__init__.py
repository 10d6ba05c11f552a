"""Synthetic recordings: the model's own curves, and data sets with concealed physics.

Owns the generators of recordings that are not measured (every one says
``synthetic = true``): :mod:`~.recordings` samples a model like a testing
machine (jittered displacements, load-cell and DIC noise), :mod:`~.concealed`
hides one piece of physics in a data set to prove the diagnosis. May import
``experiments``, ``modelspec``, ``physics``, ``solver`` and
``identification.tasks``; nothing in the analysis layers imports it.
"""

from .concealed import ConcealedError, Concealment, make_dataset
from .recordings import jittered_grid, synthesize, vertex_shapes

__all__ = [
    "ConcealedError",
    "Concealment",
    "jittered_grid",
    "make_dataset",
    "synthesize",
    "vertex_shapes",
]
