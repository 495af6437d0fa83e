"""Output folders checked before any work, and files replaced only where we wrote them.

The command line and the reproduction report write their results into a
folder the user names.  :func:`writable_folder` checks it *before* the
(possibly long) computation starts, so a typo or a read-only location fails
in the first second, not after the run.

A :class:`Manifest` (``.quadctl-manifest.json`` in the folder) lists the
files quadctl wrote there with their SHA-256: a later run replaces those
(and says so), never a file the user put there or edited since.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = writable_folder(pathlib.Path(d) / "new" / "out")
...     p.is_dir()
True
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

__all__ = ["writable_folder", "writable_file", "Manifest", "MANIFEST", "check_replaceable"]

MANIFEST = ".quadctl-manifest.json"
"""The name of a folder's manifest of the files quadctl wrote there."""


def writable_file(path, name: str) -> Path:
    """Check, before any work, that a file can be written at ``path``: not a folder,
    in a folder that exists (or can be created) and is writable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     writable_file(d, "--save")                    # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    IsADirectoryError: --save: ... is a folder, not a file
    """
    if not isinstance(path, (str, os.PathLike)) or (isinstance(path, str) and not path.strip()):
        raise TypeError(f"{name} must be a file path, got {path!r}")
    p = Path(path).expanduser()
    if p.is_dir():
        raise IsADirectoryError(f"{name}: {p} is a folder, not a file")
    writable_folder(p.parent if str(p.parent) else ".", name)
    return p


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Manifest:
    """The files quadctl wrote in a folder (``.quadctl-manifest.json``), with their hashes.

    Parameters
    ----------
    folder : str or os.PathLike

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     m = Manifest(d)
    ...     p = pathlib.Path(d) / "a.csv"
    ...     _ = p.write_text("1,2")
    ...     m.record(p)
    ...     mine = m.ours([p])
    ...     _ = p.write_text("1,2,3")                      # edited by the user
    ...     mine, Manifest(d).ours([p])
    ([...a.csv')], [])
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            self.files = {str(k): str(v) for k, v in data.get("files", {}).items()}
        except (OSError, ValueError, AttributeError):
            self.files = {}

    def _key(self, path) -> str:
        return Path(path).resolve().relative_to(self.folder.resolve()).as_posix()

    def record(self, *paths) -> None:
        """Note files just written (their current content) and save the manifest."""
        for p in paths:
            self.files[self._key(p)] = _digest(Path(p))
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"written_by": "quadctl", "files": self.files}, indent=1,
                                  sort_keys=True), encoding="utf-8")
        os.replace(tmp, self.path)

    def ours(self, paths) -> list:
        """Those of ``paths`` that exist and that quadctl wrote, unchanged since."""
        out = []
        for p in paths:
            p = Path(p)
            if not p.is_file():
                continue
            try:
                key = self._key(p)
            except ValueError:
                continue
            if self.files.get(key) == _digest(p):
                out.append(p)
        return out

    def forget(self, *paths) -> None:
        """Drop files (removed by the caller) from the manifest and save it."""
        for p in paths:
            self.files.pop(self._key(p), None)
        self.record()


def check_replaceable(paths, name: str, overwrite: bool = False) -> list:
    """The existing files among ``paths``, checked before any work: each must be one
    that quadctl wrote and that is unchanged since (its folder's :class:`Manifest`),
    unless ``overwrite``.

    Returns
    -------
    list of pathlib.Path
        The files that will be replaced.

    Raises
    ------
    FileExistsError
        A file quadctl did not write, or one edited since (the message lists them
        and names ``name``).
    IsADirectoryError
        One of ``paths`` is a folder.
    """
    paths = [Path(p) for p in paths]
    for p in paths:
        if p.is_dir():
            raise IsADirectoryError(f"{name}: {p} is a folder, not a file")
    existing = [p for p in paths if p.exists() or p.is_symlink()]
    if overwrite or not existing:
        return existing
    mine = set()
    for folder in {p.parent for p in existing}:
        mine.update(Manifest(folder).ours([p for p in existing if p.parent == folder]))
    foreign = [p for p in existing if p not in mine]
    if foreign:
        raise FileExistsError(
            f"{name}: {', '.join(str(p) for p in foreign)} exist and were not written by "
            f"quadctl (or were edited since): move them, choose another folder, or replace "
            f"them anyway (overwrite=True, --overwrite)")
    return existing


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
