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


class JsonLinesFile:
    """A checkpoint file: a header line with the fingerprint, then one JSON line per
    finished item, rewritten atomically after each (a killed run loses only the
    item in progress).

    Parameters
    ----------
    path
        The checkpoint file.
    fingerprint
        JSON-ready description of the problem; an existing file with another
        fingerprint raises :class:`CheckpointMismatch` unless ``restart``.
    restart
        Ignore (and overwrite) an existing checkpoint.
    what
        Name of the problem in messages (``"fit"``, ``"multi-start sweep"`` ...).
    """

    def __init__(self, path: str | Path, fingerprint: Mapping, restart: bool, what: str) -> None:
        self.path = Path(path)
        self.fingerprint = round_trip(dict(fingerprint))
        self._lines = [json.dumps({"format": FORMAT, "fingerprint": self.fingerprint})]
        if self.path.exists() and not restart:
            for line in _body(self.path, self.fingerprint, what):
                try:
                    self.replay(json.loads(line))
                except (json.JSONDecodeError, KeyError, ValueError, TypeError):
                    break  # a torn last line cannot happen with atomic writes; stop anyway
                self._lines.append(line)
        self.loaded = len(self)

    def replay(self, record: dict) -> None:
        """Take in one stored line (subclasses)."""
        raise NotImplementedError

    def __len__(self) -> int:
        raise NotImplementedError

    def append(self, record: dict) -> None:
        """Append a JSON-ready line and rewrite the file atomically."""
        self._lines.append(json.dumps(record))
        write_text(self.path, "\n".join(self._lines) + "\n")


class Checkpoint(JsonLinesFile):
    """Cache of evaluations persisted to ``path`` (see :class:`JsonLinesFile`).

    ``names`` are the parameter names in key order.
    """

    def __init__(
        self, path: str | Path, fingerprint: Mapping, names: Sequence[str], restart: bool = False
    ) -> None:
        self.names = tuple(names)
        self._cache: dict[tuple[str, ...], Evaluation] = {}
        super().__init__(path, fingerprint, restart, "fit")

    def replay(self, record: dict) -> None:
        self._store(evaluation_from_record(record))

    def _store(self, ev: Evaluation) -> None:
        key = params_key(ev.params, self.names)
        old = self._cache.get(key)
        if old is None or len(ev.jac_names) >= len(old.jac_names):
            self._cache[key] = ev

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
        self._store(ev)
        self.append(evaluation_to_record(ev))


class ResultCheckpoint(JsonLinesFile):
    """Finished tasks of a sweep (multi-start fits, bootstrap replicates), by key.

    One line ``{"key": ..., "result": ...}`` per finished task (see
    :class:`JsonLinesFile`; ``what`` names the sweep in messages).
    """

    def __init__(
        self, path: str | Path, fingerprint: Mapping, restart: bool = False, what: str = "sweep"
    ) -> None:
        self._results: dict[str, dict] = {}
        super().__init__(path, fingerprint, restart, what)

    def replay(self, record: dict) -> None:
        self._results[str(record["key"])] = record["result"]

    def __len__(self) -> int:
        return len(self._results)

    def __contains__(self, key: str) -> bool:
        return key in self._results

    def get(self, key: str) -> dict | None:
        """The stored result of task ``key`` (JSON-ready), or ``None``."""
        return self._results.get(key)

    def add(self, key: str, result: Mapping) -> None:
        """Store a finished task's JSON-ready result and rewrite the file atomically."""
        record = round_trip({"key": key, "result": dict(result)})
        self._results[key] = record["result"]
        self.append(record)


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
