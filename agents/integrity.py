"""Which checkpoint a resumed run starts from: the newest one that verifies.

A checkpoint's files are written in the order of :data:`cobot7_agents.runs.CHECKPOINT_KINDS`: the
model, the replay buffer, the VecNormalize statistics, then the random states (``.rng.pkl``), which
also hold the checkpoint's *record*: its steps, wall time and the sha256 of each other file. Then
``latest.json`` names it, with the sha256 of all its files. A checkpoint *verifies* when its
``.rng.pkl`` loads and every file it names has that sha256 (for the one latest.json names, every
file the sha256 latest.json has).

Run directories written before the records (no record in ``.rng.pkl``, no ``sha256`` in
``latest.json``) stay resumable: such a checkpoint verifies by its structure, the model zip's CRC-32
of every member (``zipfile.testzip``) and each pickle read to its STOP opcode, with the files
latest.json names for it, or else those on disk, of which ``.rng.pkl`` (written last) must be one.
The first checkpoint such a run takes after resuming has its record.

:func:`scan` walks the checkpoints newest first and stops at the first that verifies; latest.json
missing, garbled or naming a broken checkpoint only changes which one that is. Nothing is deleted
here; what a resume may delete is :func:`cobot7_agents.locking.remove_stale_files`' to say: only the
checkpoints :attr:`Scan.cut_short` names, besides this program's temporary files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle
import pickletools
import zipfile
from pathlib import Path

from . import runs

#: The keys of a checkpoint's record (latest.json's, a .rng.pkl's).
STORED_KEYS = ("steps", "wall_time_s", "exact", "sha256", *runs.CHECKPOINT_KINDS)
#: Bytes read at a time when hashing a checkpoint file.
CHUNK = 1 << 20


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(CHUNK):
            h.update(block)
    return h.hexdigest()


def stored_record(record: dict, folder: Path) -> dict:
    """``record`` (file names, as latest.json stores them) with the sha256 of each of its files."""
    names = [record[k] for k in runs.CHECKPOINT_KINDS if record.get(k)]
    return {**record, "sha256": {name: sha256(folder / name) for name in names}}


def _structure_problem(path: Path) -> str | None:
    """Why the file at ``path`` is not a complete zip or pickle (None: it is)."""
    try:
        if path.suffix == ".zip":
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
            return f"{path.name}: member {bad} fails its CRC" if bad else None
        with open(path, "rb") as fh:
            ops = [op.name for op, _, _ in pickletools.genops(fh)]
        return None if ops and ops[-1] == "STOP" else f"{path.name}: not a complete pickle"
    except (zipfile.BadZipFile, ValueError, EOFError, OSError) as exc:
        return f"{path.name}: truncated or not a {'zip' if path.suffix == '.zip' else 'pickle'} ({exc})"


def _problem(ck: dict, loaded: bool) -> str | None:
    """Why the checkpoint record ``ck`` (:func:`cobot7_agents.runs.checkpoint_record`) does not
    verify, or None; ``loaded``: its ``.rng.pkl`` was loaded (it needs no sha256 of its own)."""
    sums = ck.get("sha256")
    for kind in runs.CHECKPOINT_KINDS:
        path = ck.get(kind)
        if path is None:
            continue
        if not path.is_file():
            return f"{path.name} missing"
        if sums is None:
            problem = _structure_problem(path)
            if problem:
                return problem
        elif path.name not in sums:
            if not (kind == "rng" and loaded):
                return f"{path.name}: no sha256 in its record"
        elif sha256(path) != sums[path.name]:
            return f"{path.name}: sha256 differs from its record (corrupt or truncated)"
    return None


@dataclasses.dataclass
class Scan:
    """What :func:`scan` found. ``chosen``: the record (paths) to resume from, or None; ``stored``:
    its record as latest.json stores it; ``how``: "sha256" or "structure" (an old run's);
    ``skipped``: ``(steps, why)`` of each newer checkpoint that did not verify; ``latest``: what is
    wrong with latest.json (None: it names ``chosen``); ``cut_short``: the steps of checkpoints
    without a ``.rng.pkl`` that latest.json does not name, newer than everything the run recorded
    (latest.json, the ``.rng.pkl`` files, meta.json's steps): what a process killed while writing
    them left."""

    chosen: dict | None = None
    stored: dict | None = None
    how: str = ""
    skipped: list = dataclasses.field(default_factory=list)
    latest: str | None = None
    cut_short: list = dataclasses.field(default_factory=list)

    @property
    def verified_none(self) -> bool:
        """True if there were checkpoints (not cut short) and none verifies."""
        return self.chosen is None and any(s not in self.cut_short for s, _ in self.skipped)


def _stored(run_dir: Path, steps: int, latest_raw) -> tuple[dict | None, bool, str | None]:
    """(the stored record of the checkpoint at ``steps``: latest.json's, else its ``.rng.pkl``'s or,
    for an old run's, its files on disk; whether its .rng.pkl was loaded; why there is none)."""
    if isinstance(latest_raw, dict) and latest_raw.get("steps") == steps and "sha256" in latest_raw:
        return latest_raw, False, None
    files = runs.checkpoint_files(run_dir, steps)
    if not files["rng"].is_file():
        if isinstance(latest_raw, dict) and latest_raw.get("steps") == steps:
            return latest_raw, False, None  # an old run's checkpoint from before the random states
        return None, False, f"no {files['rng'].name} (its writing was cut short)"
    try:
        state = pickle.loads(files["rng"].read_bytes())
        stored = state.get("record") or {}
    except Exception as exc:  # noqa: BLE001  (a damaged pickle: any error of the unpickling is possible)
        return None, False, f"{files['rng'].name}: truncated or garbled ({type(exc).__name__})"
    if isinstance(latest_raw, dict) and latest_raw.get("steps") == steps:
        return latest_raw, True, None  # an old run's latest.json: its files, by structure
    on_disk = {k: p.name for k, p in files.items() if p.is_file()}
    raw = {"steps": steps, "exact": bool(state.get("boundary", False)), **stored, "rng": files["rng"].name}
    return (raw if "sha256" in stored else {**raw, **on_disk}), True, None


def scan(run_dir: str | Path) -> Scan:
    """The newest checkpoint of ``run_dir`` that verifies, and what was skipped (module docstring)."""
    run_dir = Path(run_dir)
    latest_path = run_dir / runs.CHECKPOINTS / runs.LATEST
    latest_raw = runs._read_json(latest_path) if latest_path.exists() else None
    latest = runs.checkpoint_record(run_dir, latest_raw) if latest_raw is not None else None
    out = Scan(latest=None if latest else ("missing" if not latest_path.exists() else "truncated or garbled"))
    if latest is None:
        latest_raw = None
    recorded = set(runs.checkpoint_steps(run_dir, ".rng.pkl")) | ({latest["steps"]} if latest else set())
    meta_steps = runs.read_meta(run_dir).get("steps")
    newest_recorded = max(recorded | ({int(meta_steps)} if isinstance(meta_steps, int) else set()), default=None)
    for steps in sorted(set(runs.checkpoint_steps(run_dir)) | recorded, reverse=True):
        raw, loaded, why = _stored(run_dir, steps, latest_raw)
        ck = runs.checkpoint_record(run_dir, raw) if raw is not None else None
        why = why or (_problem(ck, loaded) if ck is not None else "its record is not one")
        if raw is not None and ck is not None and why is None:
            out.chosen, out.how = ck, "sha256" if "sha256" in ck else "structure"
            out.stored = {k: v for k, v in raw.items() if k in STORED_KEYS}
            if "sha256" in ck and "rng" in ck and ck["rng"].name not in ck["sha256"]:  # its .rng.pkl's record
                out.stored["sha256"] = {**ck["sha256"], ck["rng"].name: sha256(ck["rng"])}
            break
        out.skipped.append((steps, why))
        if steps not in recorded and newest_recorded is not None and steps > newest_recorded:
            out.cut_short.append(steps)
    if out.latest is None and latest is not None and (out.chosen is None or latest["steps"] != out.chosen["steps"]):
        out.latest = f"names step_{latest['steps']}"
    return out


def describe(run_dir: str | Path, found: Scan) -> str | None:
    """The one line a resume prints when it is not from what latest.json names, or skipped a
    checkpoint (None: it resumes from latest.json's, which verified)."""
    if not found.skipped and found.latest is None:
        return None
    used = (
        f"resuming from step_{found.chosen['steps']} ({found.how} verified)"
        if found.chosen
        else "no checkpoint verifies"
    )
    parts = [f"--resume {run_dir}: {used}"]
    if found.skipped:
        skipped = (f"step_{s} ({why}{'; removed' if s in found.cut_short else ''})" for s, why in found.skipped)
        parts.append("skipped " + ", ".join(skipped))
    if found.latest is not None:
        parts.append(f"{runs.LATEST} {found.latest}" + ("; rewritten" if found.chosen else ""))
    return "; ".join(parts)
