"""Fit parameters (lmfit-like): value, bounds, vary flag and the optimiser's space.

Stiffnesses are optimised in log space (``θ = ln p``): positive by
construction and scaled alike whatever their units. A parameter whose lower
bound is negative is optimised in linear space.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ..modelspec import ModelSpec


@dataclass(frozen=True)
class Parameter:
    """One parameter.

    Attributes
    ----------
    name
        Parameter name as the model spec knows it (``"k_e"`` ...).
    value
        Start (or fitted) value, in the model's units (k_e N/mm, k_r N·mm/rad).
    min, max
        Bounds (``-inf``/``inf`` for none); ``min <= value <= max``.
    vary
        ``False`` holds the parameter at ``value``.
    log
        Optimise ``ln value`` (default: when ``min >= 0``); needs ``value > 0``.
    stderr
        Standard error of a fitted value (``None``: not estimated).
    """

    name: str
    value: float
    min: float = 0.0
    max: float = math.inf
    vary: bool = True
    log: bool | None = None
    stderr: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"parameter name must be a non-empty string, got {self.name!r}")
        for attr in ("value", "min", "max"):
            v = getattr(self, attr)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or math.isnan(v):
                raise ValueError(f"parameter {self.name}: {attr} must be a number, got {v!r}")
            object.__setattr__(self, attr, float(v))
        if not math.isfinite(self.value):
            raise ValueError(f"parameter {self.name}: value must be finite, got {self.value}")
        if not self.min <= self.value <= self.max:
            raise ValueError(
                f"parameter {self.name}: value {self.value:g} is outside its bounds "
                f"[{self.min:g}, {self.max:g}]"
            )
        log = self.min >= 0 if self.log is None else bool(self.log)
        if log and self.value <= 0:
            raise ValueError(
                f"parameter {self.name}: log space needs value > 0, got {self.value:g}"
            )
        if log and self.min < 0:
            raise ValueError(f"parameter {self.name}: log space needs min >= 0, got {self.min:g}")
        object.__setattr__(self, "log", log)

    def to_internal(self, value: float | None = None) -> float:
        """The optimiser's coordinate of ``value`` (default: own value)."""
        v = self.value if value is None else value
        return math.log(v) if self.log else float(v)

    def from_internal(self, theta: float) -> float:
        """Physical value of an optimiser coordinate, clipped into the bounds."""
        v = math.exp(theta) if self.log else float(theta)
        return min(max(v, self.min), self.max)

    def internal_bounds(self) -> tuple[float, float]:
        """Bounds in optimiser coordinates."""
        if self.log:
            lo = math.log(self.min) if self.min > 0 else -math.inf
            hi = math.log(self.max) if math.isfinite(self.max) else math.inf
            return lo, hi
        return self.min, self.max

    def derivative_factor(self, value: float) -> float:
        """``dp/dθ`` at ``value`` (``p`` in log space, 1 in linear space)."""
        return float(value) if self.log else 1.0

    def with_value(self, value: float, stderr: float | None = None) -> Parameter:
        """A copy holding ``value`` (and ``stderr``)."""
        return Parameter(self.name, value, self.min, self.max, self.vary, self.log, stderr)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready fields."""
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


class Parameters(Mapping[str, Parameter]):
    """An ordered, validated collection of :class:`Parameter` (a read-only mapping)."""

    def __init__(self, params: list[Parameter] | tuple[Parameter, ...]) -> None:
        names = [p.name for p in params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate parameter(s): {', '.join(dup)}")
        if not params:
            raise ValueError("Parameters needs at least one parameter")
        self._p = {p.name: p for p in params}

    @classmethod
    def for_spec(
        cls,
        spec: ModelSpec,
        start: Mapping[str, float] | None = None,
        fixed: tuple[str, ...] | list[str] = (),
        bounds: Mapping[str, tuple[float, float]] | None = None,
    ) -> Parameters:
        """Parameters of a model spec: base stiffnesses then the spec's extras.

        Parameters
        ----------
        spec
            The model specification.
        start
            Start values by name (missing base stiffnesses: the paper's start
            (20, 10, 50); missing extras: ``spec.extra_defaults``).
        fixed
            Names held at their start value.
        bounds
            ``name -> (min, max)``; defaults ``(0, inf)`` for stiffnesses and the
            spec's bounds for extras.
        """
        from ..experiments import PAPER_START

        start = dict(start or {})
        bounds = dict(bounds or {})
        names = tuple(spec.parameters)
        for what, keys in (("start", start), ("bounds", bounds), ("fixed", fixed)):
            unknown = [k for k in keys if k not in names]
            if unknown:
                raise ValueError(
                    f"{what}: unknown parameter(s) {', '.join(unknown)} for model "
                    f"{spec.name!r} (knows {', '.join(names)})"
                )
        extras = spec.extra_defaults
        out = []
        for n in names:
            v0, lo, hi = extras[n] if n in extras else (PAPER_START.get(n, 1.0), 0.0, math.inf)
            lo, hi = bounds.get(n, (lo, hi))
            out.append(Parameter(n, float(start.get(n, v0)), lo, hi, n not in fixed))
        return cls(out)

    def __getitem__(self, name: str) -> Parameter:
        try:
            return self._p[name]
        except KeyError:
            raise KeyError(f"no parameter {name!r} (have {', '.join(self._p)})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._p)

    def __len__(self) -> int:
        return len(self._p)

    def __repr__(self) -> str:
        return (
            "Parameters("
            + ", ".join(
                f"{p.name}={p.value:.6g}{'' if p.vary else ' (fixed)'}" for p in self._p.values()
            )
            + ")"
        )

    @property
    def varying(self) -> list[str]:
        """Names of the varied parameters, in order."""
        return [n for n, p in self._p.items() if p.vary]

    @property
    def values(self) -> dict[str, float]:  # type: ignore[override]
        """``name -> value`` of all parameters."""
        return {n: p.value for n, p in self._p.items()}

    def to_internal(self) -> np.ndarray:
        """Optimiser vector ``θ`` of the varied parameters, ``(n_vary,)``."""
        return np.array([self._p[n].to_internal() for n in self.varying], float)

    def from_internal(self, theta: np.ndarray) -> dict[str, float]:
        """All parameter values for an optimiser vector ``θ``."""
        vals = self.values
        for n, t in zip(self.varying, np.asarray(theta, float)):
            vals[n] = self._p[n].from_internal(float(t))
        return vals

    def internal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` bounds of ``θ``."""
        b = [self._p[n].internal_bounds() for n in self.varying]
        return np.array([x[0] for x in b]), np.array([x[1] for x in b])

    def chain_factors(self, values: Mapping[str, float]) -> np.ndarray:
        """``dp/dθ`` of the varied parameters at ``values``, ``(n_vary,)``."""
        return np.array([self._p[n].derivative_factor(values[n]) for n in self.varying])

    @property
    def stderr(self) -> dict[str, float]:
        """``name -> standard error`` of the parameters that have one."""
        return {n: p.stderr for n, p in self._p.items() if p.stderr is not None}

    def with_values(
        self, values: Mapping[str, float], stderr: Mapping[str, float] | None = None
    ) -> Parameters:
        """A copy with new values and standard errors (bounds and flags kept)."""
        se = stderr or {}
        return Parameters(
            [p.with_value(values.get(n, p.value), se.get(n)) for n, p in self._p.items()]
        )

    def to_dict(self) -> list[dict[str, object]]:
        """JSON-ready list."""
        return [p.to_dict() for p in self._p.values()]

    @classmethod
    def from_dict(cls, rows: list[Mapping[str, object]]) -> Parameters:
        """Inverse of :meth:`to_dict`."""
        return cls([Parameter(**dict(r)) for r in rows])  # type: ignore[arg-type]
