"""The modes of the closed loop: one table, name by code.

The law runs in one of the first three (chosen from the plan's classification); a step whose
mode's own QP failed records ``fallback``. Recorded ``mode`` arrays hold the codes, i.e. the
indices into :data:`MODE_NAMES`.

>>> MODE_NAMES[M_FALLBACK], mode_code("relaxed")
('fallback', 1)
"""

from __future__ import annotations

#: Mode names in the order of their codes.
MODE_NAMES: tuple[str, ...] = ("nominal", "relaxed", "hold", "fallback")
NOMINAL, RELAXED, HOLD, FALLBACK = MODE_NAMES
M_NOMINAL, M_RELAXED, M_HOLD, M_FALLBACK = range(len(MODE_NAMES))

#: The modes a law can be asked to run in (``fallback`` is only ever recorded).
LAW_MODES: tuple[str, ...] = (NOMINAL, RELAXED, HOLD)


def mode_code(name: str) -> int:
    """Return the code of the mode ``name``; ValueError for an unknown name."""
    try:
        return MODE_NAMES.index(name)
    except ValueError:
        raise ValueError(f"unknown mode {name!r}; known modes: {', '.join(MODE_NAMES)}") from None
