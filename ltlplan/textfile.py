"""Reading a text input file (workspace, spec, clearances table, GeoJSON): one set of rules.

UTF-8, with or without a byte-order mark; UTF-16 or UTF-32 with one (PowerShell's ``>``
writes UTF-16 with a BOM); anything else, Latin-1 included, is an :class:`InputError` that
names the file and the encoding to save it in. Guessing a legacy encoding would turn a
Latin-1 name into a different name than the one its author typed, silently.
"""

from __future__ import annotations

import codecs
from pathlib import Path

from ltlplan.exceptions import InputError

__all__ = ["decode_text", "read_text", "sniff_text"]

# UTF-32 LE before UTF-16 LE: its BOM starts with UTF-16 LE's
_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"),
         (codecs.BOM_UTF8, "utf-8-sig"), (codecs.BOM_UTF16_LE, "utf-16"),
         (codecs.BOM_UTF16_BE, "utf-16"))

_SAVE_AS = "UTF-8 (UTF-16 or UTF-32 only with a byte-order mark)"


def _encoding(raw: bytes) -> str:
    return next((enc for bom, enc in _BOMS if raw.startswith(bom)), "utf-8")


def decode_text(raw: bytes, path: str, kind: str = "file") -> str:
    """Return the text of a file's bytes ``raw`` by the rules above; ``path`` and ``kind``
    (``workspace``, ``spec``) name the file in the InputError.

    >>> decode_text("a: 1".encode("utf-16"), "w.yaml")
    'a: 1'
    >>> decode_text("# caf\\xe9".encode("latin-1"), "s.ltl", "spec")
    Traceback (most recent call last):
    ...
    ltlplan.exceptions.InputError: s.ltl: not a text file in UTF-8 (byte 0xe9 on line 1 is \
not UTF-8); save the spec as UTF-8 (UTF-16 or UTF-32 only with a byte-order mark)
    """
    encoding = _encoding(raw)
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as err:
        if encoding != "utf-8":
            why = f"it starts with a {encoding.upper()} byte-order mark but is not {encoding}"
        else:
            line = raw[:err.start].count(b"\n") + 1
            why = f"byte 0x{raw[err.start]:02x} on line {line} is not UTF-8"
        raise InputError(f"{path}: not a text file in UTF-8 ({why}); save the {kind} as "
                         f"{_SAVE_AS}") from None
    if "\x00" in text:
        raise InputError(f"{path}: not a text file (it holds NUL bytes); save the {kind} as "
                         f"{_SAVE_AS}")
    return text


def read_text(path: str | Path, kind: str = "file") -> str:
    """Return the text of the file at ``path`` (:func:`decode_text`); a file that cannot be
    read is an InputError naming it as the ``kind`` it was to be."""
    try:
        raw = Path(path).read_bytes()
    except OSError as err:
        raise InputError(f"{path}: cannot read the {kind}: {err.strerror or err}") from None
    return decode_text(raw, str(path), kind)


def sniff_text(head: bytes) -> str:
    """Return the first bytes of a file as text, by its byte-order mark, for telling formats
    apart (undecodable bytes, a character cut at the end, become U+FFFD).

    >>> sniff_text("{\\"type\\": 1}".encode("utf-16"))
    '{"type": 1}'
    """
    return codecs.decode(head, _encoding(head), "replace").lstrip("\ufeff")
