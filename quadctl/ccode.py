"""Standalone C code of a control law: :func:`codegen`.

Every quadctl law is one CasADi expression, so its C code is CasADi's code
generator applied to it, with the gains and the model parameters built in
as constants (as flight code would have them).  The generated files need
no CasADi runtime: the source includes only ``<math.h>`` and compiles with
any C89/C99 compiler (``cc -c law.c``).

For flight, ``clamp=True`` keeps the outputs within the actuator limits
(as the plant applies them), ``output="rotor_speed"`` makes a wrench law
output its four rotor-speed commands, and the header lists every entry of
``x``, ``xc``, ``ref`` and ``u`` in order with its unit, and the sample
period ``<NAME>_DT`` the step must be called at.

The C interface (``<name>.h``)::

    /* one control step, sample period dt (built in)                   */
    int <name>_step(const <name>_real *x,    /* plant state, NX          */
                    const <name>_real *xc,   /* controller state, NXC    */
                    const <name>_real *ref,  /* references, NREF         */
                    <name>_real *u,          /* command, 4               */
                    <name>_real *xc_next);   /* next controller state    */

* ``x``: the model's state in the order of eq 3.25 (``phi, dphi, theta,
  dtheta, psi, dpsi, z, dz, x, dx, y, dy``, then ``Omega1..4`` at the
  voltage level) [rad, rad/s, m, m/s, rad/s].
* ``xc``: the law's own states (``Controller.state_names``; may be NULL
  when ``<NAME>_NXC`` is 0).
* ``ref``: the reference matrix column-major, ``ref[c + NCH * o]`` the
  ``o``-th time derivative of channel ``c`` (channels ``phi, theta, psi,
  z, x, y``, orders ``0..NORD-1``), exactly what the law sees in Python.
* ``u``: the law's output (the wrench ``U1..U4`` [N, N, N, N m], or the
  voltages of a voltage-level law).
* ``xc_next = xc + dt * xc_dot``: the controller-state update of a digital
  controller at sample period ``dt`` (forward Euler); ``xc_dot`` itself is
  what the continuous law defines.  A discrete law
  (``Controller.discrete_law``, an NMPC's warm start) defines the next state
  itself: ``xc_next = xc_dot``.
* returns 0 on success.

``<name>_step`` keeps its work arrays in static storage (no allocation;
not reentrant).  CasADi's own entry point ``<name>_eval(arg, res, iw, w,
mem)`` with ``<name>_eval_work`` is also exported, for callers that manage
memory themselves.  ``precision="single"`` generates the same code with
``<name>_real`` defined as ``float``.  Each file has its own real type
``<name>_real`` and its own helper symbols (CasADi's ``casadi_*`` renamed
``<name>_*``), so laws of different precisions build into one firmware;
``casadi_real`` is defined as the first included header's ``<name>_real``,
for code written against the single-law interface.

Examples
--------
>>> import tempfile, quadctl as qc
>>> with tempfile.TemporaryDirectory() as d:
...     code = codegen(qc.PID(), d, name="pid")
...     sorted(p.name for p in code.files), code.nx, code.nxc, code.nref
(['pid.c', 'pid.h'], 12, 4, 30)
"""

from __future__ import annotations

import ctypes
import math
import re
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ._files import Manifest, check_replaceable
from ._validate import is_real
from . import _compile
from .channels import POSITION_CHANNELS as _POSITION
from .channels import channels as _channels
from .controllers.base import REF_CHANNELS, Controller, RefView

__all__ = ["codegen", "GeneratedCode", "GeneratedEstimator", "step_function",
           "estimator_functions", "PRECISIONS"]

PRECISIONS = {"double": "double", "single": "float"}
"""``precision`` -> the C type of ``casadi_real``."""

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CASADI_NAME = re.compile(r"\bcasadi_(?!int\b)([A-Za-z0-9_]+)")


def _own_names(text: str, name: str) -> str:
    """Generated C with CasADi's ``casadi_*`` identifiers (the real type, the helper
    functions, the sparsity patterns) renamed ``<name>_*`` (``casadi_int`` kept)."""
    return _CASADI_NAME.sub(lambda m: f"{name}_{m.group(1)}", text)


def _limited(model, u, pc, output):
    """The command through the actuator limits the model's plant applies (the feasible
    wrench of the clipped rotor speeds, the rotor speeds clipped, the voltages within
    the supply), or the rotor speeds of the feasible wrench (``output="rotor_speed"``)."""
    P = model.param_dict(pc)
    if model.actuation == "voltage":
        lo, hi = model._voltage_limits(P)
        return ca.fmin(ca.fmax(u, lo), hi)
    _, w2, omega, _ = model._rotor_command(u, pc)
    if output == "rotor_speed" or model.actuation == "rotor_speed":
        return omega
    from .model import mixer_matrix

    return ca.mtimes(mixer_matrix(P["Kf"], P["Km"], model.layout), w2)


def step_function(controller: Controller, model=None, *, gains=None, params=None,
                  dt: float = 1e-3, name: str = "law", clamp: bool = False,
                  output: str | None = None) -> ca.Function:
    """The Function :func:`codegen` emits: ``(x, xc, R) -> (u, xc_next)``.

    Gains and parameters are constants; reference derivatives the law does
    not use drop out of the code.

    Parameters
    ----------
    controller : Controller
    model : QuadrotorModel, optional
        Default: the wrench-level model (the voltage-level one for a
        voltage-output law).
    gains : Gains, optional
        Default: the controller's.
    params : QuadrotorParams, optional
        The parameters the law believes; default the model's.
    dt : float
        Sample period of the controller-state update [s].
    name : str
        Prefix of the Function's name (``<name>_eval``).
    clamp : bool
        Pass the command through the actuator limits of ``params`` (see
        :func:`codegen`).
    output : {None, "rotor_speed"}
        ``"rotor_speed"`` (a wrench law): output the four rotor-speed
        commands [rad/s] of the (clamped) wrench instead of the wrench.

    Returns
    -------
    casadi.Function

    Examples
    --------
    >>> import quadctl as qc
    >>> f = step_function(qc.PID())
    >>> f.name_in(), f.name_out()
    (['x', 'xc', 'R'], ['u', 'xc_next'])
    """
    from .model import QuadrotorModel

    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a quadctl Controller, got {type(controller).__name__}")
    if model is None:
        model = QuadrotorModel(actuation="voltage" if controller.output == "voltage" else "wrench")
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    if not is_real(dt) or not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive sample period [s], got {dt!r}")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise ValueError(f"name must be a C identifier, got {name!r}")
    if not isinstance(clamp, (bool, np.bool_)):
        raise TypeError(f"clamp must be a bool, got {clamp!r}")
    if output not in (None, "rotor_speed"):
        raise ValueError(f"output must be None or 'rotor_speed', got {output!r}")
    if output == "rotor_speed" and controller.output != "wrench":
        raise ValueError(f"output='rotor_speed' turns a wrench into rotor speeds; "
                         f"{type(controller).__name__} outputs {controller.output!r}")
    if output == "rotor_speed" and model.actuation != "wrench":
        raise ValueError(f"output='rotor_speed' needs the wrench-level model, got "
                         f"actuation={model.actuation!r}")
    g = controller.gains if gains is None else gains
    if not isinstance(g, controller.gains_type):
        raise TypeError(f"gains must be a {controller.gains_type.__name__}, got "
                        f"{type(g).__name__}")
    P = model.params if params is None else params
    from .params import QuadrotorParams
    from .simulation._args import _check_params_for

    if not isinstance(P, QuadrotorParams):
        raise TypeError(f"params must be QuadrotorParams, got {type(P).__name__}")
    _check_params_for(model, P, "params")      # what the simulator refuses, codegen refuses
    x = ca.SX.sym("x", model.nx)
    xc = ca.SX.sym("xc", controller.n_states)
    R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
    k = ca.SX(ca.DM(g.to_vector()))
    pc = ca.SX(ca.DM(P.to_vector()))
    law = controller.law(model, x, xc, RefView(R), k, pc)
    u = ca.vec(law.u)
    if clamp or output == "rotor_speed":
        u = _limited(model, model.adapt_command(u, controller.output, pc), pc, output)
    if not controller.n_states:
        xcn = ca.SX(0, 1)
    elif controller.discrete_law:  # its xc_dot is the next state (an NMPC's warm start)
        xcn = ca.vec(law.xc_dot)
    else:
        xcn = xc + float(dt) * ca.vec(law.xc_dot)
    out = ca.cse(ca.vertcat(u, xcn))
    return ca.Function(f"{name}_eval", [x, xc, R], [out[:u.shape[0]], out[u.shape[0]:]],
                       ["x", "xc", "R"], ["u", "xc_next"])


@dataclass(frozen=True)
class GeneratedCode:
    """What :func:`codegen` wrote.

    Attributes
    ----------
    source, header : pathlib.Path
        ``<name>.c`` and ``<name>.h``.
    name : str
        Prefix of the C symbols (``<name>_step``, ``<name>_eval``).
    precision : str
        ``"double"`` or ``"single"``.
    nx, nxc, nref, nu : int
        Lengths of ``x``, ``xc``, ``ref`` and ``u``.
    dt : float
        Sample period built into ``xc_next`` [s].
    controller : str
        The law's class name.
    function : casadi.Function
        The Function the code computes (:func:`step_function`).
    replaced : tuple of pathlib.Path
        The files of an earlier :func:`codegen` that this one replaced.
    clamp : bool
        Whether the outputs are clamped to the actuator limits.
    outputs : tuple of str
        The output entries (``U1..U4``, ``Omega1..Omega4``, ``v1..v4``).
    """

    source: Path
    header: Path
    name: str
    precision: str
    nx: int
    nxc: int
    nref: int
    nu: int
    dt: float
    controller: str
    function: ca.Function
    replaced: tuple = ()
    clamp: bool = False
    outputs: tuple = ()

    @property
    def files(self) -> tuple:
        """``(source, header)``."""
        return (self.source, self.header)

    def compile(self, output=None, *, cc=None, flags=("-O2",)) -> Path:
        """Build a shared library from the generated source with the system compiler.

        Parameters
        ----------
        output : str or Path, optional
            Library path (default: ``<name>.so`` next to the source).
        cc : str, optional
            Compiler (default: :func:`quadctl._compile.compiler`).
        flags : sequence of str
            Extra flags (``-shared -fPIC`` are always given).

        Returns
        -------
        pathlib.Path

        Raises
        ------
        RuntimeError
            Without a compiler, or if compilation fails (with its messages).
        """
        cc = cc or _compile.compiler()
        if cc is None:
            raise RuntimeError("no C compiler found (set CC, or install cc/gcc/clang)")
        out = Path(output) if output is not None else self.source.with_suffix(".so")
        cmd = [cc, *flags, "-shared", "-fPIC", "-o", str(out), str(self.source), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {self.source.name} failed ({' '.join(cmd)}):\n"
                               f"{proc.stderr}")
        return out

    def load(self, library=None):
        """The compiled ``<name>_step`` as a Python callable (through ctypes).

        Parameters
        ----------
        library : str or Path, optional
            A library built by :meth:`compile` (built now if omitted, in a
            temporary folder).

        Returns
        -------
        callable
            ``step(x, xc, R) -> (u, xc_next)`` on numpy arrays (``R`` of
            shape ``(NCH, NORD)``), computing in the generated precision.
        """
        lib, real, dtype, ptr = _open(self, library)
        fn = getattr(lib, f"{self.name}_step")
        fn.argtypes = [ptr, ptr, ptr, ptr, ptr]
        fn.restype = ctypes.c_int
        nx, nxc, nref, nu = self.nx, self.nxc, self.nref, self.nu

        def arr(a, n):
            a = np.ascontiguousarray(np.asarray(a, dtype=dtype).reshape(-1))
            if a.size != n:
                raise ValueError(f"expected {n} numbers, got {a.size}")
            return a

        def step(x, xc, R):
            xa, xca = arr(x, nx), arr(xc, nxc) if nxc else np.zeros(1, dtype)
            Ra = arr(np.asarray(R, dtype=float).reshape(len(REF_CHANNELS), -1).T, nref)
            u, xn = np.zeros(nu, dtype), np.zeros(max(nxc, 1), dtype)
            rc = fn(*(a.ctypes.data_as(ptr) for a in (xa, xca, Ra, u, xn)))
            if rc != 0:
                raise RuntimeError(f"{self.name}_step returned {rc}")
            return u.astype(float), xn[:nxc].astype(float)

        step.library = lib
        return step


def _write_generated(folder: Path, name: str, precision: str, functions, header: str,
                     body: str) -> tuple:
    """Write ``<name>.c`` and ``<name>.h``: CasADi's code of ``functions`` with quadctl's
    header text (documentation, sizes, prototypes) and entry points (``body``), each
    file with its own real type and helper symbols; recorded in the folder's manifest.

    One firmware, several laws: CasADi names its helpers ``casadi_*`` and guards
    ``casadi_real`` with ``#ifndef``, so the first header included would set every
    file's type; each file gets ``<name>_real`` and ``<name>_*`` instead, and
    ``casadi_real`` stays an alias."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True,
                                         "casadi_real": PRECISIONS[precision]})
    for f in functions:
        gen.add(f)
    c_text = gen.dump()
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + "/")
        h_text = (Path(tmp) / f"{name}.h").read_text()
    marker = "#ifdef __cplusplus\n} /* extern \"C\" */"

    def before_end(text, extra):
        return text.replace(marker, extra + marker, 1) if marker in text else text + extra

    h_text = before_end(h_text, header)
    c_text = before_end(c_text, body + "\n")
    c_text, h_text = (_own_names(t, name) for t in (c_text, h_text))
    h_text = before_end(h_text, f"#ifndef casadi_real\n#define casadi_real {name}_real\n#endif\n")
    src, hdr = folder / f"{name}.c", folder / f"{name}.h"
    src.write_text(c_text)
    hdr.write_text(h_text)
    Manifest(folder).record(src, hdr)
    return src, hdr


def _open(code, library):
    """``(lib, real, dtype, ptr)``: the generated code's library (built now, in a
    temporary folder, if ``library`` is None) and its number types."""
    if library is None:
        library = code.compile(Path(tempfile.mkdtemp(prefix="quadctl_codegen_"))
                               / f"{code.name}.so")
    lib = ctypes.CDLL(str(library))
    real = ctypes.c_double if code.precision == "double" else ctypes.c_float
    dtype = np.float64 if code.precision == "double" else np.float32
    return lib, real, dtype, ctypes.POINTER(real)


def _wrapper(name: str, f: ca.Function) -> tuple[str, str]:
    """The ``<name>_step`` C wrapper: prototype (for the header) and definition."""
    ev = f"{name}_eval"
    proto = (f"/* One control step: x[{name.upper()}_NX], xc[{name.upper()}_NXC], "
             f"ref[{name.upper()}_NREF] in;\n"
             f"   u[{name.upper()}_NU], xc_next[{name.upper()}_NXC] out.  Returns 0 on success.\n"
             f"   Work arrays are static: not reentrant. */\n"
             f"int {name}_step(const casadi_real *x, const casadi_real *xc, "
             f"const casadi_real *ref, casadi_real *u, casadi_real *xc_next);\n")
    body = f"""
/* ---- quadctl: the documented entry point ---------------------------------- */
CASADI_SYMBOL_EXPORT int {name}_step(const casadi_real *x, const casadi_real *xc,
                                    const casadi_real *ref, casadi_real *u,
                                    casadi_real *xc_next) {{
  static casadi_int iw[{max(1, f.sz_iw())}];
  static casadi_real w[{max(1, f.sz_w())}];
  const casadi_real *arg[{max(3, f.sz_arg())}] = {{0}};
  casadi_real *res[{max(2, f.sz_res())}] = {{0}};
  arg[0] = x;
  arg[1] = xc;
  arg[2] = ref;
  res[0] = u;
  res[1] = xc_next;
  return {ev}(arg, res, iw, w, 0);
}}
"""
    return proto, body


def codegen(controller: Controller, path, *, model=None, name: str | None = None,
            precision: str = "double", gains=None, params=None,
            dt: float = 1e-3, overwrite: bool = False, clamp: bool = False,
            output: str | None = None, sensors=None) -> GeneratedCode:
    """Write the standalone C source and header of a control law.

    Parameters
    ----------
    controller : Controller
        Any quadctl law (PID, sliding mode, backstepping, a position loop,
        a user's law).
    path : str or Path
        Folder to write ``<name>.c`` and ``<name>.h`` into (created).
    model : QuadrotorModel, optional
        The model the law is designed for (default: see :func:`step_function`).
    name : str, optional
        Prefix of the file and C symbol names (a C identifier); default the
        class name in lower case.
    precision : {"double", "single"}
        C type of every number (``casadi_real``).
    gains : Gains, optional
        Built into the code; default the controller's.
    params : QuadrotorParams, optional
        Parameters the law believes; default the model's.
    dt : float
        Sample period of the controller-state update [s] (also ``<NAME>_DT``
        in the header): the period the code must be called at.
    clamp : bool
        For flight: the outputs within the actuator limits of ``params``, as
        the plant applies them: a wrench law outputs the wrench of its rotor
        speeds clipped to ``[omega_min, omega_max]`` (eq 3.27 and back), a
        rotor-speed law the clipped speeds, a voltage law the voltages within
        the supply.  Default ``False`` (the law's raw command).
    output : {None, "rotor_speed"}
        ``"rotor_speed"``: a wrench law outputs the four rotor-speed
        commands [rad/s] (the inverse mixer, clipped to the limits), what an
        electronic speed controller takes.
    sensors : Sensors, optional
        With an estimator (:mod:`quadctl.estimators`) in place of the law:
        the sensors whose noise model it is built with; ``dt`` is then its
        period.  It writes ``<name>_init(x0, state)`` and ``<name>_step(state,
        imu, pos, pos_new, alt, alt_new, state_next, xhat)`` and returns a
        :class:`GeneratedEstimator` (see :func:`estimator_functions`).
    overwrite : bool
        Replace ``<name>.c`` / ``<name>.h`` even where quadctl did not write
        them (or they were edited since).  By default only the files of an
        earlier :func:`codegen` in that folder, unchanged since (its
        manifest ``.quadctl-manifest.json``), are replaced
        (:attr:`GeneratedCode.replaced`).

    Returns
    -------
    GeneratedCode

    Raises
    ------
    ValueError
        For an unknown precision or a name that is not a C identifier.
    FileExistsError
        ``<name>.c`` or ``<name>.h`` exists, quadctl did not write it (or it
        was edited since) and ``overwrite`` is false: before any work.

    Examples
    --------
    >>> import tempfile, quadctl as qc
    >>> with tempfile.TemporaryDirectory() as d:
    ...     code = codegen(qc.SlidingMode(), d, precision="single")
    ...     "int slidingmode_step(" in code.header.read_text(), code.nxc
    (True, 0)
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    if not isinstance(overwrite, (bool, np.bool_)):
        raise TypeError(f"overwrite must be a bool, got {overwrite!r}")
    name = name if name is not None else type(controller).__name__.lower()
    if not (isinstance(name, str) and _NAME.match(name)):
        raise ValueError(f"name must be a C identifier, got {name!r}")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"path: {folder} is a file, not a folder")
    replaced = check_replaceable([folder / f"{name}.c", folder / f"{name}.h"], "codegen",
                                 overwrite=bool(overwrite))
    from .estimators import Estimator
    from .model import QuadrotorModel, _INPUT_NAMES

    if isinstance(controller, Estimator):
        if sensors is None:
            raise ValueError("codegen of an estimator needs sensors=quadctl.sensors.Sensors(...) "
                             "(its noise model is built in)")
        folder.mkdir(parents=True, exist_ok=True)
        return _estimator_codegen(controller, folder, name, precision, sensors, model, dt,
                                  replaced)

    if model is None:
        model = QuadrotorModel(actuation="voltage" if controller.output == "voltage" else "wrench")
    f = step_function(controller, model, gains=gains, params=params, dt=dt, name=name,
                      clamp=clamp, output=output)
    folder.mkdir(parents=True, exist_ok=True)
    nx, nxc, nref, nu = (f.size1_in(0), f.size1_in(1), f.numel_in(2), f.size1_out(0))
    proto, body = _wrapper(name, f)
    N = name.upper()
    outs = _INPUT_NAMES["rotor_speed" if output == "rotor_speed" else controller.output]
    doc = _header_doc(name, controller, model, precision, dt, clamp, outs)
    sizes = (f"#define {N}_NX {nx}\n#define {N}_NXC {nxc}\n#define {N}_NCH {len(REF_CHANNELS)}\n"
             f"#define {N}_NORD {RefView.ORDERS}\n#define {N}_NREF {nref}\n#define {N}_NU {nu}\n"
             f"#define {N}_DT {float(dt)!r}\n")
    src, hdr = _write_generated(folder, name, precision, (f,), doc + sizes + proto, body)
    return GeneratedCode(source=src, header=hdr, name=name, precision=precision, nx=nx,
                         nxc=nxc, nref=nref, nu=nu, dt=float(dt),
                         controller=type(controller).__name__, function=f,
                         replaced=tuple(replaced), clamp=bool(clamp), outputs=tuple(outs))


def _state_unit(name: str) -> str:
    if name.startswith("Omega"):
        return "rad/s"
    rate = name.startswith("d")
    base = name[1:] if rate else name
    lin = base in {c.state for c in _channels(_POSITION)}
    return ("m" if lin else "rad") + ("/s" if rate else "")


def _header_doc(name, controller, model, precision, dt, clamp, outs) -> str:
    """The header's comment: what every array holds, in order, with its units."""
    N = name.upper()
    units = {"U1": "N", "U2": "N m", "U3": "N m", "U4": "N m"}
    lines = [f"{name}: the {type(controller).__name__} law of quadctl, generated with its "
             "gains and parameters built in",
             f"({precision} precision).  Call {name}_step every {N}_DT = {dt:g} s (the "
             "sample period of xc_next).", "",
             f"x[{N}_NX], the plant state (eq 3.25, z up):"]
    lines += [f"  x[{i}] {n} [{_state_unit(n)}]" for i, n in enumerate(model.state_names)]
    rule = "its next value" if controller.discrete_law else "xc_next = xc + dt * xc_dot"
    lines += [f"xc[{N}_NXC], the controller state ({rule}):"]
    lines += [f"  xc[{i}] {n}" for i, n in enumerate(controller.state_names)] or ["  (none)"]
    lines += [f"ref[{N}_NREF], column-major: ref[c + {N}_NCH * o] is the o-th time "
              f"derivative (o = 0..{N}_NORD-1)", "  of channel c:"]
    for c, ch in enumerate(REF_CHANNELS):
        u = "m" if ch in {k.state for k in _channels(_POSITION)} else "rad"
        lines.append(f"  c = {c}: {ch} [{u}, {u}/s, {u}/s^2, ...]")
    what = ("clamped to the actuator limits of the parameters built in" if clamp
            else "the law's command, not clamped")
    lines += [f"u[{N}_NU], {what}:"]
    lines += [f"  u[{i}] {n} [{units.get(n, 'rad/s' if n.startswith('Omega') else 'V')}]"
              for i, n in enumerate(outs)]
    body = "\n".join(("   " + ln) if ln else "" for ln in lines)
    return "/* " + body.lstrip() + " */\n"


def estimator_functions(estimator, sensors, model=None, *, period: float = 2e-3,
                        name: str = "est") -> tuple:
    """The two Functions :func:`codegen` emits for an estimator.

    ``<name>_init_eval(x0) -> state``: the filter's state for the published
    initial state ``x0`` (12 entries; the covariance at its initial value).
    ``<name>_eval(state, imu, pos, pos_new, alt, alt_new) -> (state_next,
    xhat)``: one step of ``period`` with the IMU sample of that period
    (``gyro_x..accel_z``), a position fix and an altitude (used where their
    flag is 1), and the published estimate ``xhat``.  The sensors' noise
    model, the period and the model's gravity are built in.
    """
    from .estimators import Estimator
    from .model import QuadrotorModel
    from .sensors import Sensors

    if not isinstance(estimator, Estimator):
        raise TypeError(f"estimator must be a quadctl Estimator, got {type(estimator).__name__}")
    if not isinstance(sensors, Sensors):
        raise TypeError(f"sensors must be a quadctl.sensors.Sensors, got "
                        f"{type(sensors).__name__}")
    model = QuadrotorModel() if model is None else model
    if not is_real(period) or not (math.isfinite(period) and period > 0):
        raise ValueError(f"dt must be a positive sample period [s], got {period!r}")
    names = estimator.state_names()
    nums = dict(zip(estimator.numbers(), (ca.DM(v) for v in estimator.values(
        sensors, 1.0 / sensors.imu.rate, float(period)))))
    g = float(model.params.g)
    keys = [k for k, _ in sensors.parts() if k != "imu"]
    st = ca.SX.sym("state", len(names))
    imu = ca.SX.sym("imu", 6)
    pos, alt = ca.SX.sym("pos", 3), ca.SX.sym("alt", 1)
    pos_new, alt_new = ca.SX.sym("pos_new"), ca.SX.sym("alt_new")
    x0 = ca.SX.sym("x0", 12)
    seen = {"position": st[names.index("pos_seen")], "altimeter": st[names.index("alt_seen")]}
    flag = {"position": pos_new, "altimeter": alt_new}
    value = {"position": pos, "altimeter": alt}

    def meas(stamps):
        m = {"imu": imu, "imu_sample": 1.0}
        for k in keys:
            m[k] = value[k]
            m[f"{k}_sample"] = stamps[k]
        return m

    # the first sample: the estimate at x0, no fix used
    zero, one = ca.SX(0.0), ca.SX(1.0)
    first, s0, _ = estimator.build(model, ca.SX.zeros(len(names)), meas({k: -2e9 for k in keys}),
                                   zero, one, float(period), nums, x0, ca.SX.zeros(15), g)
    init = ca.Function(f"{name}_init_eval", [x0], [s0], ["x0"], ["state"])
    xhat, nxt, _ = estimator.build(model, st, meas({k: seen[k] + flag[k] for k in keys}), one,
                                   one, float(period), nums, ca.SX.zeros(12), ca.SX.zeros(15), g)
    step = ca.Function(f"{name}_eval", [st, imu, pos, pos_new, alt, alt_new],
                       [ca.cse(nxt), ca.cse(xhat)],
                       ["state", "imu", "pos", "pos_new", "alt", "alt_new"],
                       ["state_next", "xhat"])
    return init, step


@dataclass(frozen=True)
class GeneratedEstimator:
    """What :func:`codegen` wrote for an estimator.

    Attributes
    ----------
    source, header : pathlib.Path
    name : str
    precision : str
    n_state : int
        Length of the filter's state (``<NAME>_NSTATE``).
    dt : float
        The period built in [s].
    estimator : str
    functions : tuple of casadi.Function
        ``(init, step)``, see :func:`estimator_functions`.
    replaced : tuple of pathlib.Path
    """

    source: Path
    header: Path
    name: str
    precision: str
    n_state: int
    dt: float
    estimator: str
    functions: tuple
    replaced: tuple = ()

    @property
    def files(self) -> tuple:
        return (self.source, self.header)

    def compile(self, output=None, *, cc=None, flags=("-O2",)) -> Path:
        """As :meth:`GeneratedCode.compile`."""
        return GeneratedCode.compile(self, output, cc=cc, flags=flags)

    def load(self, library=None):
        """``(init, step)`` as Python callables through ctypes: ``init(x0) -> state``,
        ``step(state, imu, pos, pos_new, alt, alt_new) -> (state_next, xhat)``."""
        lib, real, dtype, ptr = _open(self, library)
        fi, fs = getattr(lib, f"{self.name}_init"), getattr(lib, f"{self.name}_step")
        fi.argtypes, fi.restype = [ptr, ptr], ctypes.c_int
        fs.argtypes = [ptr, ptr, ptr, real, ptr, real, ptr, ptr]
        fs.restype = ctypes.c_int
        n = self.n_state

        def arr(a, k):
            a = np.ascontiguousarray(np.asarray(a, dtype=dtype).reshape(-1))
            if a.size != k:
                raise ValueError(f"expected {k} numbers, got {a.size}")
            return a

        def init(x0):
            out = np.zeros(n, dtype)
            fi(arr(x0, 12).ctypes.data_as(ptr), out.ctypes.data_as(ptr))
            return out.astype(float)

        def step(state, imu, pos=(0.0, 0.0, 0.0), pos_new=0, alt=(0.0,), alt_new=0):
            nxt, xhat = np.zeros(n, dtype), np.zeros(12, dtype)
            a = [arr(state, n), arr(imu, 6), arr(pos, 3), arr(alt, 1)]
            rc = fs(a[0].ctypes.data_as(ptr), a[1].ctypes.data_as(ptr), a[2].ctypes.data_as(ptr),
                    real(float(pos_new)), a[3].ctypes.data_as(ptr), real(float(alt_new)),
                    nxt.ctypes.data_as(ptr), xhat.ctypes.data_as(ptr))
            if rc != 0:
                raise RuntimeError(f"{self.name}_step returned {rc}")
            return nxt.astype(float), xhat.astype(float)

        return init, step


def _estimator_codegen(estimator, folder, name, precision, sensors, model, dt, replaced):
    init, step = estimator_functions(estimator, sensors, model, period=dt, name=name)
    N, n = name.upper(), step.size1_in(0)
    from .model import STATE_NAMES

    doc = (f"/* {name}: the {type(estimator).__name__} estimator of quadctl, with the noise "
           f"model of its sensors built in\n   ({precision} precision).  Call {name}_step "
           f"every {N}_DT = {dt:g} s with the IMU sample of that period:\n"
           f"   imu[6] = gyro_x, gyro_y, gyro_z [rad/s] (body axes), accel_x, accel_y, accel_z "
           f"[m/s^2] (specific force, +g up at rest);\n"
           f"   pos[3] = x, y, z [m] (inertial, z up) used when pos_new is 1; alt[1] = z [m] "
           f"used when alt_new is 1.\n"
           f"   state[{N}_NSTATE]: the filter's state, made by {name}_init from the initial "
           f"state x0[12].\n"
           f"   xhat[12], the estimated state (eq 3.25): {', '.join(STATE_NAMES)}. */\n")
    sizes = f"#define {N}_NSTATE {n}\n#define {N}_DT {float(dt)!r}\n"
    proto = (f"int {name}_init(const casadi_real *x0, casadi_real *state);\n"
             f"int {name}_step(const casadi_real *state, const casadi_real *imu, "
             f"const casadi_real *pos, casadi_real pos_new, const casadi_real *alt, "
             f"casadi_real alt_new, casadi_real *state_next, casadi_real *xhat);\n")

    def call(fn, args, ress):
        lines = [f"  static casadi_int iw[{max(1, fn.sz_iw())}];",
                 f"  static casadi_real w[{max(1, fn.sz_w())}];",
                 f"  const casadi_real *arg[{max(len(args), fn.sz_arg())}] = {{0}};",
                 f"  casadi_real *res[{max(len(ress), fn.sz_res())}] = {{0}};"]
        lines += [f"  arg[{i}] = {a};" for i, a in enumerate(args)]
        lines += [f"  res[{i}] = {r};" for i, r in enumerate(ress)]
        lines.append(f"  return {fn.name()}(arg, res, iw, w, 0);")
        return "\n".join(lines)

    body = (f"\n/* ---- quadctl: the documented entry points ---- */\n"
            f"CASADI_SYMBOL_EXPORT int {name}_init(const casadi_real *x0, casadi_real *state) "
            f"{{\n{call(init, ['x0'], ['state'])}\n}}\n"
            f"CASADI_SYMBOL_EXPORT int {name}_step(const casadi_real *state, "
            f"const casadi_real *imu, const casadi_real *pos, casadi_real pos_new, "
            f"const casadi_real *alt, casadi_real alt_new, casadi_real *state_next, "
            f"casadi_real *xhat) {{\n"
            f"{call(step, ['state', 'imu', 'pos', '&pos_new', 'alt', '&alt_new'], ['state_next', 'xhat'])}\n}}\n")
    src, hdr = _write_generated(folder, name, precision, (init, step), doc + sizes + proto,
                                body)
    return GeneratedEstimator(source=src, header=hdr, name=name, precision=precision,
                              n_state=n, dt=float(dt), estimator=type(estimator).__name__,
                              functions=(init, step), replaced=tuple(replaced))
