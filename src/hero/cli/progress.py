"""A percent progress bar for one episode, shared by the reach commands."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm


@contextmanager
def percent_bar(desc: str) -> Iterator[tuple[tqdm, Callable[[float], None]]]:
    """A 0–100 % bar on stderr and the ``progress(fraction)`` callback that advances it."""
    with tqdm(
        total=100,
        desc=desc,
        unit="%",
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {elapsed}<{remaining}",
        mininterval=0.5,
    ) as bar:

        def progress(frac: float) -> None:
            pct = int(frac * 100)
            if pct > bar.n:
                bar.update(pct - bar.n)

        yield bar, progress
