"""Atomic file output and JSON without NaN, shared by every writer."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from ltlplan.exceptions import InputError

if TYPE_CHECKING:
    from typing_extensions import Self


def json_safe(value):
    """Return ``value`` with NaN and infinities replaced by None, recursively.

    >>> json_safe({"a": float("nan"), "b": [1.0, float("inf")]})
    {'a': None, 'b': [1.0, None]}
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def dumps(value, indent: int | None = 2) -> str:
    """Return strict JSON (no NaN) for ``value``."""
    return json.dumps(json_safe(value), indent=indent, allow_nan=False)


def write_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file renamed when complete.

    A reader never sees a half-written file, and a failure leaves no file behind.
    """
    with Staging() as stage:
        stage.text(path, text)
        stage.commit()
    return Path(path)


class Staging:
    """Outputs written to temporary names, renamed into place together once all are complete.

    A failure before :meth:`commit` leaves every output location as it was.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with Staging() as stage:
    ...     _ = stage.text(d / "a.txt", "hello")
    ...     stage.commit()
    >>> (d / "a.txt").read_text()
    'hello'
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path(self, final: str | Path) -> Path:
        """Return a temporary path beside ``final`` (same suffix) for a writer to fill."""
        final = Path(final)
        directory = final.parent if str(final.parent) else Path(".")
        if not directory.is_dir():
            raise InputError(f"{final}: the folder {directory} does not exist")
        if final.is_dir():
            raise InputError(f"{final}: is a folder; remove it or write elsewhere")
        fd, tmp = tempfile.mkstemp(prefix=f".{final.stem}.", suffix=final.suffix, dir=directory)
        os.close(fd)
        self._pending.append((Path(tmp), final))
        return Path(tmp)

    def text(self, final: str | Path, text: str) -> Path:
        """Stage ``text`` for ``final``; return ``final``."""
        with open(self.path(final), "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        return Path(final)

    def commit(self) -> None:
        """Rename every staged file into place."""
        mask = os.umask(0)
        os.umask(mask)
        for tmp, final in self._pending:
            os.chmod(tmp, 0o666 & ~mask)
            os.replace(tmp, final)
        self._pending.clear()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        for tmp, _ in self._pending:
            if tmp.exists():
                tmp.unlink()
        self._pending.clear()
