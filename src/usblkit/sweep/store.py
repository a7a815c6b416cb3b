"""Checkpoints: one ``.npz`` per finished task in ``out_dir/tasks/`` plus a manifest.

The driver process writes each task's arrays atomically (temporary file in the same folder,
then rename) as it arrives, so an interrupted sweep re-run with ``resume=True`` recomputes only
the missing tasks. ``manifest.json`` holds the spec's fingerprint; resuming from tasks of
another sweep is refused.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usblkit._files import replacing
from usblkit.sweep.spec import SweepSpec

__all__ = ["MANIFEST", "TaskStore", "open_store"]

MANIFEST = "manifest.json"


def _write_atomic(folder: Path, name: str, payload: bytes) -> None:
    """Write ``folder/name`` atomically with the public file mode."""
    with replacing(folder / name) as tmp:
        Path(tmp).write_bytes(payload)


@dataclass(frozen=True)
class TaskStore:
    """The folder of task files of one sweep (``out_dir/tasks``)."""

    folder: Path

    def path(self, task_id: int) -> Path:
        """File of task ``task_id``."""
        return self.folder / f"task-{task_id:06d}.npz"

    def write(self, task_id: int, result: Mapping[str, np.ndarray]) -> None:
        """Write one task's arrays atomically."""
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=False, **{k: np.asarray(v) for k, v in result.items()})
        _write_atomic(self.folder, self.path(task_id).name, buf.getvalue())

    def read(self, task_id: int) -> dict[str, np.ndarray]:
        """The arrays of task ``task_id``."""
        with np.load(self.path(task_id), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def task_ids(self) -> set[int]:
        """Ids of the task files present."""
        return {int(p.stem.split("-")[1]) for p in self.folder.glob("task-*.npz")}

    def clear(self) -> None:
        """Remove every task file."""
        for p in self.folder.glob("task-*.npz"):
            p.unlink()

    def write_manifest(self, spec: SweepSpec) -> None:
        """Record the spec's fingerprint and size."""
        text = json.dumps(
            {
                "fingerprint": spec.fingerprint(),
                "n_cells": spec.n_cells,
                "n_tasks": len(spec.tasks()),
            },
            indent=2,
        )
        _write_atomic(self.folder, MANIFEST, (text + "\n").encode("utf-8"))


def _reusable(store: TaskStore, spec: SweepSpec) -> set[int]:
    """Ids of the tasks of ``spec`` already in ``store``; refuses another sweep's tasks."""
    info = json.loads((store.folder / MANIFEST).read_text(encoding="utf-8"))
    if info.get("fingerprint") != spec.fingerprint():
        raise ValueError(
            f"--resume: {str(store.folder)!r} holds tasks of a different sweep (another spec, "
            "scenario, seed, cells_per_task or usblkit version); run without --resume to "
            "start over, or use another --out"
        )
    n_tasks = len(spec.tasks())
    return {t for t in store.task_ids() if 0 <= t < n_tasks}


def open_store(spec: SweepSpec, out_dir: Path, resume: bool) -> tuple[TaskStore, set[int]]:
    """Create ``out_dir/tasks``; return it and the ids of the tasks already done (resume).

    Without ``resume`` old task files are removed first.
    """
    store = TaskStore(out_dir / "tasks")
    done: set[int] = set()
    if store.folder.exists() and resume and (store.folder / MANIFEST).exists():
        done = _reusable(store, spec)
    elif store.folder.exists():
        store.clear()
    store.folder.mkdir(parents=True, exist_ok=True)
    store.write_manifest(spec)
    return store, done
