"""Reading and validating a dataset folder (docs/DATASET.md).

Everything a data module needs is checked here once, before training starts:
the manifest, every split's columns, that every listed image exists, and that
each row's relative position agrees with its pose. Errors name the file, the
row or the key, and say what to do.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xview.errors import DataError, DataNotFoundError
from xview import geometry as G
from xview.io import read_csv, read_json

SPLITS = ("train", "val", "test")
REQUIRED_COLUMNS = (
    "pair_id", "city", "uav_image", "sat_image", "x", "y", "z",
    "heading_deg", "tilt_deg", "sat_x", "sat_y", "rel_x", "rel_y", "rel_z",
)  # fmt: skip
_NUMERIC = ("x", "y", "z", "heading_deg", "tilt_deg", "sat_x", "sat_y", "rel_x", "rel_y", "rel_z")
#: Largest disagreement tolerated between a row's rel_* and its pose, metres.
LABEL_TOLERANCE_M = 0.5


@dataclass(frozen=True)
class Split:
    """One split's labels as arrays (row order of its labels.csv)."""

    name: str
    pair_ids: list[str]
    cities: np.ndarray  # (N,) str
    uav_paths: list[Path]
    sat_paths: list[Path]
    position: np.ndarray  # (N, 3) m, world frame of each row's city
    heading_deg: np.ndarray  # (N,)
    tilt_deg: np.ndarray  # (N,)
    sat_xy: np.ndarray  # (N, 2) m, world frame
    rel: np.ndarray  # (N, 3) m, satellite frame (east, north, up)
    water: np.ndarray | None = None  # (N,) share of the UAV image over open water, NaN where unknown; None without the column

    def __len__(self) -> int:
        return len(self.pair_ids)


@dataclass(frozen=True)
class DatasetIndex:
    root: Path
    manifest: dict
    splits: dict[str, Split]

    @property
    def camera(self) -> dict:
        return self.manifest["camera"]

    @property
    def satellite(self) -> dict:
        return self.manifest["satellite"]


def open_dataset(root: str | Path, splits: tuple[str, ...] = SPLITS, check_files: bool = True) -> DatasetIndex:
    """Read and validate ``root``; a clear error for anything not in the format."""
    root = Path(root)
    manifest_path = root / "manifest.json"
    if not manifest_path.exists():
        raise DataNotFoundError(
            f"no dataset at {root} (no manifest.json). Generate one with `python -m xview.sim.generate dataset=<demo|cpu|paper>` "
            "or point data.data_dir at a folder in the format of docs/DATASET.md"
        )
    manifest = read_json(manifest_path)
    for key in ("format_version", "counts", "camera", "satellite"):
        if key not in manifest:
            raise DataError(f"{manifest_path}: missing key {key!r} (see docs/DATASET.md)")
    if not manifest.get("complete", False):
        raise DataError(f"{root} is incomplete (manifest.json says complete: false): its generation was interrupted; run the same generate command again to finish it")
    jitter = float(manifest["satellite"].get("jitter_m", 0.0))
    return DatasetIndex(root, manifest, {s: read_split(root, s, check_files, jitter) for s in splits})


def read_split(root: Path, name: str, check_files: bool = True, jitter_m: float = 0.0) -> Split:
    """One split's labels; ``jitter_m`` is how far crop centres may lie from the look point (DESIGN §2, manifest ``satellite.jitter_m``)."""
    path = root / name / "labels.csv"
    rows = read_csv(path)
    if not rows:
        raise DataError(f"{path} has no rows")
    missing = [c for c in REQUIRED_COLUMNS if c not in rows[0]]
    if missing:
        raise DataError(f"{path}: missing columns {missing} (see docs/DATASET.md)")
    values = np.empty((len(rows), len(_NUMERIC)))
    for i, r in enumerate(rows):
        try:
            values[i] = [float(r[c]) for c in _NUMERIC]
        except ValueError as e:
            raise DataError(f"{path} row {i + 2} ({r['pair_id']}): a value is not a number ({e})") from e
    col = {c: values[:, j] for j, c in enumerate(_NUMERIC)}
    split = Split(
        name=name,
        pair_ids=[r["pair_id"] for r in rows],
        cities=np.array([r["city"] for r in rows]),
        uav_paths=[root / r["uav_image"] for r in rows],
        sat_paths=[root / r["sat_image"] for r in rows],
        position=np.column_stack([col["x"], col["y"], col["z"]]),
        heading_deg=col["heading_deg"],
        tilt_deg=col["tilt_deg"],
        sat_xy=np.column_stack([col["sat_x"], col["sat_y"]]),
        rel=np.column_stack([col["rel_x"], col["rel_y"], col["rel_z"]]),
        water=_optional_share(path, rows, "water"),
    )
    _check_labels(path, split, jitter_m)
    if check_files:
        for paths, column in ((split.uav_paths, "uav_image"), (split.sat_paths, "sat_image")):
            for i, p in enumerate(paths):
                if not p.is_file():
                    raise DataNotFoundError(f"{path} row {i + 2} ({split.pair_ids[i]}): {column} {p} does not exist; regenerate the dataset or fix the row")
    return split


def _optional_share(path: Path, rows: list[dict], column: str) -> np.ndarray | None:
    """An optional column of shares in [0, 1] (empty = unknown, NaN); None where the file has no such column."""
    if column not in rows[0]:
        return None
    out = np.full(len(rows), np.nan)
    for i, r in enumerate(rows):
        if r[column] != "":
            try:
                out[i] = float(r[column])
            except ValueError:
                raise DataError(f"{path} row {i + 2} ({r['pair_id']}): {column}={r[column]!r} is not a number (a share in [0, 1], or empty)") from None
            if not 0 <= out[i] <= 1:
                raise DataError(f"{path} row {i + 2} ({r['pair_id']}): {column}={out[i]} must be a share in [0, 1]")
    return out


def _check_labels(path: Path, s: Split, jitter_m: float = 0.0) -> None:
    """Every row's rel_* must be its pose relative to its satellite centre, and that centre within ``jitter_m`` of the look point (DESIGN §2)."""
    closed_form = G.relative_position(s.position[:, 2], s.heading_deg, s.tilt_deg)  # relative to the look point g
    expected = np.column_stack([s.position[:, :2] - s.sat_xy, s.position[:, 2]])
    off_centre = np.hypot(*(closed_form[:, :2] - expected[:, :2]).T)  # |c − g|
    err = np.maximum(np.abs(s.rel - expected).max(1), np.maximum(off_centre - jitter_m, 0.0))
    bad = np.nonzero(err > LABEL_TOLERANCE_M)[0]
    if bad.size:
        i = int(bad[0])
        where = f"its satellite centre lies {off_centre[i]:.2f} m from the look point (manifest satellite.jitter_m = {jitter_m})" if off_centre[i] > jitter_m + LABEL_TOLERANCE_M else "they are not (x − sat_x, y − sat_y, z)"
        raise DataError(
            f"{path} row {i + 2} ({s.pair_ids[i]}): rel_x, rel_y, rel_z = {s.rel[i].round(3).tolist()} disagree with its pose "
            f"(x, y, z, heading_deg, tilt_deg, sat_x, sat_y): {where}; {bad.size} row(s) disagree. "
            "Fix the labels (docs/DATASET.md) or regenerate the dataset"
        )
    if (np.abs(s.rel[:, :2]) > G.CELL_RANGE_M).any():
        i = int(np.nonzero((np.abs(s.rel[:, :2]) > G.CELL_RANGE_M).any(1))[0][0])
        raise DataError(f"{path} row {i + 2} ({s.pair_ids[i]}): |rel_x|, |rel_y| must be <= {G.CELL_RANGE_M} m (DESIGN §3)")
