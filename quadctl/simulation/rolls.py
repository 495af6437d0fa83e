"""Rolling a step over a horizon: compiled C loops with the horizon as an argument.

A closed loop's step (:mod:`quadctl.simulation.step`) is rolled in two ways:

* :class:`TrajRoll`: every sample kept (states and outputs), for
  :func:`~quadctl.simulate` and :func:`~quadctl.simulate_batch`;
* :class:`FoldRoll`: the final state only, runs ending early when they
  diverge or when their running cost passes a bound, for costs, tuning and
  campaigns.

Each has two engines computing the same numbers.  **C**: the step's
expressions as C code (:func:`quadctl._compile.emit_c`), one C loop around
it (the drivers ``quadctl/c/traj.c`` and ``quadctl/c/fold.c``; the fold
runs four runs at a time in SIMD lanes) with the number of steps, the
number of runs and the threads as arguments, so one library serves every
horizon.  It is built in the background (:func:`quadctl._compile.build_library`)
and cached on disk.  **VM**: CasADi's virtual machine, in chunks of
:data:`CHUNK` steps.  With ``backend="auto"`` the choice is a cost model,
as a JIT compiler's tiers: a run takes about ``steps x instructions x``
:data:`VM_SECONDS_PER_OP` on the VM, and building the library about
``instructions x`` :data:`COMPILE_SECONDS_PER_OP` (the build's *price*).  A
roll whose library is in the cache runs compiled at once.  Otherwise its
runs go to the VM until they have cost the price in all (then the library is
built in the background: rent until renting has cost the purchase, then
buy), and a run that would cost more than the price (or than what remains
of a build under way) waits for the library instead.  The rent is counted
across processes, as the library is kept across them: the VM time is
recorded in the compile cache next to the library's place
(:func:`quadctl._compile.rent_file`), so a loop that every run of a script
simulates a few times is built once those runs together have cost its
price.  A structure simulated a few times never pays for a compilation; a
tuning, a campaign or a batch compiles at once.  Every call says which
engine ran.

What depends only on the loop's numbers (``1/Ixx``, ``m g``, the step's
``h/6``...) is computed once per run, not at every step
(``casadi.extract_parametric``), in both engines' code alike; as each
operation is the same IEEE operation in the same order (the C code is
compiled without contracting products and sums into FMAs), the two
engines agree bit for bit.

A step that calls a CasADi Function (a digital law such as the NMPC's RTI,
called only at the law's samples: :mod:`quadctl.simulation.parts`) is
compiled too: the call is a call of CasADi's own generated C of the callee
(:class:`quadctl._compile.Callees`; per lane in the fold), on a buffer of
the calling thread's.  That code is not one statement per VM instruction,
but it runs CasADi's runtime routines (qrqp, the dense linear algebra) as
the VM does, compiled with the same flags: for the NMPC's loop (horizon 5
and 20, the Riccati branch and the qrqp branch under active rotor limits,
the trajectory roll and the four-lane fold) the two engines were measured
to agree bit for bit (``tests/test_mpc_loop.py`` checks it), which is
CasADi's behaviour, not a guarantee of ours: a callee whose generated code
evaluates in another order than the VM would agree only to rounding.  The
cost model counts the callee's generated C statements
(:attr:`_Roll.callee_statements`): its build at
:data:`COMPILE_SECONDS_PER_CALL_STATEMENT`, its VM time at
:data:`VM_SECONDS_PER_CALL_STATEMENT` per call, a call every
:data:`STEPS_PER_CALL` steps, so one NMPC flight rents the VM and a
campaign buys the library.
"""

from __future__ import annotations

import ctypes
import hashlib
import threading
import time
from importlib import resources

import casadi as ca
import numpy as np

from .. import _compile
from ..layout import Layout

__all__ = ["TrajRoll", "FoldRoll", "call", "CHUNK", "LANES", "VM_SECONDS_PER_OP",
           "COMPILE_SECONDS_PER_OP", "VM_SECONDS_PER_CALL_STATEMENT",
           "COMPILE_SECONDS_PER_CALL_STATEMENT", "STEPS_PER_CALL"]

CHUNK = 100
"""Steps per call of CasADi's VM (``mapaccum``/``fold`` of the step)."""
LANES = 4
"""Runs per SIMD lane group of the compiled fold (four doubles: AVX)."""
VM_SECONDS_PER_OP = 6e-9
"""About what CasADi's VM spends per step and instruction of the step [s]."""
COMPILE_SECONDS_PER_OP = 1e-3
"""About what building a roll's library costs per instruction of its step [s]
(gcc at -O3: a second for a PID loop of 1,200 instructions, fifteen for a
waypoint mission's 15,000)."""
VM_SECONDS_PER_CALL_STATEMENT = 1.5e-7
"""About what CasADi's VM spends per C statement of a called Function's generated code,
per call [s] (an NMPC's RTI, horizon 20, 48,000 statements: about 7 ms a call in the
closed loop, ``benchmarks/bench_mpc.py`` (L1))."""
COMPILE_SECONDS_PER_CALL_STATEMENT = 2e-3
"""About what gcc spends per C statement of a called Function's generated code (at -O1,
:class:`quadctl._compile.Callees`) [s] (an NMPC's RTI, horizon 20, 48,000 statements:
75 s on a shared 2-core machine, ``bench_mpc.py`` (L2))."""
STEPS_PER_CALL = 20
"""The steps per call that the cost model assumes for a loop calling a Function (a
digital law calls it at its samples only; an NMPC at 50 Hz with 1 ms steps)."""
_FLAGS = ("-pthread",)

_TAG_CHARS = 12
"""Hex digits of the source's digest in a library's name."""

_DRIVERS: dict = {}


def _driver(name: str) -> str:
    src = _DRIVERS.get(name)
    if src is None:
        src = _DRIVERS[name] = (resources.files("quadctl") / "c" / name).read_text()
    return src


_BUFFERS = threading.local()


def call(f: ca.Function, args, res_shapes):
    """Evaluate the CasADi Function ``f`` on numpy buffers, without DM conversions.

    CasADi matrices are column-major, so an ``(n, m)`` CasADi argument is a
    C-contiguous numpy array of shape ``(m, n)``.  (Also what lets Ctrl-C
    through: CasADi's argument conversion swallows a ``KeyboardInterrupt``.)

    Parameters
    ----------
    f : casadi.Function
    args : sequence of array_like
    res_shapes : sequence of tuple
        The numpy shapes of the outputs.

    Returns
    -------
    list of numpy.ndarray
    """
    cache = _BUFFERS.__dict__.setdefault("cache", {})
    entry = cache.get(id(f))
    if entry is None or entry[0] is not f:
        entry = cache[id(f)] = (f, *f.buffer())
    _, buf, run = entry
    keep = [np.ascontiguousarray(a, dtype=float) for a in args]
    for i, a in enumerate(keep):
        buf.set_arg(i, memoryview(a))
    res = [np.empty(sh) for sh in res_shapes]
    for i, r in enumerate(res):
        buf.set_res(i, memoryview(r))
    run()
    return res


def _mapped(cache: dict, key, f: ca.Function, B: int, threads: int) -> ca.Function:
    if (key, B, threads) not in cache:
        cache[(key, B, threads)] = f if B == 1 else (
            f.map(B, "thread", threads) if threads > 1 else f.map(B, "serial"))
    return cache[(key, B, threads)]


class _Roll:
    """What both rolls share: the step's Functions, its C code and the engine choice."""

    _driver_file = ""
    _lanes = 1

    def __init__(self, name: str, z, numbers, z_next, z_last, y=None):
        self.name = name
        self._z, self._numbers = z, tuple(numbers)
        self._outs = (z_next, z_last, y)
        self.nz = z.shape[0]
        self.ny = 0 if y is None else y.shape[0]
        self.sizes = tuple(c.shape[0] for c in self._numbers)
        outs = [z_next] + ([y] if y is not None else [])
        lasts = [z_last] + ([y] if y is not None else [])
        self.step = ca.Function(f"{name}_step", [z, *numbers], outs)
        self.last = ca.Function(f"{name}_last", [z, *numbers], lasts)
        self._vm: dict = {}
        self._build = None
        self._src = None
        self._vm_seconds = 0.0  # spent on CasADi's VM so far, in this process
        self._rent = None  # (rent file, seconds recorded there before this process), on first use
        self._started = 0.0  # when the build started
        self._lock = threading.RLock()
        self._callee_statements = None  # C statements of the called Functions (source())

    # -- the engines ------------------------------------------------------------
    @property
    def n_instructions(self) -> int:
        """CasADi instructions of one step."""
        return self.step.n_instructions()

    def source(self) -> str:
        """The C source of the compiled roll (the step's code and the driver)."""
        z_next, z_last, y = self._outs
        outs = ca.vertcat(z_next, z_last, *([] if y is None else [y]))
        wsym = wexpr = []
        body = outs
        if self._numbers:
            body, wsym, wexpr = ca.extract_parametric(outs, ca.vertcat(*self._numbers))
        wsym = ca.vertcat(*wsym) if len(wsym) else ca.SX.sym("qc_w0", 1)
        wexpr = ca.vertcat(*wexpr) if len(wexpr) else ca.SX.zeros(1)
        parts = Layout.of([("z_next", self.nz), ("z_last", self.nz), ("y", self.ny)])
        zn, zl = body[parts["z_next"]], body[parts["z_last"]]
        yy = [] if y is None else [ca.densify(body[parts["y"]])]
        ins = [self._z, wsym, *self._numbers]
        L = self._lanes
        pre = ca.Function("qc_pre_f", list(self._numbers) or [ca.SX.sym("qc_none", 1)],
                          [ca.densify(wexpr)])
        step = ca.Function("qc_step_f", ins, [ca.densify(zn), *yy])
        last = ca.Function("qc_last_f", ins, [ca.densify(zl), *yy])
        sizes = ", ".join(str(s) for s in self.sizes) or "0"
        head = (f"#define QC_NZ {self.nz}\n#define QC_NY {max(self.ny, 1)}\n"
                f"#define QC_NW {wsym.shape[0]}\n#define QC_NC {len(self._numbers)}\n"
                f"#define QC_NCT {sum(self.sizes)}\n"
                f"static const int qc_csize[{max(len(self.sizes), 1)}] = {{{sizes}}};\n")
        callees = _compile.Callees()  # the Functions the step calls (an NMPC's RTI)
        body = (_compile.emit_c(pre, "qc_pre", L, callees)
                + _compile.emit_c(step, "qc_step", L, callees)
                + _compile.emit_c(last, "qc_last", L, callees))
        self._callee_statements = callees.statements() if len(callees) else 0
        return (head + _compile.c_prelude(L) + callees.source() + body
                + _driver(self._driver_file))

    def _named_source(self):
        """``(library name, C source)``, or ``None`` if an operation has no C translation."""
        with self._lock:
            if self._src is None:
                try:
                    src = self.source()
                except NotImplementedError:
                    self._src = False  # the VM computes it
                    self._callee_statements = 0
                else:
                    tag = hashlib.sha256(src.encode()).hexdigest()[:_TAG_CHARS]
                    self._src = (f"{self.name}_{tag}", src)
            return self._src or None

    def _paid(self, named) -> float:
        """The VM time paid for this loop so far [s]: in this process and, recorded in the
        compile cache, in earlier ones (:func:`quadctl._compile.rent_file`)."""
        if self._rent is None:
            path = _compile.rent_file(*named, _FLAGS)
            self._rent = (path, _compile.read_rent(path))
        return self._rent[1] + self._vm_seconds

    def _pay(self, seconds: float) -> None:
        """Count ``seconds`` of VM time, here and in the cache's record."""
        self._vm_seconds += seconds
        if self._rent is not None and self._build is None:
            _compile.add_rent(self._rent[0], seconds)

    def _library(self):
        """The :class:`quadctl._compile.Build` of the C roll (started on first use), or None."""
        if _compile.compiler() is None:
            return None
        named = self._named_source()
        if named is None:
            return None
        with self._lock:
            if self._build is None:
                self._started = time.perf_counter()
                self._build = _compile.build_library(*named, _FLAGS)
            return self._build

    @property
    def callee_statements(self) -> int:
        """C statements of the Functions the step calls (0 if it calls none): the work
        that :attr:`n_instructions` does not see (a call is one instruction)."""
        if self._callee_statements is None:
            if not _compile.calls_a_function(self.step):
                self._callee_statements = 0
            elif self._named_source() is None:  # no C translation: nothing to price
                self._callee_statements = 0
        return self._callee_statements

    @property
    def price(self) -> float:
        """What building the library is estimated to cost [s]."""
        return (self.n_instructions * COMPILE_SECONDS_PER_OP
                + self.callee_statements * COMPILE_SECONDS_PER_CALL_STATEMENT)

    @property
    def vm_seconds_per_step(self) -> float:
        """What one step is estimated to cost on CasADi's VM [s] (a called Function's
        work counted at one call per :data:`STEPS_PER_CALL` steps)."""
        return (self.n_instructions * VM_SECONDS_PER_OP
                + self.callee_statements * VM_SECONDS_PER_CALL_STATEMENT / STEPS_PER_CALL)

    def _engine(self, work_steps: int, backend: str):
        """The loaded C library to run on, or ``None`` for the VM (see the module docstring)."""
        if backend not in ("auto", "c", "vm"):
            raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
        if backend == "vm":
            return None
        estimate = work_steps * self.vm_seconds_per_step
        if backend == "auto" and self._build is None and _compile.compiler() is not None:
            named = self._named_source()
            buy = named is not None and (self._paid(named) + estimate > self.price
                                         or _compile.is_cached(*named, _FLAGS))
            if not buy:
                return None
        b = self._library()
        if b is None:
            if backend == "c":
                raise RuntimeError(
                    "backend='c' requested but " + ("no C compiler was found"
                                                    if _compile.compiler() is None else
                                                    "the step has an operation without a C "
                                                    "translation")
                    + "; use backend='auto' to run on CasADi's VM")
            return None
        remaining = self.price - (time.perf_counter() - self._started)
        if backend == "c" or b.done() or estimate > remaining:
            lib = b.result()
            if lib is None and backend == "c":
                raise RuntimeError(f"backend='c' requested but {self.name} could not be "
                                   f"compiled (see the warning above); use backend='auto' to "
                                   f"fall back to CasADi's VM")
            return lib
        return None

    @staticmethod
    def _pointers(consts, B):
        """ctypes arrays of the constant inputs' data and their row strides."""
        arrs = [np.ascontiguousarray(c, dtype=float) for c in consts]
        P = ctypes.POINTER(ctypes.c_double)
        ptrs = (P * max(len(arrs), 1))(*[a.ctypes.data_as(P) for a in arrs])
        strides = (ctypes.c_longlong * max(len(arrs), 1))(
            *[(a.shape[-1] if a.ndim == 2 and a.shape[0] == B and B > 1 else 0) for a in arrs])
        return arrs, ptrs, strides

    def _check(self, Z0, consts, N):
        Z0 = np.ascontiguousarray(np.atleast_2d(Z0), dtype=float)
        if Z0.shape[1] != self.nz:
            raise ValueError(f"{self.name}: z0 must have {self.nz} columns, got {Z0.shape}")
        B = Z0.shape[0]
        if len(consts) != len(self.sizes):
            raise ValueError(f"{self.name}: {len(self.sizes)} constant inputs expected, got "
                             f"{len(consts)}")
        out = []
        for i, (c, n) in enumerate(zip(consts, self.sizes)):
            a = np.ascontiguousarray(np.atleast_2d(c), dtype=float)
            if a.shape[1] != n or a.shape[0] not in (1, B):
                raise ValueError(f"{self.name}: constant input {i} must have shape (1 or {B}, "
                                 f"{n}), got {a.shape}")
            out.append(a)
        if int(N) != N or N < 1:
            raise ValueError(f"{self.name}: the number of steps must be a positive int, got {N!r}")
        return Z0, out, B, int(N)

    @staticmethod
    def _tiled(consts, B):
        return [np.broadcast_to(c, (B, c.shape[1])) if c.shape[0] == 1 and B > 1 else c
                for c in consts]


class TrajRoll(_Roll):
    """Every sample of ``B`` runs of ``N`` steps (see the module docstring).

    Parameters
    ----------
    name : str
        A C identifier naming the library.
    z, numbers, z_next, z_last, y : casadi.SX
        The step: state symbol, constant-input symbols, the new state, the
        test of the last sample and the outputs of a sample.
    """

    _driver_file = "traj.c"
    _lanes = 1

    def run(self, Z0, consts, N: int, threads: int = 1, backend: str = "auto"):
        """``Z`` ``(B, N + 1, nz)``, ``Y`` ``(B, N + 1, ny)`` and the engine that ran.

        ``Z[b, 0] = Z0[b]``; ``Z[b, i + 1], Y[b, i] = step(Z[b, i])`` for
        ``i < N``; ``Z[b, N], Y[b, N] = last(Z[b, N])``.  ``consts``: one
        array per constant input, of 1 or ``B`` rows.  ``backend``: ``"auto"``
        (see the module docstring), ``"c"`` (wait for the compiled loop) or
        ``"vm"``.
        """
        Z0, consts, B, N = self._check(Z0, consts, N)
        threads = max(1, min(int(threads), B))
        lib = self._engine(B * N, backend)
        Z = np.empty((B, N + 1, self.nz))
        Y = np.empty((B, N + 1, self.ny))
        if lib is not None:
            arrs, ptrs, strides = self._pointers(consts, B)
            P = ctypes.POINTER(ctypes.c_double)
            lib.qc_traj(ctypes.c_int(B), ctypes.c_int(N), ctypes.c_int(threads),
                        Z0.ctypes.data_as(P), ptrs, strides, Z.ctypes.data_as(P),
                        Y.ctypes.data_as(P))
            return Z, Y, "c"
        t0 = time.perf_counter()
        consts = self._tiled(consts, B)
        Z[:, 0] = Z0
        z = Z0
        i = 0
        while i < N:
            M = min(CHUNK, N - i)
            f = self._vm.get(("traj", M))
            if f is None:
                acc = self.step.mapaccum(f"{self.name}_acc{M}", M)
                ins = self.step.mx_in()
                f = self._vm[("traj", M)] = ca.Function(
                    f"{self.name}_chunk{M}", ins,
                    acc(ins[0], *[ca.repmat(c, 1, M) for c in ins[1:]]))
            g = _mapped(self._vm, ("trajmap", M), f, B, threads)
            Zs, Ys = call(g, [z, *consts], [(B, M, self.nz), (B, M, self.ny)])
            Z[:, i + 1:i + M + 1] = Zs
            Y[:, i:i + M] = Ys
            z = Zs[:, -1]
            i += M
        g = _mapped(self._vm, "last", self.last, B, threads)
        zl, yl = call(g, [z, *consts], [(B, self.nz), (B, self.ny)])
        Z[:, N], Y[:, N] = zl, yl
        self._pay(time.perf_counter() - t0)
        return Z, Y, "vm"


class FoldRoll(_Roll):
    """The final state of ``B`` runs of up to ``N`` steps (see the module docstring).

    Parameters
    ----------
    name : str
        A C identifier naming the library.
    z, numbers, z_next, z_last : casadi.SX
        The step.
    alive : int
        Position of the alive flag in ``z`` (a run whose flag is not above
        0.5 has diverged: its state is frozen and it ends).
    cost : int, optional
        Position of the running cost in ``z``, for bounds (``stop_above``).
    """

    _driver_file = "fold.c"
    _lanes = LANES

    def __init__(self, name, z, numbers, z_next, z_last, *, alive: int, cost: int | None = None):
        super().__init__(name, z, numbers, z_next, z_last)
        self.alive, self.cost = int(alive), cost

    def run(self, Z0, consts, N: int, threads: int = 1, stop_above=None,
            backend: str = "auto"):
        """Final states, statuses, steps taken and the engine that ran.

        Parameters
        ----------
        Z0 : numpy.ndarray
            ``(B, nz)`` initial states.
        consts : sequence of numpy.ndarray
            Each of 1 or ``B`` rows.
        N : int
            Steps.
        threads : int
        stop_above : numpy.ndarray, optional
            ``(B,)``: run ``b`` stops once its running cost is above
            ``stop_above[b]`` (NaN or inf: never).
        backend : {"auto", "c", "vm"}

        Returns
        -------
        zN : numpy.ndarray
            ``(B, nz)``: ``last`` of the final state (a run stopped by its
            bound: its state at the stop).
        status : numpy.ndarray of int
            ``(B,)``: 0 the whole roll, 1 stopped by its bound, 2 diverged.
        steps : int
            Steps taken, summed over the runs.
        engine : str
            ``"c"`` or ``"vm"``.
        """
        Z0, consts, B, N = self._check(Z0, consts, N)
        if stop_above is None:
            bound = np.full(B, np.inf)
        else:
            if self.cost is None:
                raise ValueError(f"{self.name}: this roll has no running cost to bound")
            bound = np.asarray(stop_above, dtype=float).reshape(B)
            bound = np.ascontiguousarray(np.where(np.isnan(bound), np.inf, bound))
        threads = max(1, int(threads))
        lib = self._engine(B * N, backend)
        if lib is not None:
            arrs, ptrs, strides = self._pointers(consts, B)
            P = ctypes.POINTER(ctypes.c_double)
            zN = np.empty((B, self.nz))
            status = np.zeros(B, dtype=np.intc)
            steps = lib.qc_fold(ctypes.c_int(B), ctypes.c_int(N), ctypes.c_int(threads),
                                Z0.ctypes.data_as(P), ptrs, strides, bound.ctypes.data_as(P),
                                ctypes.c_int(-1 if self.cost is None else self.cost),
                                ctypes.c_int(self.alive), zN.ctypes.data_as(P),
                                status.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
            return zN, status.astype(int), int(steps), "c"
        t0 = time.perf_counter()
        out = self._vm_run(Z0, consts, B, N, threads, bound)
        self._pay(time.perf_counter() - t0)
        return out

    def _vm_run(self, Z0, consts, B, N, threads, bound):
        """The VM engine: chunks of :data:`CHUNK` steps over the runs still going."""
        consts = self._tiled(consts, B)
        Z = Z0.copy()
        status = np.zeros(B, dtype=int)
        live = np.flatnonzero(Z[:, self.alive] > 0.5)
        status[Z[:, self.alive] <= 0.5] = 2
        steps = 0
        i = 0
        while i < N and live.size:
            M = min(CHUNK, N - i)
            f = self._vm.get(("fold", M))
            if f is None:
                fold = self.step.fold(M)
                ins = self.step.mx_in()
                f = self._vm[("fold", M)] = ca.Function(
                    f"{self.name}_fold{M}", ins,
                    [fold(ins[0], *[ca.repmat(c, 1, M) for c in ins[1:]])])
            n = live.size
            g = _mapped(self._vm, ("foldmap", M), f, n, max(1, min(threads, n)))
            (Z[live],) = call(g, [Z[live], *[c[live] for c in consts]], [(n, self.nz)])
            steps += n * M
            i += M
            dead = Z[live, self.alive] <= 0.5
            over = ~dead & (Z[live, self.cost] > bound[live]) if self.cost is not None \
                else np.zeros(n, dtype=bool)
            status[live[dead]] = 2
            status[live[over]] = 1
            live = live[~dead & ~over]
        done = status != 1
        if done.any():
            rows = np.flatnonzero(done)
            g = _mapped(self._vm, "last", self.last, rows.size, max(1, min(threads, rows.size)))
            (Z[rows],) = call(g, [Z[rows], *[c[rows] for c in consts]], [(rows.size, self.nz)])
        return Z, status, int(steps), "vm"
