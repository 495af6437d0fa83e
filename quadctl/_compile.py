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

__all__ = ["compiler", "compile_function", "compile_library", "cache_dir", "c_source",
           "lane_source"]

_FLAGS = ("-O3", "-march=native", "-fPIC", "-shared")
_GUARD = threading.Lock()  # guards the two tables below
_LOCKS: dict[str, threading.Lock] = {}  # library path -> its build lock
_WARNED: set = set()  # what has been warned about in this process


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
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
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
    return _cached(fun, fun.name(), src, [src, ca.__version__, cc, *_FLAGS, _target(cc)], cc,
                   load=_load, flags=(),
                   fallback="running CasADi's virtual machine instead (slower, same results)",
                   failed=", using CasADi's virtual machine (slower, same results): ")


def _cached(obj, name: str, src: str, key_parts, cc: str, *, load, flags, fallback: str,
            failed: str):
    """The cache step shared by :func:`compile_function` and :func:`compile_library`.

    Load the cached library of ``key_parts`` (its digest checked; a damaged or
    foreign one is removed and rebuilt), else build it once per process; on an
    unwritable cache or a failed build warn once (``fallback`` / ``failed``
    say what runs instead) and return ``None``.
    """
    folder = cache_dir()
    key = "\0".join(key_parts)
    so = folder / f"{name}_{hashlib.sha256(key.encode()).hexdigest()[:20]}.so"
    with _lock_for(so):
        if so.is_file():
            lib = load(obj, so)
            if lib is not None:
                return lib
            del lib  # damaged or foreign: rebuilt below
            for stale in (so, so.with_suffix(".sha256")):
                try:
                    stale.unlink()
                except OSError:
                    pass
        if ("failed", str(so)) in _WARNED:  # tried in this process already
            return None
        reason = _writable(folder)
        if reason is None:
            try:
                lib, failure = _build(obj, name, src, cc, so, load, flags)
            except OSError as e:
                reason = e.strerror or str(e)
        if reason is not None:
            _warn_once(("folder", str(folder)),
                       f"quadctl cannot write compiled code into the cache folder {str(folder)!r} "
                       f"({reason}); {fallback}. Set QUADCTL_CACHE to a writable folder.")
            return None
        if failure is not None:
            _warn_once(("failed", str(so)), f"C compilation of {name} failed{failed}{failure}")
        return lib


# ----------------------------------------------------------------------------
# plain libraries (ctypes) and SIMD-lane code of SX Functions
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
    cc = compiler()
    if cc is None:
        return None
    flags = tuple(flags)
    return _cached(name, name, src, [src, cc, *_FLAGS, *flags, _target(cc)], cc,
                   load=_load_plain, flags=flags,
                   fallback="running CasADi's code instead (slower, same results)",
                   failed=": ")


def _lane_ops():
    """CasADi operation -> C code on lane vectors ``vd`` (GCC vector extensions)."""
    b = {"OP_ADD": "{0} + {1}", "OP_SUB": "{0} - {1}", "OP_MUL": "{0} * {1}",
         "OP_DIV": "{0} / {1}", "OP_NEG": "-{0}", "OP_TWICE": "{0} + {0}",
         "OP_SQ": "{0} * {0}", "OP_INV": "ONE / {0}", "OP_FABS": "(vd)((vl){0} & ABSM)",
         "OP_SQRT": "vsqrt({0})", "OP_COS": "vmap1(cos, {0})", "OP_SIN": "vmap1(sin, {0})",
         "OP_TAN": "vmap1(tan, {0})", "OP_EXP": "vmap1(exp, {0})", "OP_LOG": "vmap1(log, {0})",
         "OP_ATAN": "vmap1(atan, {0})", "OP_TANH": "vmap1(tanh, {0})",
         "OP_ATAN2": "vmap2(atan2, {0}, {1})", "OP_POW": "vmap2(pow, {0}, {1})",
         "OP_CONSTPOW": "vmap2(pow, {0}, {1})", "OP_FMAX": "vfmax({0}, {1})",
         "OP_FMIN": "vfmin({0}, {1})", "OP_LT": "vbool({0} < {1})", "OP_LE": "vbool({0} <= {1})",
         "OP_EQ": "vbool({0} == {1})", "OP_NE": "vbool({0} != {1})",
         "OP_NOT": "vbool({0} == ZERO)", "OP_AND": "vbool(({0} != ZERO) & ({1} != ZERO))",
         "OP_OR": "vbool(({0} != ZERO) | ({1} != ZERO))",
         "OP_IF_ELSE_ZERO": "(vd)((vl){1} & ({0} != ZERO))",
         "OP_SIGN": "vsign({0})"}
    return {getattr(ca, k): v for k, v in b.items() if hasattr(ca, k)}


LANE_PRELUDE = r"""
#include <math.h>
typedef double vd __attribute__((vector_size(8 * NL)));
typedef long long vl __attribute__((vector_size(8 * NL)));
#define ZERO ((vd){0})
static const vd ONE = {VONES};
static const vl ABSM = {VABSM};
static inline vd vbool(vl m) { return (vd)(m & (vl)ONE); }
static inline vd vsel(vl m, vd a, vd b) { return (vd)(((vl)a & m) | ((vl)b & ~m)); }
static inline vd vfmax(vd x, vd y) { return vsel((x > y) | (y != y), x, y); }
static inline vd vfmin(vd x, vd y) { return vsel((x < y) | (y != y), x, y); }
static inline vd vsqrt(vd x) { vd r; for (int l = 0; l < NL; ++l) r[l] = sqrt(x[l]); return r; }
static inline vd vsign(vd x) { return vbool(x > ZERO) - vbool(x < ZERO) + (vd)((vl)x & (x != x)); }
#define vmap1(f, x) ({ vd r_, x_ = (x); for (int l = 0; l < NL; ++l) r_[l] = f(x_[l]); r_; })
#define vmap2(f, x, y) ({ vd r_, x_ = (x), y_ = (y); \
    for (int l = 0; l < NL; ++l) r_[l] = f(x_[l], y_[l]); r_; })
"""


def lane_source(fun: ca.Function, name: str, lanes: int = 4) -> str:
    """C code evaluating the SX Function ``fun`` on ``lanes`` inputs at once.

    ``static void <name>(const vd* x, vd* y)`` for a Function of one dense
    input and one dense output, each entry a vector of ``lanes`` doubles
    (GCC vector extensions; lane ``l`` computes ``fun`` of input ``l``,
    elementwise, so every lane gets the numbers of a scalar evaluation of
    the same operations).  Preceded by :data:`LANE_PRELUDE` (the types and
    helpers).  Raises ``NotImplementedError`` for an operation it does not
    translate.
    """
    if not (fun.is_a("SXFunction") and fun.n_in() == 1 and fun.n_out() == 1
            and fun.sparsity_in(0).is_dense() and fun.sparsity_out(0).is_dense()):
        raise NotImplementedError("lane_source needs an SX Function of one dense input "
                                  "and one dense output")
    ops = _lane_ops()
    OP_CONST, OP_INPUT, OP_OUTPUT = ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT
    OP_ASSIGN = getattr(ca, "OP_ASSIGN", None)
    nw = fun.sz_w()
    body = []
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        out = fun.instruction_output(k)
        inp = fun.instruction_input(k)
        if op == OP_CONST:
            c = fun.instruction_constant(k)
            lit = ("NAN" if c != c else ("INFINITY" if c > 0 else "-INFINITY")) \
                if not math.isfinite(c) else repr(float(c))
            body.append(f"  a{out[0]} = ({lit}) + ZERO;")
        elif op == OP_INPUT:
            body.append(f"  a{out[0]} = x[{inp[1]}];")
        elif op == OP_OUTPUT:
            body.append(f"  y[{out[1]}] = a{inp[0]};")
        elif op == OP_ASSIGN:
            body.append(f"  a{out[0]} = a{inp[0]};")
        elif op in ops:
            body.append(f"  a{out[0]} = " + ops[op].format(*(f"a{i}" for i in inp)) + ";")
        else:
            raise NotImplementedError(f"lane_source: operation {op} of {fun.name()}")
    decl = "  vd " + ", ".join(f"a{i}" for i in range(nw)) + ";" if nw else ""
    pre = (LANE_PRELUDE.replace("NL", str(lanes))
           .replace("VONES", ", ".join(["1.0"] * lanes))
           .replace("VABSM", ", ".join(["0x7fffffffffffffffLL"] * lanes)))
    return (f"#define NL {lanes}\n" + pre +
            f"static void {name}(const vd* restrict x, vd* restrict y) {{\n{decl}\n"
            + "\n".join(body) + "\n}\n")
