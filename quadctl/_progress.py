"""The one progress reporter of quadctl (optimizers, tuning runs, the chapter-5 study).

A :class:`Progress` shows a ``tqdm`` bar when ``tqdm`` is installed and
standard error is a terminal, writes plain lines to standard error
otherwise, and is silent when disabled.  An optimizer's ``progress=True``
asks for the bar in any case (``tqdm`` needed), ``progress=<a tqdm-like
class>`` for that bar, and ``disp=True`` for scipy's one line per iteration
on standard output.  It never touches anything but the streams it writes
to.

Examples
--------
>>> import io
>>> out = io.StringIO()
>>> with Progress("tune pso", total=2, stream=out) as bar:
...     bar.update(1, best=0.5)
...     bar.update(2, best=0.25)
>>> [line.split(",")[:2] for line in out.getvalue().splitlines()]
[['tune pso: iteration 1/2', ' best cost 0.5'], ['tune pso: iteration 2/2', ' best cost 0.25']]
>>> Progress("quiet", enabled=False, stream=out).write("never shown")
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Progress of a task with a known number of steps, and messages about it.

    Parameters
    ----------
    label : str
        Name of the task, shown before every line (``"tune apso"``).
    total : int, optional
        Number of steps :meth:`update` counts towards (none: messages only).
    enabled : bool
        ``False`` makes every method a no-op.
    stream : file-like, optional
        Where to write (default: ``sys.stderr`` at the time of writing).
        A bar is drawn only when the stream is a terminal.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> log = Progress("quadctl reproduce", stream=out)
    >>> log.write("section 5.1 PID")
    >>> out.getvalue().startswith("[quadctl reproduce ") and out.getvalue().endswith("] section 5.1 PID\\n")
    True
    """

    def __init__(self, label: str, total: int | None = None, *, enabled: bool = True,
                 stream=None, bar="auto", disp: bool = False):
        if total is not None and (not isinstance(total, int) or total < 0):
            raise ValueError(f"total must be a non-negative int or None, got {total!r}")
        self.label = str(label)
        self.total = total
        self.disp = bool(disp)
        self.enabled = bool(enabled) or self.disp
        self._stream = stream
        self._bar = None
        self._lines = bar == "auto"  # plain lines where no bar is drawn
        self._t0 = time.perf_counter()
        if not bool(enabled):
            return
        if bar is True:  # asked for: tqdm must be there
            try:
                from tqdm.auto import tqdm
            except ImportError as e:
                raise ImportError("progress=True needs tqdm (pip install tqdm)") from e
            self._bar = tqdm(total=total, desc=self.label)
        elif callable(bar):  # a tqdm-like class of the caller's
            self._bar = bar(total=total, desc=self.label)
        elif bar == "auto" and total and self._isatty():
            try:
                from tqdm.auto import tqdm
            except ImportError:
                pass
            else:
                self._bar = tqdm(total=total, desc=self.label, leave=False, file=self.stream)
        elif bar not in ("auto", None, False):
            raise TypeError(f"progress must be None, a bool or a tqdm-like class, got {bar!r}")

    @classmethod
    def of(cls, progress, label: str) -> Progress:
        """``progress`` itself if it is a :class:`Progress`, else a new one enabled by ``bool(progress)``.

        Examples
        --------
        >>> Progress.of(False, "study").enabled, Progress.of(None, "study").enabled
        (False, False)
        """
        if isinstance(progress, cls):
            return progress
        return cls(label, enabled=bool(progress))

    @property
    def stream(self):
        """The stream written to."""
        return self._stream if self._stream is not None else sys.stderr

    @property
    def elapsed(self) -> float:
        """Seconds since the reporter was created."""
        return time.perf_counter() - self._t0

    def _isatty(self) -> bool:
        try:
            return bool(self.stream.isatty())
        except (AttributeError, ValueError):
            return False

    def _emit(self, text: str, end: str = "\n") -> None:
        s = self.stream
        s.write(text + end)
        s.flush()

    def write(self, message: str) -> None:
        """One message line, ``[label elapsed s] message`` (above the bar, if one is drawn)."""
        if not self.enabled:
            return
        line = f"[{self.label} {self.elapsed:6.1f} s] {message}"
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            self._emit(line)

    def update(self, n: int, best: float | None = None, mean: float | None = None,
               diversity: float | None = None) -> None:
        """Step ``n`` of :attr:`total` is done; ``best`` is the best cost so far.

        Without a bar, a line is written every tenth of the total and at the end.
        With ``disp``, one line per step on standard output with the best and
        mean cost and the swarm's ``diversity`` (scipy's ``disp``).
        """
        if not self.enabled:
            return
        if self.disp:
            print(f"{self.label} iter {n:4d}: best f = {best:.6g}, mean f = {mean:.6g}, "
                  f"diversity = {diversity:.3g}")
        if self._bar is not None:
            if hasattr(self._bar, "n") and hasattr(self._bar, "refresh"):
                self._bar.n = n
                if best is not None and hasattr(self._bar, "set_postfix"):
                    self._bar.set_postfix(best=f"{best:.4g}", refresh=False)
                self._bar.refresh()
            else:  # a minimal tqdm-like class: update(k) advances by k
                self._bar.update(1)
            return
        if not self._lines:
            return
        total = self.total or 0
        if total and not (n % max(1, total // 10) == 0 or n == total):
            return
        of = f"/{total}" if total else ""
        cost = f", best cost {best:.5g}" if best is not None else ""
        end = "\r" if self._isatty() else "\n"
        self._emit(f"{self.label}: iteration {n}{of}{cost}, {self.elapsed:.1f} s", end=end)

    def close(self) -> None:
        """Remove the bar (or end the line a terminal was rewriting)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and self._lines and self.total and self._isatty():
            self._emit("")

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
