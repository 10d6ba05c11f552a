"""Figures (matplotlib, headless) and 3-D renderings (PyVista, off-screen).

Owns every figure the commands and tutorials write: force curves
(:mod:`.curves`, :mod:`.figures`), identification (:mod:`.fit`, :mod:`.sweeps`),
diagnosis (:mod:`.diagnosis`) and deformed shapes over photographs
(:mod:`.render`). matplotlib is selected in one place (:mod:`.backend`). May
import every library package (``experiments``, ``identification``,
``diagnosis``, ``io`` ...); none of them imports plotting at module level.
"""
