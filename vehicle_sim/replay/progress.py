"""A minimal progress bar on stderr, drawn only when stderr is a terminal."""
import sys
import time


class Progress:
    """``update(done)`` redraws at most every ``period`` s; ``close()`` ends the line.

    Disabled (no output at all) when stderr is not a tty, or when ``total`` is below
    ``min_total`` (short jobs need no bar).
    """

    def __init__(self, total, label='', stream=None, min_total=1, period=0.2, width=30):
        self.stream = stream if stream is not None else sys.stderr
        self.total = max(int(total), 1)
        self.label = label
        self.period = period
        self.width = width
        isatty = getattr(self.stream, 'isatty', None)
        self.enabled = bool(isatty and isatty()) and total >= min_total
        self._last = 0.0
        self._start = time.monotonic()
        self._drawn = False

    def update(self, done):
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < self.period and done < self.total:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0)
        filled = int(round(frac * self.width))
        elapsed = now - self._start
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else 0.0
        self._text = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                      f"{100 * frac:5.1f}%  eta {eta:5.1f} s")
        self.stream.write('\r' + self._text)
        self.stream.flush()
        self._drawn = True

    def counting(self, fn):
        """``fn`` wrapped for a per-item callback: the bar steps aside while fn prints its
        line, then shows one more item done."""
        done = [0]

        def wrapped(*args):
            self.clear()
            done[0] += 1
            try:
                return fn(*args)
            finally:
                self.update(done[0])
        return wrapped

    def clear(self):
        """Wipe the bar off its line (to print a line of text there); the next update redraws it."""
        if self.enabled and self._drawn:
            self.stream.write('\r' + ' ' * len(self._text) + '\r')
            self.stream.flush()
            self._drawn = False
            self._last = 0.0

    def close(self):
        if self.enabled and self._drawn:
            self.stream.write('\n')
            self.stream.flush()
            self._drawn = False
