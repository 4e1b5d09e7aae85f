"""The sweep's result store: ``OUT/results.csv`` (the journal) and ``OUT/results.parquet`` (typed).

One row per run: ``config_hash``, ``status``, ``message``, ``task_wall_time_s`` (on the worker, incl.
building the experiment), ``task_compile_s`` (numba compiling inside the task: 0 on a warm worker),
every ``ExperimentConfig`` field, then the headless summary's metrics
flattened (``robot_source``, ``max_tracking_error_m``, …; a per-axis list becomes ``…_x/_y/_z``).

Durability: each finished run is appended to ``results.csv`` and flushed at once, so a crash or
Ctrl-C loses at most the line being written (a torn last line is dropped on reopening and that run
is redone). ``results.parquet`` holds the same rows with types; it is rewritten atomically (temp file
+ rename) at most every few seconds and on close, so it is never half-written.

``OUT/plugins/`` keeps the text of every plugin file the sweep used (``solvers.plugins.shipped``: one
``<module name>.py`` each, and ``plugins.json``, the list of (original path, stored file)), so that
``report`` loads the same networks without the original files (:func:`save_plugins`, :func:`load_plugins`).

``OUT/sweep.json`` records which sweep the folder holds (axes, fixed values, scenario). Opening a
folder that holds a different sweep raises unless ``force``; with ``force`` the new spec is recorded
and the rows already there are kept (rows whose config hash is in the new sweep are reused, the
report shows only the new sweep's rows). Nothing is ever deleted.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import fields
from pathlib import Path

from robots.control import ExperimentConfig
from robots.plant import SUMMARY_KEYS as PLANT_KEYS

META = ("config_hash", "status", "message", "task_wall_time_s", "task_compile_s")
CONFIG_COLUMNS = tuple(f.name for f in fields(ExperimentConfig))
_SKIP = {"robot", "path", "model", "status", "message", "config"}  # already in META / the config
CSV_NAME, PARQUET_NAME, SPEC_NAME = "results.csv", "results.parquet", "sweep.json"
PLUGIN_DIR, PLUGIN_INDEX = "plugins", "plugins.json"


def flatten_summary(summary: dict) -> dict:
    """The headless summary's metrics as flat columns (lists → ``key_x``/``key_y``/``key_z`` or ``key_i``)."""
    out: dict = {}
    for k, v in summary.items():
        if k in _SKIP:
            continue
        if isinstance(v, (list, tuple)):
            labels = "xyz" if len(v) == 3 else [str(i) for i in range(len(v))]
            for lab, x in zip(labels, v, strict=True):
                out[f"{k}_{lab}"] = x
        elif isinstance(v, dict):
            continue
        else:
            out[k] = v
    return out


def make_row(config: dict, config_hash: str, status: str, message: str, metrics: dict | None = None,
             task_wall_time_s: float | None = None) -> dict:
    row = {"config_hash": config_hash, "status": status, "message": " ".join(str(message).split()),
           "task_wall_time_s": task_wall_time_s, "task_compile_s": None}
    row.update({k: config.get(k) for k in CONFIG_COLUMNS})
    if row.get("model_args") is not None:  # a network's own parameters: one text cell "beta=2,width=0.1",
        pairs = [(str(k), float(v)) for k, v in row["model_args"]]  # and one column each (a --grid axis)
        row["model_args"] = ",".join(f"{k}={v:g}" for k, v in pairs)
        row.update({k: v for k, v in pairs if k not in row})
    row.update(metrics or {})
    return row


def _typed(name: str, text: str):
    """A CSV cell back to its value (config columns by their field type; metrics by their form)."""
    if text == "":
        return None if name not in ("message", "status") else ""
    if name in ("config_hash", "status", "message"):
        return text
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _arrow_types(pa) -> dict:
    """Arrow types of the META and config columns (a column that is all None still gets its type)."""
    conv = {"str": pa.string(), "float": pa.float64(), "int": pa.int64(), "bool": pa.bool_()}
    types = {f.name: conv.get(str(f.type).replace(" ", "").split("|")[0], pa.string())  # model_args: text
             for f in fields(ExperimentConfig)}
    types.update(config_hash=pa.string(), status=pa.string(), message=pa.string(), task_wall_time_s=pa.float64(),
                 task_compile_s=pa.float64())
    return types


def _column(pa, values: list, typ):
    """One parquet column; a number field that also took a word (qdot_max=urdf) becomes a string column."""
    if typ == pa.float64() and any(isinstance(v, str) for v in values):
        return pa.array([None if v is None else str(v) for v in values], type=pa.string())
    return pa.array(values, type=typ)


def _finite(v):
    return None if isinstance(v, float) and not math.isfinite(v) else v


def read_csv_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: _typed(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]


def read_rows(out: Path | str) -> list[dict]:
    """Every row in a sweep folder (from the CSV journal, which is never behind the parquet file)."""
    p = Path(out) / CSV_NAME
    return read_csv_rows(p) if p.exists() else []


def read_spec(out: Path | str) -> dict | None:
    p = Path(out) / SPEC_NAME
    return json.loads(p.read_text()) if p.exists() else None


def save_plugins(out: Path | str, items: list[tuple[str, str]]) -> list[Path]:
    """Keep the plugin files ``items`` ((original path, text), ``solvers.plugins.shipped()``) in
    ``OUT/plugins/``; entries already there stay (a resumed sweep with one more plugin keeps both).
    Returns the stored files."""
    from solvers.plugins import module_name_for

    if not items:
        return []
    folder = Path(out) / PLUGIN_DIR
    folder.mkdir(parents=True, exist_ok=True)
    index_path = folder / PLUGIN_INDEX
    index = json.loads(index_path.read_text()) if index_path.exists() else []
    stored = []
    for where, text in items:
        name = module_name_for(Path(where), text) + ".py"  # the text's hash is in the name: no clash
        target = folder / name
        if not target.exists() or target.read_text() != text:
            tmp = target.with_suffix(".tmp")
            tmp.write_text(text)
            os.replace(tmp, target)
        if not any(e["file"] == name for e in index):
            index.append({"where": str(where), "file": name})
        stored.append(target)
    tmp = index_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(index, indent=1) + "\n")
    os.replace(tmp, index_path)
    return stored


def stored_plugins(out: Path | str) -> list[tuple[str, str]]:
    """(original path, text) of the plugin files kept in ``OUT/plugins/`` (none: [])."""
    folder = Path(out) / PLUGIN_DIR
    index_path = folder / PLUGIN_INDEX
    if not index_path.exists():
        return []
    return [(e["where"], (folder / e["file"]).read_text()) for e in json.loads(index_path.read_text())]


def load_plugins(out: Path | str) -> list[str]:
    """Register the networks of the plugin files kept in ``OUT/plugins/`` (as a sweep worker does:
    ``solvers.plugins.load_shipped``). Returns their names. A broken stored file raises PluginError."""
    from solvers.plugins import load_shipped

    return [n.name for n in load_shipped(stored_plugins(out))]


def _drop_torn_line(path: Path) -> None:
    """A crash mid-write leaves a last line without its newline: cut it (that run is redone)."""
    with open(path, "rb+") as fh:
        data = fh.read()
        if data and not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


class ResultStore:
    """Rows of one sweep folder; ``add`` appends a finished run; ``done`` are the hashes already there."""

    def __init__(self, out: Path | str, spec: dict, force: bool = False, command: str | None = None,
                 parquet_every_s: float = 2.0):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        old = read_spec(self.out)
        spec = json.loads(json.dumps(spec))  # compare as stored (tuples → lists)
        if old is not None and {k: old.get(k) for k in spec} != spec and not force:
            raise ValueError(f"--out {self.out} holds a different sweep ({self.out / SPEC_NAME}: "
                             f"{json.dumps({k: old.get(k) for k in spec})}); use another --out, or --force "
                             f"to run this sweep there (its rows are kept; matching runs are reused)")
        (self.out / SPEC_NAME).write_text(json.dumps({**spec, "command": command}, indent=1) + "\n")
        self.csv_path = self.out / CSV_NAME
        self.rows: list[dict] = []
        if self.csv_path.exists():
            _drop_torn_line(self.csv_path)
            self.rows = read_csv_rows(self.csv_path)
        self.done = {r["config_hash"] for r in self.rows}
        self._columns: list[str] | None = None
        # a sweep with the mujoco plant: its summary keys are columns even if the first row is kinematic
        plants = [*spec.get("axes", {}).get("plant", []), spec.get("fixed", {}).get("plant")]
        self._extra = PLANT_KEYS if "mujoco" in plants else ()
        if self.rows:
            with open(self.csv_path, newline="") as fh:
                self._columns = next(csv.reader(fh))
        self._fh = None
        self._writer: csv.DictWriter | None = None
        self._parquet_every = parquet_every_s
        self._last_parquet = 0.0
        self._parquet_dirty = bool(self.rows) and not (self.out / PARQUET_NAME).exists()

    def add(self, row: dict) -> None:
        """Append one finished run (ignored if its hash is already stored: no duplicates)."""
        if row["config_hash"] in self.done:
            return
        if self._writer is None:
            new = self._columns is None
            if new:
                self._columns = list(row) + [k for k in self._extra if k not in row]
            self._fh = open(self.csv_path, "a", newline="")  # noqa: SIM115 — kept open for the sweep
            self._writer = csv.DictWriter(self._fh, fieldnames=self._columns, extrasaction="ignore")
            if new:
                self._writer.writeheader()
        self._writer.writerow({k: _finite(v) for k, v in row.items()})
        self._fh.flush()
        self.rows.append(row)
        self.done.add(row["config_hash"])
        self._parquet_dirty = True
        if time.monotonic() - self._last_parquet >= self._parquet_every:
            self.write_parquet()

    def write_parquet(self) -> None:
        """Rewrite results.parquet from every row (temp file + atomic rename)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        tic = time.monotonic()
        cols = self._columns or (list(self.rows[0]) if self.rows else [])
        known = _arrow_types(pa)
        table = pa.table({k: _column(pa, [_finite(r.get(k)) for r in self.rows], known.get(k)) for k in cols})
        tmp = self.out / (PARQUET_NAME + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, self.out / PARQUET_NAME)
        self._parquet_dirty = False
        self._last_parquet = time.monotonic()
        # at 20 k rows a rewrite costs ~0.1–0.3 s: never spend more than ~10 % of the time on it
        self._parquet_every = max(self._parquet_every, 10 * (self._last_parquet - tic))

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh, self._writer = None, None
        if self._parquet_dirty and self.rows:
            self.write_parquet()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
