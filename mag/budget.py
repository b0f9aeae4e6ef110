"""Budgets: memory estimates checked before computing, and the size limits of input files.

The memory budget is ``--max-memory`` on the command line, :func:`memory_limit` in the API, and
defaults to :data:`DEFAULT_FRACTION` of the machine's physical memory. Estimates are upper bounds
of the large arrays (pairs x samples x per-sample values, tuples x per-tuple values), in bytes.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
from collections.abc import Iterator
from pathlib import Path

from mag.exceptions import BudgetError, InputFileError, UsageError

DEFAULT_FRACTION = 0.5
"""Default memory budget as a fraction of the machine's physical memory."""
MAX_INPUT_BYTES = 64 * 2**20
"""Largest input file (YAML, CSV) read [bytes]."""
MAX_YAML_ALIASES = 100
"""Most YAML aliases (``*name``) in one file."""
MAX_YAML_NODES = 1_000_000
"""Most YAML nodes of a file once its aliases are expanded."""
FLOAT = 8
"""Bytes per float64."""
MEASURES = 10
"""Manipulability measures kept per pair and sample (len(mag.scoring.measures.MEASURES), checked by a test)."""
MAX_DECOMPRESSED_BYTES = MAX_INPUT_BYTES
"""Largest total of the arrays of a compressed input (``.npz``) once decompressed [bytes]: the same limit as a
file's own size (a trajectory of 100 000 samples with poses, twists and accelerations needs about 25 MB)."""
READ_COPIES = 4
"""Upper bound of the copies of an input array held while it is read and checked (the array as stored, as
float64, the checked copy, the read-only record)."""

_limit: contextvars.ContextVar[int | None] = contextvars.ContextVar("mag_max_memory", default=None)


def machine_memory() -> int:
    """Physical memory of the machine [bytes] (4 GiB when the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 4 * 2**30


def max_memory() -> int:
    """The memory budget in force [bytes]."""
    value = _limit.get()
    return value if value is not None else int(DEFAULT_FRACTION * machine_memory())


@contextlib.contextmanager
def memory_limit(limit: int | str | None) -> Iterator[int]:
    """Set the memory budget (bytes, or a size such as ``"2G"``, ``"500M"``) for the enclosed calls."""
    value = None if limit is None else parse_size(limit)
    token = _limit.set(value)
    try:
        yield max_memory()
    finally:
        _limit.reset(token)


_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "kib": 2**10, "m": 2**20, "mb": 2**20, "mib": 2**20,
          "g": 2**30, "gb": 2**30, "gib": 2**30, "t": 2**40, "tb": 2**40, "tib": 2**40}


def parse_size(text: int | str) -> int:
    """Bytes of ``text``: an integer, or a number with a unit K, M, G, T (powers of 1024)."""
    if isinstance(text, bool):
        raise UsageError(f"got {text!r}; expected a size such as 2G or 500M", field="--max-memory")
    if isinstance(text, int):
        value = float(text)
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*", str(text))
        if not m or m.group(2).lower() not in _UNITS:
            raise UsageError(f"got {text!r}; expected a size such as 2G or 500M", field="--max-memory")
        value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value >= 2**20 or value > 2**50:
        raise UsageError(f"got {text!r}; expected a size between 1M and 1P", field="--max-memory")
    return int(value)


def human(n: float) -> str:
    """A byte count as ``1.5 GiB``."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def check(estimate: float, what: str, source: str | Path | None = None) -> None:
    """Raise :class:`BudgetError` when ``estimate`` [bytes] exceeds the budget."""
    limit = max_memory()
    if estimate > limit:
        raise BudgetError(f"{what} would need about {human(estimate)}, more than the memory budget "
                          f"{human(limit)}; expected a smaller problem or a larger --max-memory", source=source)


def pair_series_bytes(candidates: int, branches: int, samples: int, nq: int, nv: int) -> float:
    """Upper bound of the per-(candidate, branch) series arrays [bytes].

    Per pair and sample: q, qd, qdd, tau, a 6 x nv Jacobian, CN, D, P, the MEASURES manipulability measures
    (+ the same again for temporaries); per candidate and sample: the EE path (pose, twist, acceleration: 40 floats).
    """
    per_pair = nq + 3 * nv + 6 * nv + 3 + MEASURES
    return FLOAT * samples * (2.0 * candidates * branches * per_pair + 40.0 * candidates)


UNIT_CANDIDATES = 16
"""Candidates per work unit (:data:`mag.scoring.series.CHUNK`)."""


def streamed_series_bytes(candidates: int, branches: int, samples: int, nq: int, nv: int) -> float:
    """Upper bound of the series kept when the joint arrays are streamed [bytes]
    (docs/method.md#bounded-memory): D and P per pair and sample, twice (the units' parts and the
    joined arrays, while they are joined), and two work units' whole series (one computed, one
    received)."""
    unit = pair_series_bytes(min(candidates, UNIT_CANDIDATES), branches, samples, nq, nv)
    return FLOAT * samples * 4.0 * candidates * branches + 2.0 * unit


def grid_bytes(points: int, vertices: int) -> float:
    """Upper bound of the point-in-outline test of a candidate grid [bytes]."""
    return FLOAT * points * (12.0 * vertices + 10.0)


def tuple_bytes(tuples: int, arms: int, samples: int, min_norm: bool) -> float:
    """Upper bound of the tuple arrays of a scene [bytes] (min-norm keeps a power series per arm)."""
    per = 4 * arms * 8 + 16 * FLOAT + (arms * samples * FLOAT if min_norm else 0)
    return float(tuples) * per


def check_file_size(path: Path) -> None:
    """Raise :class:`InputFileError` for an input file larger than :data:`MAX_INPUT_BYTES`."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise InputFileError(f"cannot read: {exc.strerror}", source=path) from None
    if size > MAX_INPUT_BYTES:
        raise InputFileError(f"{human(size)}; expected an input file of at most {human(MAX_INPUT_BYTES)}",
                             source=path)


def check_decompressed(sizes: dict[str, int], path: Path) -> None:
    """Check the arrays of a compressed input before reading them: ``sizes`` maps each member to its
    size once decompressed [bytes] (from the archive's directory and the arrays' headers).

    Raises:
        InputFileError: together more than :data:`MAX_DECOMPRESSED_BYTES` (naming the largest member).
        BudgetError: reading them (:data:`READ_COPIES` copies) would exceed the memory budget.
    """
    if not sizes:
        return
    total = sum(sizes.values())
    largest = max(sizes, key=lambda k: sizes[k])
    if total > MAX_DECOMPRESSED_BYTES:
        also = f" ({human(total)} with the other arrays)" if human(total) != human(sizes[largest]) else ""
        raise InputFileError(f"{human(sizes[largest])} once decompressed{also}; expected the arrays of an input "
                             f"file to be at most {human(MAX_DECOMPRESSED_BYTES)} decompressed", source=path,
                             field=largest)
    check(float(READ_COPIES * total), f"reading array {largest!r} ({human(sizes[largest])} decompressed)",
          source=path)
