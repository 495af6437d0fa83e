"""Compile CasADi Functions to C shared libraries, cached on disk.

:func:`c_source` returns the C code CasADi generates for a Function as a
string (no files written, no change of working directory).
:func:`compile_function` hashes that source together with the compiler, its
flags, the CPU it resolves ``-march=native`` to and the CasADi version, and
stores the shared library as ``<cache>/<name>_<hash>.so`` with its SHA-256 in
``<name>_<hash>.sha256``; later processes reuse it.  The cache folder is
``$QUADCTL_CACHE`` or ``~/.cache/quadctl``.

The cache never makes a computation fail: :func:`compile_function` returns
``None`` (the caller then runs CasADi's virtual machine, which computes the
same numbers) when

- no C compiler is found (or ``$QUADCTL_NO_COMPILE`` is set): silently;
- the cache folder cannot be created or written: one ``RuntimeWarning`` per
  folder, naming it and the reason;
- the compiler fails, or what it built does not load: one ``RuntimeWarning``
  per Function, and no second attempt in the same process.

A cached library that is damaged (truncated, corrupt: its digest does not
match, so it never reaches the dynamic loader, where a truncated file kills
the process with SIGBUS), does not load (another architecture) or holds
another Function is deleted and rebuilt once, silently.

Several threads and processes may compile at once.  Each build happens in a
private folder inside the cache; the library is loaded from there and then
moved to its final name with :func:`os.replace` (digest first), so no reader
ever sees half a file and no other process can take a library away from its
builder.  Within a process, one lock per library makes concurrent callers
wait for a single build.
"""

from __future__ import annotations

import hashlib
import math
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import warnings
from functools import lru_cache
from pathlib import Path

import casadi as ca

__all__ = ["compiler", "compile_function", "compile_library", "build_library", "is_cached",
           "Build", "rent_file", "read_rent", "add_rent",
           "cache_dir", "c_source", "emit_c", "c_prelude", "lane_source", "calls_a_function",
           "Callees"]


def calls_a_function(fn: ca.Function) -> bool:
    """Whether an SX Function calls another Function (an MPC's QP solver): such an
    expression is not rewritten, and :func:`emit_c` translates it only with a
    :class:`Callees` (the callee's C is CasADi's own)."""
    return any(fn.instruction_id(k) == ca.OP_CALL for k in range(fn.n_instructions()))

_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-fPIC", "-shared")
"""Compiler flags of every library.  ``-ffp-contract=off``: no product and sum
fused into one FMA, so compiled code computes what CasADi's VM computes, bit
for bit; ``-fno-math-errno``: ``sqrt`` as one instruction (the same IEEE
result)."""
_GUARD = threading.RLock()  # guards the tables below
_LOCKS: dict[str, threading.Lock] = {}  # library path -> its build lock
_WARNED: set = set()  # what has been warned about in this process


def _after_fork() -> None:  # a forked child has only the forking thread: no lock is held
    global _GUARD
    _GUARD = threading.RLock()
    _LOCKS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def cache_dir() -> Path:
    """The cache folder: ``$QUADCTL_CACHE``, else ``~/.cache/quadctl``.

    Only the path; nothing is created (that happens on the first build).
    """
    env = os.environ.get("QUADCTL_CACHE")
    if env:
        return Path(env).expanduser()
    try:
        home = Path.home()
    except (RuntimeError, KeyError):  # no HOME and no passwd entry
        home = Path(tempfile.gettempdir())
    return home / ".cache" / "quadctl"


def compiler() -> str | None:
    """The C compiler used for code generation, or ``None``."""
    if os.environ.get("QUADCTL_NO_COMPILE"):
        return None
    return _which(os.environ.get("CC"), os.environ.get("PATH"))


@lru_cache(maxsize=8)
def _which(cc_env, path):
    for cc in (cc_env, "cc", "gcc", "clang"):
        if cc and shutil.which(cc, path=path):
            return shutil.which(cc, path=path)
    return None


def c_source(fun: ca.Function) -> str:
    """The C source CasADi generates for ``fun``, as a string.

    Parameters
    ----------
    fun : casadi.Function

    Returns
    -------
    str
        A self-contained C file defining ``fun`` with CasADi's external
        interface (``<name>``, ``<name>_work``, ...).

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> src = c_source(ca.Function("twice", [x], [2 * x]))
    >>> "int twice(" in src
    True
    """
    if not isinstance(fun, ca.Function):
        raise TypeError(f"fun must be a casadi.Function, got {type(fun).__name__}")
    gen = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False})
    gen.add(fun)
    return gen.dump()


@lru_cache(maxsize=8)
def _target(cc: str) -> str:
    """What the compiler makes of ``_FLAGS`` on this machine (version, CPU features).

    A cache folder shared between machines (an NFS home) must not hand a
    library built for one CPU to another: ``-march=native`` code loads there
    but dies on the first unknown instruction.
    """
    try:
        r = subprocess.run([cc, *_FLAGS, "-###", "-E", "-x", "c", os.devnull],
                           capture_output=True, text=True, timeout=30)
        return r.stderr + r.stdout
    except (OSError, subprocess.SubprocessError):
        return platform.machine() + platform.processor()


def _warn_once(key, message: str) -> None:
    with _GUARD:
        if key in _WARNED:
            return
        _WARNED.add(key)
    warnings.warn(message, RuntimeWarning, stacklevel=3)


def _lock_for(path: Path) -> threading.Lock:
    with _GUARD:
        return _LOCKS.setdefault(str(path), threading.Lock())


def _writable(folder: Path) -> str | None:
    """``None`` if libraries can be written into ``folder``, else the reason."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=folder)
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        return e.strerror or type(e).__name__
    return None


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _intact(so: Path) -> bool:
    """Whether ``so`` is the complete file its build wrote (checked against its digest).

    A truncated shared library must never reach ``dlopen``: the loader maps
    the pages its header promises and the process dies of SIGBUS.
    """
    try:
        return so.with_suffix(".sha256").read_text().strip() == _digest(so)
    except (OSError, UnicodeDecodeError):
        return False


def _load(fun: ca.Function, so: Path, why: list | None = None) -> ca.Function | None:
    """The Function in library ``so``, or ``None`` if it is damaged, does not load
    or is another Function (then the reason is appended to ``why``)."""
    why = [] if why is None else why
    if not _intact(so):
        why.append("its digest does not match")
        return None
    try:
        lib = ca.external(fun.name(), str(so))
    except RuntimeError as e:  # the loader's own words, without CasADi's search-path notes
        tag = f"Error code: {so}:"
        line = next((ln for ln in str(e).splitlines() if ln.strip().startswith(tag)), "")
        why.append(line.strip()[len(tag):].strip() or "the dynamic loader refused it")
        return None
    same = (lib.n_in() == fun.n_in() and lib.n_out() == fun.n_out()
            and all(lib.sparsity_in(i) == fun.sparsity_in(i) for i in range(fun.n_in()))
            and all(lib.sparsity_out(i) == fun.sparsity_out(i) for i in range(fun.n_out())))
    if not same:
        why.append("it holds another Function of that name")
    return lib if same else None


def _build(obj, name: str, src: str, cc: str, so: Path, load, flags=()):
    """Compile ``src`` and load the result: ``(Function, None)`` or ``(None, what went wrong)``.

    The library is loaded from the private build folder and only then moved
    into the cache, so another process tidying the cache meanwhile cannot
    take it away.  Raises OSError if the cache folder cannot be written.
    ``load(obj, path, why)`` loads the library (``obj`` the Function, or the
    library's name).
    """
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=so.parent))
    try:
        (tmp / f"{name}.c").write_text(src)
        out = tmp / so.name
        try:  # relative names: the library does not depend on the build folder (reproducible)
            r = subprocess.run([cc, *_FLAGS, *flags, f"{name}.c", "-o", so.name, "-lm"], cwd=tmp,
                               capture_output=True, text=True)
        except (OSError, subprocess.SubprocessError) as e:
            return None, f"{cc} could not be run: {e}"
        if r.returncode != 0 or not out.is_file():
            return None, f"{cc} failed (exit status {r.returncode}): {r.stderr[-500:]}"
        digest = out.with_suffix(".sha256")
        digest.write_text(_digest(out) + "\n")
        why: list = []
        lib = load(obj, out, why)
        if lib is None:  # e.g. a cache folder on a noexec mount
            return None, f"the library {cc} built does not load ({'; '.join(why)})"
        # atomic moves, digest first: a reader sees no library, or a whole one
        # with its digest; the loaded library stays mapped when its name moves
        try:
            os.replace(digest, so.with_suffix(".sha256"))
            os.replace(out, so)
        except OSError:  # not cached (the next process builds again), but it works
            pass
        return lib, None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def compile_function(fun: ca.Function, source: str | None = None) -> ca.Function | None:
    """C-compiled equivalent of ``fun`` (cached on disk), or ``None``.

    ``None`` means "not compiled": the caller runs ``fun`` itself on CasADi's
    virtual machine.  See the module docstring for when that happens and what
    is warned.

    Parameters
    ----------
    fun : casadi.Function
    source : str, optional
        C code to compile instead of CasADi's for ``fun`` (:func:`c_source`):
        it must define ``fun``'s external interface (``<name>``,
        ``<name>_n_in``, ``<name>_sparsity_in``, ``<name>_work``, ...) and
        compute the same numbers; the library is checked against ``fun``'s
        inputs and outputs when it loads.

    Returns
    -------
    casadi.Function or None

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> f = ca.Function("qc_doc_square", [x], [x * x])
    >>> cf = compile_function(f)
    >>> float((cf or f)(3.0))
    9.0
    """
    cc = compiler()
    if cc is None:
        return None
    src = c_source(fun) if source is None else source
    lib, message = _cached(fun, fun.name(), src, [src, ca.__version__, cc, *_FLAGS, _target(cc)],
                           cc, load=_load, flags=(),
                           fallback="running CasADi's virtual machine instead (slower, same "
                                    "results)",
                           failed=", using CasADi's virtual machine (slower, same results): ")
    _warn_message(message)
    return lib


def _warn_message(message) -> None:
    """Warn ``message = (key, text)`` once per key (``None``: nothing to say)."""
    if message is not None:
        _warn_once(*message)


def _library_path(name: str, key_parts) -> Path:
    key = "\0".join(key_parts)
    return cache_dir() / f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:20]}.so"


def _cached(obj, name: str, src: str, key_parts, cc: str, *, load, flags, fallback: str,
            failed: str):
    """The cache step shared by :func:`compile_function` and :func:`compile_library`.

    Load the cached library of ``key_parts`` (its digest checked; a damaged or
    foreign one is removed and rebuilt), else build it once per process.
    Returns ``(library or None, message)``: ``message`` is ``None`` or
    ``(key, text)``, the warning to give once (an unwritable cache or a
    failed build; ``fallback`` / ``failed`` say what runs instead), which the
    caller gives in its own thread.
    """
    folder = cache_dir()
    so = _library_path(name, key_parts)
    with _lock_for(so):
        if so.is_file():
            lib = load(obj, so)
            if lib is not None:
                return lib, None
            del lib  # damaged or foreign: rebuilt below
            for stale in (so, so.with_suffix(".sha256")):
                try:
                    stale.unlink()
                except OSError:
                    pass
        if str(so) in _FAILED:  # tried in this process already
            return None, None
        reason = _writable(folder)
        lib = failure = None
        if reason is None:
            try:
                lib, failure = _build(obj, name, src, cc, so, load, flags)
            except OSError as e:
                reason = e.strerror or str(e)
        if reason is not None:
            return None, (("folder", str(folder)),
                          f"quadctl cannot write compiled code into the cache folder "
                          f"{str(folder)!r} ({reason}); {fallback}. Set QUADCTL_CACHE to a "
                          f"writable folder.")
        if failure is not None:
            with _GUARD:
                _FAILED.add(str(so))
            return None, (("failed", str(so)), f"C compilation of {name} failed{failed}{failure}")
        return lib, None


_FAILED: set = set()
"""Libraries whose build failed in this process (not tried again)."""


# ----------------------------------------------------------------------------
# plain libraries (ctypes), built in the foreground or in the background
# ----------------------------------------------------------------------------
def _load_plain(name, so: Path, why: list | None = None):
    import ctypes

    why = [] if why is None else why
    if not _intact(so):
        why.append("its digest does not match")
        return None
    try:
        return ctypes.CDLL(str(so))
    except OSError as e:
        why.append(str(e))
        return None


def _plain_args(name: str, src: str, flags):
    cc = compiler()
    if cc is None:
        return None
    flags = tuple(flags)
    return dict(obj=name, name=name, src=src, key_parts=[src, cc, *_FLAGS, *flags, _target(cc)],
                cc=cc, load=_load_plain, flags=flags,
                fallback="running CasADi's VM instead (slower, same results)", failed=": ")


def compile_library(name: str, src: str, flags=()):
    """Compile the C source ``src`` to a shared library (cached on disk), loaded by ctypes.

    The same cache, digests and failure rules as :func:`compile_function`
    (``None``: no compiler, an unwritable cache or a failed build, warned
    once); ``flags`` are added to the compiler's.

    Parameters
    ----------
    name : str
        Library name (a C identifier).
    src : str
        The whole C file.
    flags : sequence of str
        Extra compiler flags (e.g. ``("-pthread",)``).

    Returns
    -------
    ctypes.CDLL or None
    """
    return build_library(name, src, flags).result()


class Build:
    """A library on its way: loaded from the cache, or compiled in a background thread.

    Returned by :func:`build_library`.  The compiler runs in a subprocess
    and the thread only waits for it, so the caller goes on computing
    meanwhile (on CasADi's VM, say) and takes the library when
    :meth:`done`.  The thread is not a daemon: a process that ends while a
    build runs waits for it, so the library lands in the cache for the next
    process.

    Examples
    --------
    >>> b = build_library("qc_doc_answer", "int qc_answer(void) { return 42; }")
    >>> lib = b.result()            # waits; None without a C compiler
    >>> lib is None or lib.qc_answer() == 42
    True
    """

    def __init__(self, name: str, args: dict | None):
        self.name = name
        self._lib = None
        self._message = None
        self._thread = None
        self._args = args
        self._pid = os.getpid()
        self._event = threading.Event()
        if args is None:  # no compiler
            self._event.set()
            return
        so = _library_path(args["name"], args["key_parts"])
        if so.is_file():  # a cache hit: load it here and now
            self._run(args)
            return
        self._thread = threading.Thread(target=self._run, args=(args,), name=f"quadctl-cc-{name}")
        self._thread.start()

    def _forked(self) -> None:
        """In a process forked while the build ran, the thread is gone: build here."""
        if os.getpid() != self._pid and not self._event.is_set():
            self._pid = os.getpid()
            self._event = threading.Event()
            self._run(self._args)

    def _run(self, args):
        try:
            self._lib, self._message = _cached(**args)
        except Exception as e:  # pragma: no cover - a bug in the build step; never fatal
            self._message = (("failed", self.name), f"C compilation of {self.name} failed: {e}")
        finally:
            self._event.set()

    def done(self) -> bool:
        """Whether the build has finished (successfully or not)."""
        self._forked()
        return self._event.is_set()

    def result(self, timeout: float | None = None):
        """The loaded library (``ctypes.CDLL``), or ``None`` if it could not be built.

        Waits for the build (at most ``timeout`` seconds: then ``None`` if it
        is still running); warns once if the build failed.
        """
        self._forked()
        if not self._event.wait(timeout):
            return None
        _warn_message(self._message)
        self._message = None
        return self._lib


_BUILDS: dict = {}
"""Library path -> its :class:`Build` in this process."""


def is_cached(name: str, src: str, flags=()) -> bool:
    """Whether the library of ``src`` is on disk or loaded in this process
    (no build needed; :func:`build_library` would load it at once)."""
    args = _plain_args(name, src, flags)
    if args is None:
        return False
    so = _library_path(args["name"], args["key_parts"])
    b = _BUILDS.get(str(so))
    return (b is not None and b.done() and b._lib is not None) or so.is_file()


def rent_file(name: str, src: str, flags=()) -> Path | None:
    """Where the time CasADi's VM has spent in place of the library of ``src``
    is recorded, next to where the library would be (``<name>_<hash>.rent``);
    ``None`` without a compiler.

    The record is shared by every process using the cache folder, so the
    rent a loop pays on the VM adds up across runs until it has paid for the
    build (:mod:`quadctl.simulation.rolls`).
    """
    args = _plain_args(name, src, flags)
    if args is None:
        return None
    return _library_path(args["name"], args["key_parts"]).with_suffix(".rent")


def read_rent(path: Path | None) -> float:
    """The seconds recorded in a :func:`rent_file` (0 if there is none or it is unreadable)."""
    if path is None:
        return 0.0
    try:
        v = float(path.read_text())
    except (OSError, ValueError):
        return 0.0
    return v if math.isfinite(v) and v > 0 else 0.0


def add_rent(path: Path | None, seconds: float) -> None:
    """Add ``seconds`` to a :func:`rent_file` (atomically replaced; concurrent writers may
    lose each other's last addition, which only delays a build).  Never raises: an
    unwritable cache records nothing."""
    if path is None or not seconds > 0:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}")
        tmp.write_text(repr(read_rent(path) + float(seconds)))
        os.replace(tmp, path)
    except OSError:
        pass


def build_library(name: str, src: str, flags=()) -> Build:
    """Compile ``src`` to a ctypes library in the background (cached on disk).

    As :func:`compile_library`, without waiting: a cached library is loaded
    at once; otherwise the compiler starts in a background thread.  One
    build per library and process (the same :class:`Build` is returned
    again).

    Parameters
    ----------
    name : str
        Library name (a C identifier).
    src : str
        The whole C file.
    flags : sequence of str
        Extra compiler flags.

    Returns
    -------
    Build
    """
    args = _plain_args(name, src, flags)
    if args is None:
        return Build(name, None)
    so = str(_library_path(args["name"], args["key_parts"]))
    with _GUARD:
        b = _BUILDS.get(so)
        if b is not None and b.done() and b._lib is None and so not in _FAILED:
            b = None  # e.g. the cache folder was unwritable then: try again
        if b is None:
            b = _BUILDS[so] = Build(name, args)
    return b


# ----------------------------------------------------------------------------
# C code of SX Functions: one scalar or several lanes at a time
# ----------------------------------------------------------------------------
_C_UNARY = {"OP_EXP": "exp", "OP_LOG": "log", "OP_SQRT": "sqrt", "OP_SIN": "sin",
            "OP_COS": "cos", "OP_TAN": "tan", "OP_ASIN": "asin", "OP_ACOS": "acos",
            "OP_ATAN": "atan", "OP_FLOOR": "floor", "OP_CEIL": "ceil", "OP_FABS": "fabs",
            "OP_ERF": "erf", "OP_SINH": "sinh", "OP_COSH": "cosh", "OP_TANH": "tanh",
            "OP_ASINH": "asinh", "OP_ACOSH": "acosh", "OP_ATANH": "atanh", "OP_LOG1P": "log1p",
            "OP_EXPM1": "expm1"}
"""CasADi's unary operations that are one libm function (the same function CasADi's VM calls)."""
_C_BINARY = {"OP_POW": "pow", "OP_CONSTPOW": "pow", "OP_FMOD": "fmod",
             "OP_COPYSIGN": "copysign", "OP_ATAN2": "atan2", "OP_HYPOT": "hypot",
             "OP_REMAINDER": "remainder"}
"""CasADi's binary operations that are one libm function."""
_C_SCALAR = {"OP_ADD": "{0} + {1}", "OP_SUB": "{0} - {1}", "OP_MUL": "{0} * {1}",
             "OP_DIV": "{0} / {1}", "OP_NEG": "-{0}", "OP_TWICE": "{0} + {0}",
             "OP_SQ": "{0} * {0}", "OP_INV": "1.0 / {0}", "OP_LT": "({0} < {1})",
             "OP_LE": "({0} <= {1})", "OP_EQ": "({0} == {1})", "OP_NE": "({0} != {1})",
             "OP_NOT": "(!{0})", "OP_AND": "({0} && {1})", "OP_OR": "({0} || {1})",
             "OP_IF_ELSE_ZERO": "({0} ? {1} : 0.0)", "OP_FMAX": "qc_fmax({0}, {1})",
             "OP_FMIN": "qc_fmin({0}, {1})", "OP_SIGN": "qc_sign({0})"}
"""The other operations on ``double`` (``2 x`` is ``x + x`` exactly, ``x^2`` is ``x x``)."""
_C_LANES = {"OP_ADD": "{0} + {1}", "OP_SUB": "{0} - {1}", "OP_MUL": "{0} * {1}",
            "OP_DIV": "{0} / {1}", "OP_NEG": "-{0}", "OP_TWICE": "{0} + {0}",
            "OP_SQ": "{0} * {0}", "OP_INV": "QC_ONE / {0}", "OP_FABS": "(vd)((vl){0} & QC_ABSM)",
            "OP_LT": "vbool({0} < {1})", "OP_LE": "vbool({0} <= {1})",
            "OP_EQ": "vbool({0} == {1})", "OP_NE": "vbool({0} != {1})",
            "OP_NOT": "vbool({0} == QC_ZERO)",
            "OP_AND": "vbool(({0} != QC_ZERO) & ({1} != QC_ZERO))",
            "OP_OR": "vbool(({0} != QC_ZERO) | ({1} != QC_ZERO))",
            "OP_IF_ELSE_ZERO": "(vd)((vl){1} & ({0} != QC_ZERO))", "OP_FMAX": "vfmax({0}, {1})",
            "OP_FMIN": "vfmin({0}, {1})", "OP_SIGN": "vsign({0})"}
"""The other operations on lane vectors ``vd`` (GCC vector extensions)."""

def _header(name: str) -> str:
    from importlib import resources

    return (resources.files(__package__) / "c" / name).read_text()


def c_prelude(lanes: int = 1) -> str:
    """The C definitions that :func:`emit_c`'s code needs (once per file).

    ``lanes=1``: ``<math.h>`` and CasADi's ``fmax``, ``fmin`` and ``sign``
    on ``double`` (``quadctl/c/scalar.h``); ``lanes > 1``: ``NL`` (the
    count), the lane vector type ``vd`` of ``lanes`` doubles (``vl`` of as
    many integers) and the same operations on it (``quadctl/c/lanes.h``, GCC
    vector extensions).
    """
    tie = f"#define QC_TIE_X {int(_vm_ties_to_x())}\n"
    if lanes == 1:
        return tie + _header("scalar.h")
    return tie + f"#define NL {int(lanes)}\n" + _header("lanes.h")


@lru_cache(maxsize=1)
def _vm_ties_to_x() -> bool:
    """Whether the installed CasADi's VM returns the first of two equal arguments of
    ``fmax`` and ``fmin`` (CasADi 3.8; 3.7 returns the second): the emitted code
    follows it, so ``fmax(0, -0)`` has the VM's sign."""
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = ca.Function("qc_tie_probe", [a, b], [ca.fmax(a, b), ca.fmin(a, b)])
    hi, lo = (math.copysign(1.0, float(v)) for v in f(0.0, -0.0))
    if hi != lo:
        raise NotImplementedError("CasADi's fmax and fmin break ties differently; quadctl's "
                                  "emitted C cannot match its VM (the VM runs instead)")
    return hi > 0


@lru_cache(maxsize=2)
def _ops(lanes: int) -> dict:
    """CasADi operation code -> C format string."""
    table = dict(_C_SCALAR if lanes == 1 else _C_LANES)
    for k, f in _C_UNARY.items():
        table[k] = f"{f}({{0}})" if lanes == 1 else f"vmap1({f}, {{0}})"
    for k, f in _C_BINARY.items():
        table[k] = f"{f}({{0}}, {{1}})" if lanes == 1 else f"vmap2({f}, {{0}}, {{1}})"
    if lanes > 1:
        table["OP_SQRT"] = "vmap1(sqrt, {0})"
    return {getattr(ca, k): v for k, v in table.items() if hasattr(ca, k)}


class Callees:
    """The Functions that :func:`emit_c`'s code calls (``OP_CALL``), for one C file.

    :func:`emit_c` registers each callee it meets (:meth:`add`); once every
    Function of the file is emitted, :meth:`source` gives what must come
    before them: CasADi's own C code of the callees (one
    :class:`casadi.CodeGenerator`, so its ``static`` helpers and
    ``casadi_*`` names are defined once), renamed ``<prefix><i>`` so that
    neither they nor two callees of the same name collide, and for each a
    wrapper ``<prefix><i>_run(double *b)`` that calls it on a buffer laid out
    as ``[inputs | outputs | iw | w]`` (the callee's nonzeros packed, its
    work arrays ``sz_iw``, ``sz_w``).  The buffer is the calling thread's own
    (``pthread`` thread-specific data, allocated on its first call, freed
    when the thread ends), so the code is thread safe and puts no large
    array on the stack (an NMPC's ``w`` is hundreds of kilobytes).  A callee
    that fails (non-zero return) or a buffer that cannot be allocated gives
    NaN outputs (the run's finiteness test then ends it).

    Examples
    --------
    >>> x = ca.SX.sym("x")
    >>> y = ca.MX.sym("y"); g = ca.Function("g", [y], [2 * y], {"never_inline": True})
    >>> cal = Callees()
    >>> body = emit_c(ca.Function("f", [x], [g(x) + 1]), "qc_f", callees=cal)
    >>> "qc_callee0_run(" in body and "int qc_callee0(" in cal.source()
    True
    """

    def __init__(self, prefix: str = "qc_callee"):
        self.prefix = prefix
        self._keys: dict = {}  # serialized Function -> its index
        self._funs: list = []
        self._src = None  # (callees, source) of the last source()

    def __len__(self) -> int:
        return len(self._funs)

    def add(self, fn: ca.Function) -> int:
        """The index of ``fn`` among the callees (registered on first use): its wrapper
        is ``<prefix><index>_run``."""
        try:
            key = fn.serialize()
        except RuntimeError as e:  # a Function CasADi cannot serialize
            raise NotImplementedError(f"emit_c: the called Function {fn.name()} has no C "
                                      f"code ({str(e).splitlines()[-1][:200]})") from None
        if key not in self._keys:
            i = self._keys[key] = len(self._funs)
            ins = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
            self._funs.append(ca.Function(f"{self.prefix}{i}", ins, fn.call(ins),
                                          {"never_inline": True}))
        return self._keys[key]

    def layout(self, i: int) -> tuple:
        """``(inputs, outputs)``: the packed nonzeros of callee ``i``."""
        f = self._funs[i]
        return (sum(f.nnz_in(k) for k in range(f.n_in())),
                sum(f.nnz_out(k) for k in range(f.n_out())))

    def statements(self) -> int:
        """About how many C statements the callees' generated code has."""
        return self.source().count(";\n")

    def source(self) -> str:
        """The C code the registered callees need (empty if there are none)."""
        if not self._funs:
            return ""
        if self._src is not None and self._src[0] == len(self._funs):
            return self._src[1]
        gen = ca.CodeGenerator(f"{self.prefix}s.c", {"with_header": False, "with_mem": False,
                                                     "with_export": False})
        try:
            for f in self._funs:
                gen.add(f)
            dumped = gen.dump()
        except RuntimeError as e:  # a callee CasADi cannot generate (an external solver)
            raise NotImplementedError(f"emit_c: CasADi generates no C for a called Function "
                                      f"({str(e).splitlines()[-1][:200]})") from None
        if "#error" in dumped:  # e.g. a Python callback: CasADi writes an #error for it
            raise NotImplementedError("emit_c: CasADi generates no C for a called Function "
                                      "(" + dumped.split("#error", 1)[1].split("\n", 1)[0].strip()
                                      + ")")
        # gcc at -O1 for CasADi's code (tens of thousands of straight-line statements
        # for an NMPC's RTI): its build about 40 % shorter than at -O3, the same IEEE
        # operations (no flag of the file's changes the arithmetic)
        parts = ['#pragma GCC push_options\n#pragma GCC optimize ("O1")\n', dumped,
                 '#pragma GCC pop_options\n', "#include <pthread.h>\n#include <stdlib.h>\n"]
        size = 1
        wrappers = []
        for i, f in enumerate(self._funs):
            nin, nout = self.layout(i)
            niw, nw = int(f.sz_iw()), int(f.sz_w())
            size = max(size, nin + nout + niw + nw)
            nm = f.name()
            lines = [f"static void {nm}_run(double *b) {{",
                     f"  const casadi_real *arg[{max(int(f.sz_arg()), 1)}];",
                     f"  casadi_real *res[{max(int(f.sz_res()), 1)}];",
                     "  int k;"]
            o = 0
            for k in range(f.n_in()):
                lines.append(f"  arg[{k}] = b + {o};")
                o += f.nnz_in(k)
            o = nin
            for k in range(f.n_out()):
                lines.append(f"  res[{k}] = b + {o};")
                o += f.nnz_out(k)
            lines += [f"  if ({nm}(arg, res, (casadi_int *)(b + {nin + nout}), "
                      f"b + {nin + nout + niw}, 0))",
                      f"    for (k = 0; k < {nout}; ++k) b[{nin} + k] = NAN;",
                      "  (void)k;", "}"]
            wrappers.append("\n".join(lines) + "\n")
        parts.append(_CALL_BUFFER.replace("QC_CALL_W", str(size)).replace("qc_call_",
                                                                            f"{self.prefix}_"))
        parts += wrappers
        src = "".join(parts)
        self._src = (len(self._funs), src)
        return src


_CALL_BUFFER = """/* the calling thread's buffer of the called Functions (freed when it ends) */
static pthread_key_t qc_call_key;
static pthread_once_t qc_call_once = PTHREAD_ONCE_INIT;
static int qc_call_keyed;
static void qc_call_init(void) { qc_call_keyed = pthread_key_create(&qc_call_key, free) == 0; }
static double *qc_call_buffer(void) {
  double *b;
  pthread_once(&qc_call_once, qc_call_init);
  if (!qc_call_keyed) return 0;
  b = (double *)pthread_getspecific(qc_call_key);
  if (!b) {
    b = (double *)calloc(QC_CALL_W, sizeof(double));
    if (b && pthread_setspecific(qc_call_key, b) != 0) {
      free(b);
      b = 0;
    }
  }
  return b;
}
"""
"""The thread-specific buffer of :class:`Callees` (``qc_call_`` is renamed to its prefix)."""


def _call_statement(fun, k, inp, out, callees, lanes) -> list:
    """The C statements of instruction ``k`` of ``fun``, a call (see :class:`Callees`)."""
    fn = fun.instructions_sx()[k].which_function()
    i = callees.add(fn)
    run = f"{callees.prefix}{i}_run"
    nin, nout = callees.layout(i)
    if len(inp) != nin or len(out) != nout:
        raise NotImplementedError(f"emit_c: call {k} of {fun.name()} has {len(inp)} inputs and "
                                  f"{len(out)} outputs, its Function {nin} and {nout}")
    lane = "" if lanes == 1 else "[l]"
    buf = f"{callees.prefix}_buffer()"
    body = [f"    b[{j}] = a{w}{lane};" for j, w in enumerate(inp)]
    body.append(f"    {run}(b);")
    body += [f"    a{o}{lane} = b[{nin + j}];" for j, o in enumerate(out) if o >= 0]
    nan = [f"    a{o}{lane} = NAN;" for o in out if o >= 0]
    if lanes == 1:
        return (["  {", f"  double *b = {buf};", "  if (b) {"] + body + ["  } else {"] + nan
                + ["  }", "  }"])
    return (["  {", f"  double *b = {buf};", "  for (int l = 0; l < NL; ++l) {", "  if (b) {"]
            + body + ["  } else {"] + nan + ["  }", "  }", "  }"])


def emit_c(fun: ca.Function, name: str, lanes: int = 1, callees: Callees | None = None) -> str:
    """C code of the SX Function ``fun``, computing what CasADi's VM computes.

    ``static void <name>(const T *const *in, T *const *out)`` with ``T``
    ``double`` (``lanes=1``) or the lane vector ``vd`` of ``lanes`` doubles:
    ``in[i]`` points at the entries of input ``i``, ``out[j]`` at those of
    output ``j`` (every input and output dense).  Lane ``l`` of a lane
    vector computes ``fun`` of lane ``l`` of the inputs.  One C statement
    per CasADi instruction, the same operations in the same order and libm
    for the same functions, so compiled with ``-ffp-contract=off`` (as every
    library here is) it gives CasADi's own numbers, bit for bit.  Needs
    :func:`c_prelude` earlier in the file.

    Parameters
    ----------
    fun : casadi.Function
        An SX Function with dense inputs and outputs.
    name : str
        The C function's name.
    lanes : int
        1, or the number of lanes (2, 4 or 8).
    callees : Callees, optional
        Where a call of another Function (``OP_CALL``) is registered: the
        statement packs the call's inputs into the calling thread's buffer,
        calls CasADi's generated C of the callee (once per lane, one lane
        after the other) and unpacks its outputs; ``callees.source()`` must
        come earlier in the file.  Without it a call has no translation.
        The callee's C code is CasADi's, not one statement per instruction:
        it agrees with the VM only as far as CasADi's generated code agrees
        with CasADi's own runtime (:mod:`quadctl.simulation.rolls` says what
        was measured).

    Returns
    -------
    str

    Raises
    ------
    NotImplementedError
        For an operation with no C translation (a call of another Function
        without ``callees``, a free parameter): then compute with CasADi's VM.

    Examples
    --------
    >>> x = ca.SX.sym("x", 2)
    >>> src = emit_c(ca.Function("f", [x], [x[0] * ca.sin(x[1])]), "qc_f")
    >>> "static void qc_f(" in src and "sin(" in src
    True
    """
    if not isinstance(fun, ca.Function) or not fun.is_a("SXFunction"):
        raise NotImplementedError("emit_c needs an SX Function")
    if lanes not in (1, 2, 4, 8):
        raise ValueError(f"lanes must be 1, 2, 4 or 8, got {lanes!r}")
    for i in range(fun.n_in()):
        if not fun.sparsity_in(i).is_dense():
            raise NotImplementedError(f"emit_c: input {i} of {fun.name()} is sparse")
    for i in range(fun.n_out()):
        if not fun.sparsity_out(i).is_dense():
            raise NotImplementedError(f"emit_c: output {i} of {fun.name()} is sparse")
    ops = _ops(lanes)
    T = "double" if lanes == 1 else "vd"
    OP_CONST, OP_INPUT, OP_OUTPUT = ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT
    OP_ASSIGN = getattr(ca, "OP_ASSIGN", None)
    zero = "" if lanes == 1 else " + QC_ZERO"
    body = []
    used_in, used_out = set(), set()
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        out = fun.instruction_output(k)
        inp = fun.instruction_input(k)
        if op == OP_CONST:
            c = fun.instruction_constant(k)
            lit = repr(float(c)) if math.isfinite(c) else (
                "NAN" if c != c else ("INFINITY" if c > 0 else "-INFINITY"))
            body.append(f"  a{out[0]} = ({lit}){zero};")
        elif op == OP_INPUT:
            used_in.add(inp[0])
            body.append(f"  a{out[0]} = i{inp[0]}[{inp[1]}];")
        elif op == OP_OUTPUT:
            used_out.add(out[0])
            body.append(f"  o{out[0]}[{out[1]}] = a{inp[0]};")
        elif op == OP_ASSIGN:
            body.append(f"  a{out[0]} = a{inp[0]};")
        elif op in ops:
            body.append(f"  a{out[0]} = " + ops[op].format(*(f"a{i}" for i in inp)) + ";")
        elif op == ca.OP_CALL and callees is not None:
            body += _call_statement(fun, k, inp, out, callees, lanes)
        else:
            raise NotImplementedError(f"emit_c: operation {op} of {fun.name()} has no C "
                                      f"translation")
    nw = fun.sz_w()
    head = [f"static void {name}(const {T} *const *in, {T} *const *out) {{"]
    head += [f"  const {T} *restrict i{i} = in[{i}];" for i in sorted(used_in)]
    head += [f"  {T} *restrict o{i} = out[{i}];" for i in sorted(used_out)]
    if nw:
        head.append(f"  {T} " + ", ".join(f"a{i}" for i in range(nw)) + ";")
    return "\n".join(head + body) + "\n}\n"


def lane_source(fun: ca.Function, name: str, lanes: int = 4) -> str:
    """C code evaluating the SX Function ``fun`` on ``lanes`` inputs at once.

    :func:`c_prelude` ``(lanes)`` followed by :func:`emit_c` ``(fun, name,
    lanes)``, for a Function of one dense input and one dense output,
    wrapped as ``static void <name>(const vd* x, vd* y)``.

    Raises ``NotImplementedError`` for an operation it does not translate.
    """
    if not (fun.is_a("SXFunction") and fun.n_in() == 1 and fun.n_out() == 1):
        raise NotImplementedError("lane_source needs an SX Function of one dense input "
                                  "and one dense output")
    inner = emit_c(fun, f"{name}_io", lanes)
    return (c_prelude(lanes) + inner
            + f"static void {name}(const vd* restrict x, vd* restrict y) {{\n"
            f"  const vd *in[1] = {{x}}; vd *out[1] = {{y}};\n  {name}_io(in, out);\n}}\n")
