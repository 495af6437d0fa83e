"""The compiled-code cache: string code generation, and every failure ends on the VM.

Each test points ``QUADCTL_CACHE`` at its own folder.  The oracle is CasADi's
virtual machine evaluating the same Function (and, for the small Function used
here, its closed form): whatever goes wrong with the cache, the numbers a
caller gets are those numbers.
"""

import hashlib
import os
import sys
import threading
import warnings

import casadi as ca
import numpy as np
import pytest

from quadctl import _compile

needs_cc = pytest.mark.skipif(_compile.compiler() is None, reason="no C compiler")
X = np.array([0.3, -1.2, 2.5])


def small(tag):
    """A small Function with a closed form: f(x) = sin(x) * x0 + x^2."""
    x = ca.SX.sym("x", 3)
    return ca.Function(f"qc_test_{tag}", [x], [ca.sin(x) * x[0] + x ** 2], ["x"], ["y"])


def exact(x):
    return np.sin(x) * x[0] + x ** 2


def value(fun):
    return np.asarray(fun(X)).ravel()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("QUADCTL_CACHE", str(folder))
    return folder


def libraries(folder):
    return sorted(p.name for p in folder.glob("*.so"))


def runtime_warnings(record):
    return [w for w in record if issubclass(w.category, RuntimeWarning)]


def test_c_source_is_a_string_and_nothing_touches_the_working_directory(cache, tmp_path,
                                                                        monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    f = small("source")
    src = _compile.c_source(f)
    assert isinstance(src, str) and "int qc_test_source(" in src
    if _compile.compiler() is not None:
        assert _compile.compile_function(f) is not None
    assert os.getcwd() == str(work) and list(work.iterdir()) == []
    with pytest.raises(TypeError, match="fun"):
        _compile.c_source("not a function")


@needs_cc
def test_compiled_equals_vm_and_is_reused(cache):
    f = small("reuse")
    cf = _compile.compile_function(f)
    assert cf is not None and "External" in repr(cf)
    np.testing.assert_allclose(value(cf), value(f), rtol=1e-14)
    np.testing.assert_allclose(value(f), exact(X), rtol=1e-14)
    (name,) = libraries(cache)
    stamp = (cache / name).stat().st_mtime_ns
    again = _compile.compile_function(f)
    np.testing.assert_allclose(value(again), value(f), rtol=1e-14)
    assert libraries(cache) == [name] and (cache / name).stat().st_mtime_ns == stamp
    assert not [p for p in cache.iterdir() if p.is_dir()]  # no build folders left behind


@needs_cc
@pytest.mark.parametrize("where", ["file", "under a file"])
def test_unwritable_cache_falls_back_with_one_warning(tmp_path, monkeypatch, where):
    # the tests may run as root, where permissions stop no write: a path that is,
    # or lies under, a regular file cannot be a folder for anyone
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file")
    folder = blocker if where == "file" else blocker / "cache"
    monkeypatch.setenv("QUADCTL_CACHE", str(folder))
    f, g = small("ro_a"), small("ro_b")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        results = [_compile.compile_function(h) for h in (f, g, f)]
    assert results == [None, None, None]
    (w,) = runtime_warnings(record)
    assert str(folder) in str(w.message) and "QUADCTL_CACHE" in str(w.message)
    assert blocker.read_text() == "a file"
    np.testing.assert_allclose(value(f), exact(X), rtol=1e-14)  # what the caller runs


@needs_cc
@pytest.mark.parametrize("damage", ["truncated", "truncated, digest kept", "foreign"])
def test_damaged_library_is_rebuilt(tmp_path, monkeypatch, damage):
    good = tmp_path / "good"
    monkeypatch.setenv("QUADCTL_CACHE", str(good))
    f = small("damaged")
    reference = value(_compile.compile_function(f))
    (name,) = libraries(good)
    data = (good / name).read_bytes()
    digest = (good / name).with_suffix(".sha256")

    planted = tmp_path / "planted"  # a fresh path: nothing of it is loaded yet
    planted.mkdir()
    so = planted / name
    if damage == "foreign":  # loads nowhere, and its digest matches
        so.write_bytes(b"\x7fELF" + b"\0" * 60)
        so.with_suffix(".sha256").write_text(hashlib.sha256(so.read_bytes()).hexdigest())
    else:
        so.write_bytes(data[:len(data) // 3])
        if damage == "truncated, digest kept":
            so.with_suffix(".sha256").write_text(digest.read_text())
    monkeypatch.setenv("QUADCTL_CACHE", str(planted))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        cf = _compile.compile_function(f)
    assert not runtime_warnings(record)
    assert cf is not None
    np.testing.assert_allclose(value(cf), reference, rtol=1e-14)
    np.testing.assert_allclose(value(cf), value(f), rtol=1e-14)
    assert so.stat().st_size == len(data)


def fake_compiler(tmp_path, body):
    cc = tmp_path / "fakecc"
    cc.write_text("#!/bin/sh\n" + body)
    cc.chmod(0o755)
    return str(cc)


@pytest.mark.parametrize("kind", ["writes junk", "fails"])
def test_a_compiler_that_cannot_build_ends_on_the_vm(cache, tmp_path, monkeypatch, kind):
    body = ('while [ $# -gt 0 ]; do [ "$1" = -o ] && echo junk > "$2"; shift; done\n'
            if kind == "writes junk" else "echo 'no such thing' >&2; exit 1\n")
    monkeypatch.setattr(_compile, "compiler", lambda: fake_compiler(tmp_path, body))
    f = small(f"badcc_{kind.split()[0]}")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        assert _compile.compile_function(f) is None
        assert _compile.compile_function(f) is None
    (w,) = runtime_warnings(record)
    assert f.name() in str(w.message)
    if kind == "fails":
        assert "no such thing" in str(w.message)  # the compiler's own words
    elif sys.platform.startswith("linux"):
        assert "does not load (" in str(w.message) and "file too short" in str(w.message)
    np.testing.assert_allclose(value(f), exact(X), rtol=1e-14)


def test_no_compiler_is_silent(cache, monkeypatch):
    monkeypatch.setattr(_compile, "compiler", lambda: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _compile.compile_function(small("nocc")) is None
    assert not cache.exists()
    monkeypatch.undo()
    monkeypatch.setenv("QUADCTL_NO_COMPILE", "1")
    assert _compile.compiler() is None


@needs_cc
def test_threads_compile_one_library(cache):
    f = small("threads")
    out = [None] * 4
    go = threading.Barrier(len(out))

    def work(i):
        go.wait()
        out[i] = _compile.compile_function(f)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(out))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(cf is not None for cf in out)
    for cf in out:
        np.testing.assert_allclose(value(cf), value(f), rtol=1e-14)
    assert len(libraries(cache)) == 1
    assert not [p for p in cache.iterdir() if p.is_dir()]


@pytest.mark.slow       # 5 s: a loop compiled, then the same run on the VM
@needs_cc
def test_simulate_through_an_unwritable_cache_warns_once_and_matches_the_vm(tmp_path,
                                                                          monkeypatch):
    import quadctl as qc

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("QUADCTL_CACHE", str(blocker / "cache"))
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=1.0)
    qc.simulation.clear_cache()  # a loop loaded in this process would need no cache
    gains = [qc.PIDGains()] * 200  # a run long enough to build the compiled loop for
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        runs = [qc.simulate_batch(model, qc.PID(), sc, gains=gains) for _ in range(2)]
    qc.simulation.clear_cache()
    assert len(runs[0]) == len(runs[1]) == 200
    assert {r.backend for rs in runs for r in rs} == {"vm"}
    assert len([w for w in runtime_warnings(record) if "cache folder" in str(w.message)]) == 1
    vm = qc.simulate(model, qc.PID(), sc, backend="vm")
    for rs in runs:
        np.testing.assert_array_equal(rs[0].x, vm.x)
        np.testing.assert_array_equal(rs[-1].x, vm.x)


# -- C code of SX Functions: scalar and SIMD lanes --------------------------------------
_EMIT_TEST_DRIVER = r"""
void run(const double *x, double *y, int n) {  /* n rows, row-major, NL at a time */
    for (int b = 0; b < n; b += NL) {
        T xv[NIN], yv[NOUT];
        const T *in[1] = {xv};
        T *out[1] = {yv};
        for (int j = 0; j < NIN; ++j)
            for (int l = 0; l < NL; ++l) LANE(xv[j], l) = x[(long)(b + (b + l < n ? l : 0)) * NIN + j];
        qc_f(in, out);
        for (int k = 0; k < NOUT; ++k)
            for (int l = 0; l < NL && b + l < n; ++l) y[(long)(b + l) * NOUT + k] = LANE(yv[k], l);
    }
}
"""


@pytest.mark.skipif(_compile.compiler() is None, reason="no C compiler")
@pytest.mark.parametrize("lanes", [1, 4])
def test_emitted_c_computes_what_casadi_computes(tmp_path, monkeypatch, lanes):
    """Every lane of the emitted code gives CasADi's VM's numbers bit for bit for every
    operation it translates, NaN, inf and signed zeros included (fmax/fmin skip NaN;
    if_else of a NaN branch is 0 where not taken; sign keeps a zero's sign)."""
    import ctypes

    monkeypatch.setenv("QUADCTL_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    outs = [a + b, a - b, a * b, a / b, -a, 2 * a, a ** 2, 1 / a, ca.fabs(a), ca.sqrt(a),
            ca.cos(a), ca.sin(b), ca.tan(a), ca.fmax(a, b), ca.fmin(a, b), a < b, a <= b,
            a == b, a != b, ca.logic_not(a), ca.logic_and(a, b), ca.logic_or(a, c),
            ca.if_else(c > 0, a, b), ca.sign(a), ca.exp(ca.fmin(a, 50)), ca.log(a), ca.tanh(b),
            ca.atan2(a, b), a ** b, a ** 3, ca.asin(a), ca.acos(b), ca.atan(a), ca.floor(a),
            ca.ceil(b), ca.fmod(a, b), ca.copysign(a, b), ca.erf(a), ca.sinh(a), ca.cosh(b),
            ca.asinh(a), ca.acosh(b), ca.atanh(a), ca.log1p(a), ca.expm1(b), ca.hypot(a, b),
            ca.remainder(a, b), ca.constpow(a, 0.5) if hasattr(ca, "constpow") else a]
    f = ca.Function("qc_emit_test", [x], [ca.vertcat(*outs)])
    T, LANE = ("double", "(v)") if lanes == 1 else ("vd", "(v)[l]")
    src = (_compile.c_prelude(lanes) + ("#define NL 1\n" if lanes == 1 else "")
           + _compile.emit_c(f, "qc_f", lanes)
           + f"#define NIN 3\n#define NOUT {len(outs)}\n#define T {T}\n"
           + f"#define LANE(v, l) {LANE}\n" + _EMIT_TEST_DRIVER)
    lib = _compile.compile_library(f"qc_emit_test_{lanes}", src)
    assert lib is not None
    vals = [0.0, -0.0, 0.5, -0.75, 1.5, -2.25, 3.0, np.inf, -np.inf, np.nan, 1e-300, 7.0]
    rng = np.random.default_rng(0)
    X = np.array([[p, q, r] for p in vals for q in vals[:8] for r in (1.0, -1.0)] +
                 rng.normal(size=(37, 3)).tolist())
    Y = np.zeros((len(X), len(outs)))
    P = ctypes.POINTER(ctypes.c_double)
    lib.run(X.ctypes.data_as(P), Y.ctypes.data_as(P), ctypes.c_int(len(X)))
    with np.errstate(all="ignore"):
        want = np.array([np.array(f(row)).ravel() for row in X])
    same = ((Y == want) & (np.signbit(Y) == np.signbit(want))) | (np.isnan(Y) & np.isnan(want))
    bad = np.argwhere(~same)
    assert not bad.size, [(X[i].tolist(), j, Y[i, j], want[i, j]) for i, j in bad[:5]]


def test_emit_c_refuses_what_it_cannot_translate():
    x = ca.SX.sym("x", 2)
    with pytest.raises(NotImplementedError, match="SX Function"):
        y = ca.MX.sym("y")
        _compile.emit_c(ca.Function("m", [y], [y * 2]), "m")
    sp = ca.Function("sp", [x], [ca.SX(ca.Sparsity.diag(2))])
    with pytest.raises(NotImplementedError, match="sparse"):
        _compile.emit_c(sp, "sp")
    with pytest.raises(ValueError, match="lanes must be"):
        _compile.emit_c(ca.Function("f", [x], [x]), "f", lanes=3)


@pytest.mark.skipif(_compile.compiler() is None, reason="no C compiler")
def test_a_background_build_is_taken_once_done(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADCTL_CACHE", str(tmp_path))
    src = "int qc_bg(void) { return 7; }\n"
    b = _compile.build_library("qc_bg_test", src)
    assert _compile.build_library("qc_bg_test", src) is b      # one build per library
    assert b.result().qc_bg() == 7 and b.done()
    assert list(tmp_path.glob("qc_bg_test_*.so"))              # in the cache for the next one
