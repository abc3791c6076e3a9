"""Progress bars that read well in a terminal and in a log file.

    stream is a TTY  -> a tqdm bar (redrawn in place)
    otherwise        -> :class:`LineProgress`: one plain line every N seconds while something
                        changes, and one at the end; N = ``$MOTIF_PROGRESS_EVERY`` (default 30)

A log of ``make demo > log.txt`` or of a batch job then holds a few lines per bar instead of
thousands of carriage-return redraws. Both have tqdm's interface as motif-rl uses it:
iteration, ``update``, ``n`` (settable), ``total``, ``set_postfix``, ``set_postfix_str``,
``set_description``, ``reset``, ``refresh``, ``write``, ``close`` and the context manager.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterable

EVERY_ENV = "MOTIF_PROGRESS_EVERY"  # seconds between two lines when the output is not a TTY
DEFAULT_EVERY_S = 30.0


def every_seconds() -> float:
    """The line interval: ``$MOTIF_PROGRESS_EVERY`` (seconds > 0) or 30."""
    raw = os.environ.get(EVERY_ENV, "").strip()
    if not raw:
        return DEFAULT_EVERY_S
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise ValueError(
            f"${EVERY_ENV}={raw!r}: expected the seconds between two progress lines (a number "
            "> 0, e.g. 30); unset it for the default"
        )
    return value


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


def progress_bar(
    iterable: Iterable | None = None,
    *,
    desc: str = "",
    total: float | None = None,
    initial: float = 0,
    unit: str = "it",
    disable: bool = False,
    stream=None,
    every_s: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    **tqdm_kwargs,
):
    """A tqdm bar on a TTY, else a :class:`LineProgress` (tqdm-only options are ignored there).

    stream: where it writes (default ``sys.stderr``, as tqdm); every_s: line interval (default
    :func:`every_seconds`); clock: time source of the lines (tests pass a fake one).
    """
    stream = sys.stderr if stream is None else stream
    if _is_tty(stream):
        from tqdm import tqdm

        return tqdm(
            iterable,
            desc=desc,
            total=total,
            initial=initial,
            unit=unit,
            disable=disable,
            file=stream,
            **tqdm_kwargs,
        )
    return LineProgress(
        iterable,
        desc=desc,
        total=total,
        initial=initial,
        unit=unit,
        disable=disable,
        stream=stream,
        every_s=every_seconds() if every_s is None else every_s,
        clock=clock,
    )


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


class LineProgress:
    """tqdm's interface, printing ``desc: n/total unit (p%) | elapsed, rate, eta | postfix``
    lines: at most one per ``every_s`` seconds, only when n or the postfix changed, and a last
    one at :meth:`close`."""

    def __init__(
        self,
        iterable: Iterable | None = None,
        *,
        desc: str = "",
        total: float | None = None,
        initial: float = 0,
        unit: str = "it",
        disable: bool = False,
        stream=None,
        every_s: float = DEFAULT_EVERY_S,
        clock: Callable[[], float] = time.monotonic,
    ):
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)
        self.iterable, self.desc, self.total, self.unit = iterable, desc, total, unit
        self.n, self.initial, self.disable, self.postfix = initial, initial, disable, ""
        self.stream = sys.stderr if stream is None else stream
        self.every_s, self.clock = float(every_s), clock
        self.start_t = self._last_t = clock()
        self._last_state = (self.n, self.postfix)
        self.closed = False

    # -- tqdm's interface -----------------------------------------------------------------
    def __iter__(self):
        if self.iterable is None:
            raise TypeError("this progress bar was made without an iterable")
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __len__(self) -> int:
        return int(self.total or 0)

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: float = 1) -> None:
        self.n += n
        self.refresh()

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = {**(dict(ordered_dict) if ordered_dict else {}), **kwargs}
        self.set_postfix_str(", ".join(f"{k}={_fmt(v)}" for k, v in items.items()), refresh)

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self.postfix = str(s)
        if refresh:
            self.refresh()

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        self.desc = desc or ""
        if refresh:
            self.refresh()

    def reset(self, total: float | None = None) -> None:
        """Back to 0 with a fresh clock (tqdm's ``reset``)."""
        self.n = self.initial = 0
        if total is not None:
            self.total = total
        self.start_t = self._last_t = self.clock()
        self._last_state = (self.n, self.postfix)

    def refresh(self) -> None:
        """Print a line if ``every_s`` passed since the last one and something changed."""
        if self.disable or self.closed:
            return
        now = self.clock()
        if now - self._last_t >= self.every_s and (self.n, self.postfix) != self._last_state:
            self._print(now, final=False)

    def write(self, s: str) -> None:
        print(s, file=self.stream, flush=True)

    def close(self) -> None:
        """The last line (when anything changed since the previous one); idempotent."""
        if self.closed:
            return
        if not self.disable and (self.n, self.postfix) != self._last_state:
            self._print(self.clock(), final=True)
        self.closed = True

    # -- the line -------------------------------------------------------------------------
    def format_line(self, now: float, final: bool = False) -> str:
        elapsed = max(now - self.start_t, 0.0)
        done = self.n - self.initial
        rate = done / elapsed if elapsed > 0 else 0.0
        head = f"{self.desc}: " if self.desc else ""
        if self.total:
            pct = 100 * self.n / self.total
            head += f"{_fmt(self.n)}/{_fmt(self.total)} {self.unit} ({pct:.0f}%)"
        else:
            head += f"{_fmt(self.n)} {self.unit}"
        timing = [f"{_duration(elapsed)} elapsed", f"{rate:.3g} {self.unit}/s"]
        if not final and self.total and rate > 0 and self.n < self.total:
            timing.append(f"~{_duration((self.total - self.n) / rate)} left")
        line = f"{head} | {', '.join(timing)}" + (" | done" if final else "")
        return f"{line} | {self.postfix}" if self.postfix else line

    def _print(self, now: float, final: bool) -> None:
        print(self.format_line(now, final), file=self.stream, flush=True)
        self._last_t, self._last_state = now, (self.n, self.postfix)
