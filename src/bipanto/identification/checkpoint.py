"""Checkpoint of a long fit: every finished evaluation, replayed on resume.

The file (JSON lines) starts with a header holding a *fingerprint* of the
problem (data, model, cost settings, method, start, ...), then one line per
evaluation. It is rewritten atomically after each evaluation, so a killed run
loses at most the evaluation in progress. Rerunning the same fit replays the
cached evaluations bit for bit (keys are the exact parameter values), so the
deterministic optimiser retraces its steps and continues where it stopped.

The fingerprints (:func:`problem_fingerprint`) say when a cached evaluation
is valid: whatever determines its value at given parameters.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..experiments.recordings import DataSet
from ..io.atomic import write_text
from ..io.serial import json_ready, round_trip
from ..modelspec import ModelSpec
from .cost import CostSettings
from .evaluator import Evaluation

FORMAT = "bipanto-checkpoint/1"


class CheckpointMismatch(ValueError):
    """An existing checkpoint belongs to another problem (message names the file)."""


def params_key(params: Mapping[str, float], names: Sequence[str]) -> tuple[str, ...]:
    """Exact cache key of a parameter set (hex floats, in ``names`` order)."""
    return tuple(float(params[n]).hex() for n in names)


def _floats(v) -> np.ndarray:
    return np.array(
        [[float(x) for x in row] for row in v]
        if v and isinstance(v[0], list)
        else [float(x) for x in v],
        float,
    )


def evaluation_to_record(ev: Evaluation) -> dict:
    """JSON-ready record of an evaluation."""
    return json_ready(
        {
            "params": {k: float(v) for k, v in ev.params.items()},
            "residuals": ev.residuals,
            "jacobian": ev.jacobian,
            "jac_names": list(ev.jac_names),
            "failed": ev.failed,
            "solves": ev.solves,
            "wall_s": ev.wall_s,
        }
    )


def evaluation_from_record(rec: Mapping) -> Evaluation:
    """Inverse of :func:`evaluation_to_record` (marked ``replayed``)."""
    jac = rec.get("jacobian")
    names = tuple(rec.get("jac_names", ()))
    return Evaluation(
        params={k: float(v) for k, v in rec["params"].items()},
        residuals={k: _floats(v) for k, v in rec["residuals"].items()},
        jacobian=None
        if jac is None
        else {k: _floats(v).reshape(-1, len(names)) for k, v in jac.items()},
        jac_names=names,
        failed=dict(rec.get("failed", {})),
        solves=int(rec.get("solves", 0)),
        wall_s=float(rec.get("wall_s", 0.0)),
        replayed=True,
    )


def _body(path: Path, fingerprint: dict, what: str) -> list[str]:
    """Lines after the header of an existing checkpoint, which must match ``fingerprint``."""
    text = path.read_text(encoding="utf-8").splitlines()
    try:
        head = json.loads(text[0]) if text else {}
    except json.JSONDecodeError:
        head = {}
    if not isinstance(head, dict) or head.get("format") != FORMAT:
        raise CheckpointMismatch(
            f"{path}, line 1: not a bipanto checkpoint (delete it or restart the {what})"
        )
    if head.get("fingerprint") != fingerprint:
        old, new = head.get("fingerprint", {}), fingerprint
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        raise CheckpointMismatch(
            f"{path}: the checkpoint belongs to a different {what} (differs in "
            f"{', '.join(diff)}); rerun the original command, use another output "
            "directory, or restart"
        )
    return text[1:]


class Checkpoint:
    """Cache of evaluations persisted to ``path``.

    Parameters
    ----------
    path
        The checkpoint file (JSON lines).
    fingerprint
        JSON-ready description of the problem; an existing file with another
        fingerprint raises :class:`CheckpointMismatch` unless ``restart``.
    names
        Parameter names in key order.
    restart
        Ignore (and overwrite) an existing checkpoint.
    """

    def __init__(
        self, path: str | Path, fingerprint: Mapping, names: Sequence[str], restart: bool = False
    ) -> None:
        self.path = Path(path)
        self.names = tuple(names)
        self.fingerprint = round_trip(dict(fingerprint))
        self._lines = [json.dumps({"format": FORMAT, "fingerprint": self.fingerprint})]
        self._cache: dict[tuple[str, ...], Evaluation] = {}
        self.loaded = 0
        if self.path.exists() and not restart:
            self._load()

    def _load(self) -> None:
        for line in _body(self.path, self.fingerprint, "fit"):
            try:
                ev = evaluation_from_record(json.loads(line))
            except (json.JSONDecodeError, KeyError, ValueError, TypeError):
                break  # a torn last line cannot happen with atomic writes; stop anyway
            self._store(ev, line)
        self.loaded = len(self._cache)

    def _store(self, ev: Evaluation, line: str) -> None:
        key = params_key(ev.params, self.names)
        old = self._cache.get(key)
        if old is None or len(ev.jac_names) >= len(old.jac_names):
            self._cache[key] = ev
        self._lines.append(line)

    def __len__(self) -> int:
        return len(self._cache)

    def lookup(
        self, params: Mapping[str, float], jac_names: Sequence[str] = ()
    ) -> Evaluation | None:
        """The cached evaluation at exactly ``params`` with at least ``jac_names`` derivatives."""
        ev = self._cache.get(params_key(params, self.names))
        if ev is None or not set(jac_names) <= set(ev.jac_names):
            return None
        return replace(ev, replayed=True, solves=0, wall_s=0.0)

    def add(self, ev: Evaluation) -> None:
        """Append an evaluation and rewrite the file atomically."""
        self._store(ev, json.dumps(evaluation_to_record(ev)))
        write_text(self.path, "\n".join(self._lines) + "\n")


class ResultCheckpoint:
    """Finished tasks of a sweep (multi-start fits, bootstrap replicates), by key.

    Same file format as :class:`Checkpoint` (JSON lines after a header with the
    fingerprint), one line ``{"key": ..., "result": ...}`` per finished task,
    rewritten atomically after each one: a killed sweep loses only the tasks
    in progress.

    Parameters
    ----------
    path : str or Path
        The checkpoint file.
    fingerprint : Mapping
        JSON-ready description of the sweep; an existing file with another
        fingerprint raises :class:`CheckpointMismatch` unless ``restart``.
    restart : bool
        Ignore (and overwrite) an existing checkpoint.
    what : str
        Name of the sweep in messages (``"multi-start sweep"`` ...).
    """

    def __init__(
        self, path: str | Path, fingerprint: Mapping, restart: bool = False, what: str = "sweep"
    ) -> None:
        self.path = Path(path)
        self.fingerprint = round_trip(dict(fingerprint))
        self._lines = [json.dumps({"format": FORMAT, "fingerprint": self.fingerprint})]
        self._results: dict[str, dict] = {}
        if self.path.exists() and not restart:
            for line in _body(self.path, self.fingerprint, what):
                try:
                    rec = json.loads(line)
                    key, result = str(rec["key"]), rec["result"]
                except (json.JSONDecodeError, KeyError, TypeError):
                    break
                self._results[key] = result
                self._lines.append(line)
        self.loaded = len(self._results)

    def __len__(self) -> int:
        return len(self._results)

    def __contains__(self, key: str) -> bool:
        return key in self._results

    def get(self, key: str) -> dict | None:
        """The stored result of task ``key`` (JSON-ready), or ``None``."""
        return self._results.get(key)

    def add(self, key: str, result: Mapping) -> None:
        """Store a finished task's JSON-ready result and rewrite the file atomically."""
        line = json.dumps({"key": key, "result": json_ready(dict(result))})
        self._results[key] = json.loads(line)["result"]
        self._lines.append(line)
        write_text(self.path, "\n".join(self._lines) + "\n")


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
