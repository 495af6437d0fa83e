"""Output folders checked before any work: creatable, a folder, writable.

The command line and the reproduction report write their results into a
folder the user names.  :func:`writable_folder` checks it *before* the
(possibly long) computation starts, so a typo or a read-only location fails
in the first second, not after the run.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = writable_folder(pathlib.Path(d) / "new" / "out")
...     p.is_dir()
True
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["writable_folder"]


def writable_folder(path, name: str = "out") -> Path:
    """Create ``path`` (and its parents) if needed and check that files can be written in it.

    Parameters
    ----------
    path : str or os.PathLike
        The folder.
    name : str
        How the caller calls the argument (``"--out"``, ``"out"``), for messages.

    Returns
    -------
    pathlib.Path
        The folder (created if it did not exist).

    Raises
    ------
    TypeError
        If ``path`` is not a str or path-like.
    NotADirectoryError
        If ``path`` (or one of its parents) is a file.
    PermissionError, OSError
        If the folder cannot be created or a file cannot be written in it;
        the message names ``name``, the path and the reason.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.NamedTemporaryFile() as f:
    ...     writable_folder(f.name, "--out")    # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    NotADirectoryError: --out: ... is a file, not a folder
    """
    if not isinstance(path, (str, os.PathLike)) or (isinstance(path, str) and not path.strip()):
        raise TypeError(f"{name} must be a folder path, got {path!r}")
    p = Path(path).expanduser()
    if p.exists() and not p.is_dir():
        raise NotADirectoryError(f"{name}: {p} is a file, not a folder")
    for parent in p.parents:
        if parent.exists() and not parent.is_dir():
            raise NotADirectoryError(f"{name}: {parent} (a parent of {p}) is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise type(exc)(f"{name}: cannot create the folder {p}: {exc.strerror or exc}") from None
    try:
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise type(exc)(f"{name}: cannot write into the folder {p}: {exc.strerror or exc}") \
            from None
    return p
