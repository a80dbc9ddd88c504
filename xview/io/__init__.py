"""Files that are never half-written, and reads that fail with the file's name.

Every long job writes through these: data goes to a temporary name in the
same folder and is renamed into place, so an interrupted run leaves either the
whole file or nothing under its final name.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from xview.errors import DataError, DataNotFoundError


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def command_line(prog: str, argv: Sequence[str] | None = None) -> str:
    """The shell command that made a table: ``prog`` and its arguments (``sys.argv[1:]`` where ``argv`` is None), quoted."""
    import shlex
    import sys

    return " ".join([prog, *(shlex.quote(str(a)) for a in (sys.argv[1:] if argv is None else argv))])


def print_or_write(text: str, out: str | os.PathLike | None) -> str:
    """Print ``text`` (``out`` None) or write it to ``out`` atomically; returns it."""
    if out is None:
        print(text, end="")
    else:
        atomic_write_bytes(out, text.encode())
    return text


def write_image(path: str | os.PathLike, image: np.ndarray, png_compression: int = 1) -> None:
    """Write an RGB (H, W, 3), RGBA (H, W, 4), grey (H, W) or 16-bit image; PNG unless the suffix says otherwise."""
    path = Path(path)
    if image.ndim == 3 and image.shape[2] == 4:
        data = image[..., [2, 1, 0, 3]]  # RGBA -> OpenCV's BGRA
    else:
        data = image[..., ::-1] if image.ndim == 3 and image.shape[2] == 3 else image
    params = [cv2.IMWRITE_PNG_COMPRESSION, png_compression] if path.suffix.lower() == ".png" else []
    ok, buf = cv2.imencode(path.suffix or ".png", np.ascontiguousarray(data), params)
    if not ok:
        raise OSError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def read_image(path: str | os.PathLike, *, unchanged: bool = False, grey: bool = False) -> np.ndarray:
    """Read an image as RGB uint8 (or as stored with ``unchanged``; or as grey (H, W) uint8 with ``grey``, the same pixels
    as ``cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)`` of its RGB read); a clear error if it cannot be."""
    if grey and unchanged:
        raise ValueError("read_image: grey and unchanged exclude each other")
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"image file not found: {path}")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED if unchanged else cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"image file cannot be decoded (corrupt or not an image): {path}")
    if grey:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)  # not IMREAD_GRAYSCALE: its decoder's grey differs from cvtColor's
    if image.ndim == 3:
        image = image[..., ::-1] if image.shape[2] == 3 else image[..., [2, 1, 0, 3]]
    return np.ascontiguousarray(image)


def prefetched(fn: Callable[[Any], Any], items: Iterable[Any], depth: int = 16) -> Iterator[Any]:
    """``fn(item)`` for each item, in order, computed ``depth`` items ahead on a thread of its own: a flight's frames are
    decoded while the VO tracks the frame before (``cv2.imread`` releases the GIL), as a camera delivers its frames
    while the VO works. An exception in ``fn`` is raised here, at its item; closing the iterator stops the thread."""
    import queue
    import threading

    q: queue.Queue = queue.Queue(maxsize=max(1, depth))
    stop = threading.Event()
    done = object()

    def put(value: tuple) -> bool:  # False once the consumer has stopped: every put gives up then, the last ones too
        while not stop.is_set():
            try:
                q.put(value, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put((True, fn(item))):
                    return
            put((True, done))
        except BaseException as e:  # handed to the consumer, raised at its item
            put((False, e))

    thread = threading.Thread(target=work, name="prefetch", daemon=True)
    thread.start()
    try:
        while True:
            ok, value = q.get()
            if not ok:
                raise value
            if value is done:
                return
            yield value
    finally:
        stop.set()
        thread.join()


def write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"file not found: {path}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DataError(f"{path} is not valid JSON ({e})") from e


def write_csv(path: str | os.PathLike, columns: Sequence[str], rows: Iterable[Mapping[str, Any] | Sequence[Any]]) -> None:
    """Write rows (dicts keyed by ``columns`` or sequences in their order) atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_fmt(row[c]) for c in columns] if isinstance(row, Mapping) else [_fmt(v) for v in row])
    atomic_write_bytes(path, buf.getvalue().encode())


def read_csv(path: str | os.PathLike) -> list[dict[str, str]]:
    path = Path(path)
    if not path.is_file():
        raise DataNotFoundError(f"file not found: {path}")
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6f}"
    return str(v)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]], align: str | None = None) -> str:
    """A Markdown table: ``header``'s cells, then one line a row (cells as ``str``, an empty one as ``| |``), every column
    left-aligned unless ``align`` gives one of ``l``, ``r``, ``c`` per column. The one place the reports join a table."""
    if align is not None and len(align) != len(header):
        raise ValueError(f"markdown_table: align {align!r} has {len(align)} columns, the header {len(header)}")
    rule = {"l": "---", "r": "---:", "c": ":---:"}
    line = lambda cells: "|" + "|".join(f" {c} " if c else " " for c in map(str, cells)) + "|"  # noqa: E731
    lines = [line(header), "|" + "|".join(rule[a] for a in (align or "l" * len(header))) + "|"]
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"markdown_table: a row of {len(row)} cells under a header of {len(header)}: {row!r}")
        lines.append(line(row))
    return "\n".join(lines)
