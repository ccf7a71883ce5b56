"""Errors of the replay package.

A `BagError` means "this bag could not be replayed" (exit code 2): its text is one line that
names the file and the problem, printed without a traceback, and the rest of a batch goes on.
"""


class BagError(Exception):
    """A bag cannot be replayed. ``str(err)`` is ``'<path>: <problem>'`` on one line."""

    def __init__(self, path, problem):
        self.path = str(path)
        self.problem = one_line(problem)
        super().__init__(f'{self.path}: {self.problem}')


def one_line(text, limit=2000):
    """Collapse any text (e.g. an exception message) to a single bounded line (long enough for
    two file paths: a repair hint names the bag twice)."""
    flat = ' '.join(str(text).split())
    return flat if len(flat) <= limit else flat[:limit - 3] + '...'


def describe_exception(err):
    """``'TypeName: message'`` on one line, for errors raised inside third-party readers."""
    message = one_line(err)
    name = type(err).__name__
    return f'{name}: {message}' if message else name
