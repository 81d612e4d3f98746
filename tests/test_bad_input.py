"""Bad input to every binding: the exact fjms.errors class naming the argument, and hypothesis fuzzing
that only fjms.errors exceptions or a correct result come out (never a Rust panic, which pyo3 raises
as pyo3_runtime.PanicException, a BaseException; never TypeError/OverflowError/warnings).
"""

from __future__ import annotations

import math
import re
import warnings
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import fjms
from fjms import discretize, plant
from fjms.errors import FjmsError, ParameterError, ShapeError

P = fjms.Params()
LINK_RATE = np.zeros((8, 2))
LINK_RATE[0, 0] = LINK_RATE[2, 1] = 1.0
B_, S_ = 2, 3


def names(message: str, arg: str) -> bool:
    return re.search(rf"(?<![A-Za-z0-9_]){re.escape(arg)}(?![A-Za-z0-9_])", message) is not None


def K_ok() -> np.ndarray:
    K = np.zeros((2, 8))
    K[0, 0] = K[1, 2] = -100.0
    return K


def valid_args(fn: str) -> tuple[Callable[..., Any], dict[str, Any]]:
    """A valid call of binding ``fn`` as (callable, keyword arguments); positional args by name."""
    x0 = np.zeros((B_, 8))
    seq = np.zeros((B_, S_, 2))
    kseq = np.full((B_, S_, 2), 1000.0)
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    table: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {
        "dynamics": (plant.dynamics, dict(x=np.zeros(8), u=np.zeros(2), w=np.zeros(2), k=np.full(2, 1e3), Bw=LINK_RATE)),
        "rk4_step": (
            plant.rk4_step,
            dict(x=np.zeros(8), u=np.zeros(2), w=np.zeros(2), k=np.full(2, 1e3), Bw=LINK_RATE, Ts=0.01, substeps=2),
        ),
        "simulate": (
            plant.simulate,
            dict(x0=x0, u_seq=seq, w_seq=seq, k_seq=kseq, Bw=LINK_RATE, Ts=0.01, substeps=2, threads=1),
        ),
        "simulate_fixed_gain": (
            plant.simulate_fixed_gain,
            dict(K=K_ok(), x0=x0, w_seq=seq, k_seq=kseq, Bw=LINK_RATE, Ts=0.01, substeps=2, threads=1),
        ),
        "expm": (discretize.expm, dict(M=A)),
        "zoh": (discretize.zoh, dict(A=A, B=np.ones((2, 1)), Ts=0.01)),
        "paper_zoh": (discretize.paper_zoh, dict(A=A, B=np.ones((2, 1)), Ts=0.01)),
    }
    return table[fn]


POSITIONAL = {
    "dynamics": ["x", "u", "w"],
    "rk4_step": ["x", "u", "w"],
    "simulate": ["x0", "u_seq", "w_seq", "k_seq"],
    "simulate_fixed_gain": ["K", "x0", "w_seq", "k_seq"],
    "expm": ["M"],
    "zoh": ["A", "B", "Ts"],
    "paper_zoh": ["A", "B", "Ts"],
}
HAS_PARAMS = {"dynamics", "rk4_step", "simulate", "simulate_fixed_gain"}


def invoke(fn: str, kw: dict[str, Any], params: Any = P) -> Any:
    f, _ = valid_args(fn)
    pos = [kw[n] for n in POSITIONAL[fn]]
    rest = {n: v for n, v in kw.items() if n not in POSITIONAL[fn]}
    if fn in HAS_PARAMS:
        rest["params"] = params
    return f(*pos, **rest)


def call_with(fn: str, **changes: Any) -> Any:
    _, kw = valid_args(fn)
    kw = dict(kw)
    kw.update(changes)
    return invoke(fn, kw)


def test_valid_calls_work() -> None:
    """The baseline calls used below are valid (otherwise every test here would pass vacuously)."""
    for fn in POSITIONAL:
        _, kw = valid_args(fn)
        invoke(fn, kw)


# ----------------------------------------------------------------------------- shapes
SHAPE_CASES = [
    ("dynamics", "x", [(7,), (9,), (8, 1), (1, 8), (), (0,)]),
    ("dynamics", "u", [(1,), (3,), (2, 1), ()]),
    ("dynamics", "w", [(1,), (3,), (1, 2)]),
    ("dynamics", "k", [(1,), (3,), (2, 2)]),
    ("dynamics", "Bw", [(8,), (8, 3), (2, 8), (7, 2), (8, 2, 1)]),
    ("rk4_step", "x", [(7,), (8, 1)]),
    ("rk4_step", "u", [(3,)]),
    ("rk4_step", "w", [(3,)]),
    ("rk4_step", "k", [(1,)]),
    ("rk4_step", "Bw", [(2, 8)]),
    ("simulate", "x0", [(8,), (B_, 7), (B_ + 1, 8), (B_, 8, 1)]),
    ("simulate", "u_seq", [(B_, S_), (B_ + 1, S_, 2), (B_, S_, 3), (S_, 2)]),
    ("simulate", "w_seq", [(B_, S_ + 1, 2), (B_, S_, 1), (B_ + 1, S_, 2)]),
    ("simulate", "k_seq", [(B_, S_ - 1, 2), (B_, S_, 3), (B_, S_)]),
    ("simulate", "Bw", [(8, 3)]),
    ("simulate_fixed_gain", "K", [(8, 2), (2, 7), (16,), (1, 2, 8)]),
    ("simulate_fixed_gain", "x0", [(8,), (B_ + 1, 8)]),
    ("simulate_fixed_gain", "w_seq", [(B_, S_, 1), (B_ + 1, S_, 2), (B_, S_)]),
    ("simulate_fixed_gain", "k_seq", [(B_, S_ + 1, 2), (B_, S_, 1)]),
    ("simulate_fixed_gain", "Bw", [(8,)]),
    ("expm", "M", [(2, 3), (3,), (2, 2, 2), ()]),
    ("zoh", "A", [(2, 3), (2,), (3, 3)]),
    ("zoh", "B", [(3, 1), (2,), (2, 1, 1)]),
    ("paper_zoh", "A", [(2, 3), (3, 3)]),
    ("paper_zoh", "B", [(3, 1), (2,)]),
]
SHAPE_PARAMS = [(fn, arg, shp) for fn, arg, shapes in SHAPE_CASES for shp in shapes]


def fill_for(arg: str, shape: tuple[int, ...]) -> np.ndarray:
    """A finite array of the given shape whose values would be valid for ``arg``."""
    a = np.full(shape, 1000.0 if arg in ("k", "k_seq") else 0.5)
    if len(shape) == 2 and shape[0] == shape[1]:
        a += np.eye(shape[0])  # keep square matrices well conditioned (paper_zoh must see the shape first)
    return a


@pytest.mark.parametrize("fn,arg,shape", SHAPE_PARAMS, ids=[f"{f}-{a}-{s}" for f, a, s in SHAPE_PARAMS])
def test_wrong_shape(fn: str, arg: str, shape: tuple[int, ...]) -> None:
    with pytest.raises(ShapeError) as info:
        call_with(fn, **{arg: fill_for(arg, shape)})
    assert isinstance(info.value, ValueError)
    assert any(names(str(info.value), a) for a in acceptable_names(fn, arg, shape)), str(info.value)


def acceptable_names(fn: str, arg: str, shape: tuple[int, ...]) -> list[str]:
    """The argument(s) an error message may blame: a batch/horizon length that disagrees with the
    other sequences can be reported on either side of the disagreement."""
    base = valid_args(fn)[1][arg].shape
    batch_args = [a for a in ("x0", "u_seq", "w_seq", "k_seq") if a in valid_args(fn)[1]]
    if arg in batch_args and len(shape) == len(base) and shape[-1] == base[-1]:
        return batch_args
    if fn in ("zoh", "paper_zoh") and arg == "A" and len(shape) == 2 and shape[0] == shape[1]:
        return ["A", "B"]  # a square A whose size disagrees with B's rows
    return [arg]


# ----------------------------------------------------------------------------- values
ARRAY_ARGS = [(fn, a) for fn in POSITIONAL for a in valid_args(fn)[1] if isinstance(valid_args(fn)[1][a], np.ndarray)]
NONFINITE = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("fn,arg", ARRAY_ARGS, ids=[f"{f}-{a}" for f, a in ARRAY_ARGS])
@pytest.mark.parametrize("bad", NONFINITE, ids=repr)
@pytest.mark.parametrize("where", ["first", "last"])
def test_nonfinite_anywhere(fn: str, arg: str, bad: float, where: str) -> None:
    _, kw = valid_args(fn)
    a = np.array(kw[arg], dtype=float)
    a.reshape(-1)[0 if where == "first" else -1] = bad
    with pytest.raises(ParameterError) as info:
        call_with(fn, **{arg: a})
    assert names(str(info.value), arg), str(info.value)


@pytest.mark.parametrize("fn", ["dynamics", "rk4_step"])
@pytest.mark.parametrize("k", [(0.0, 1000.0), (1000.0, -0.0), (-1.0, 1000.0), (1000.0, -1e-300)], ids=repr)
def test_stiffness_not_positive(fn: str, k: tuple[float, float]) -> None:
    with pytest.raises(ParameterError) as info:
        call_with(fn, k=np.array(k))
    assert names(str(info.value), "k"), str(info.value)


@pytest.mark.parametrize("fn", ["simulate", "simulate_fixed_gain"])
@pytest.mark.parametrize("bad", [0.0, -5.0])
def test_stiffness_sequence_not_positive(fn: str, bad: float) -> None:
    kseq = np.full((B_, S_, 2), 1000.0)
    kseq[B_ - 1, S_ - 1, 1] = bad  # the very last entry: a lazy check would miss it
    with pytest.raises(ParameterError) as info:
        call_with(fn, k_seq=kseq)
    assert names(str(info.value), "k_seq"), str(info.value)


@pytest.mark.parametrize("fn", ["rk4_step", "simulate", "simulate_fixed_gain"])
@pytest.mark.parametrize("bad", [0, -1, -(2**40)])
def test_substeps_below_one(fn: str, bad: int) -> None:
    with pytest.raises(ParameterError) as info:
        call_with(fn, substeps=bad)
    assert names(str(info.value), "substeps"), str(info.value)


@pytest.mark.parametrize("fn", ["rk4_step", "simulate", "simulate_fixed_gain"])
@pytest.mark.parametrize("bad", [2**64, 2**70, -(2**70)])
def test_substeps_overflowing_integer(fn: str, bad: int) -> None:
    """Too big for the Rust integer type: still an fjms error, not OverflowError."""
    with pytest.raises(FjmsError) as info:
        call_with(fn, substeps=bad)
    assert names(str(info.value), "substeps"), str(info.value)


@pytest.mark.parametrize("fn", ["rk4_step", "simulate", "simulate_fixed_gain", "zoh", "paper_zoh"])
@pytest.mark.parametrize("bad", [0.0, -0.0, -0.01, math.nan, math.inf, -math.inf], ids=repr)
def test_sample_time_invalid(fn: str, bad: float) -> None:
    with pytest.raises(ParameterError) as info:
        call_with(fn, Ts=bad)
    assert names(str(info.value), "Ts"), str(info.value)


@pytest.mark.parametrize("fn", sorted(HAS_PARAMS))
@pytest.mark.parametrize("bad", [{"m1": 20.0}, "Params()", 3.0, fjms.Params], ids=repr)
def test_params_not_a_params(fn: str, bad: Any) -> None:
    _, kw = valid_args(fn)
    with pytest.raises(ParameterError) as info:
        invoke(fn, dict(kw), params=bad)
    assert names(str(info.value), "params"), str(info.value)


@pytest.mark.parametrize("fn", sorted(HAS_PARAMS))
def test_params_none_means_table2(fn: str) -> None:
    """The facade documents params=None as the Table 2 defaults (the issue makes params required)."""
    _, kw = valid_args(fn)
    kw = dict(kw)
    if fn in ("dynamics", "rk4_step"):
        kw["x"] = np.linspace(-0.1, 0.1, 8)
    a = invoke(fn, kw, params=None)
    b = invoke(fn, kw, params=fjms.Params())
    if fn in ("dynamics", "rk4_step"):
        assert np.array_equal(a, b)
    else:
        assert np.array_equal(a.states, b.states)


def test_invalid_params_never_constructed() -> None:
    """An invalid Params cannot exist (the bindings can rely on that): construction already fails."""
    with pytest.raises(ParameterError):
        fjms.Params(J2=0.0)


@pytest.mark.parametrize("fn", ["simulate", "simulate_fixed_gain"])
@pytest.mark.parametrize("bad", [-1, -(2**70), 2**70])
def test_threads_out_of_range(fn: str, bad: int) -> None:
    with pytest.raises(FjmsError) as info:
        call_with(fn, threads=bad)
    assert names(str(info.value), "threads"), str(info.value)


@pytest.mark.parametrize("fn", ["expm", "zoh", "paper_zoh"])
def test_non_numeric_arrays(fn: str) -> None:
    arg = POSITIONAL[fn][0]
    with pytest.raises(FjmsError) as info:
        call_with(fn, **{arg: [["a", "b"], ["c", "d"]]})
    assert names(str(info.value), arg), str(info.value)


# ----------------------------------------------------------------------------- fuzzing
GOOD_RANGE = {
    "x": 1.0, "u": 100.0, "w": 1.0, "Bw": 2.0, "x0": 1.0, "u_seq": 100.0, "w_seq": 1.0, "K": 50.0,
    "M": 5.0, "A": 5.0, "B": 2.0,
}  # fmt: skip
DTYPES = [np.int8, np.int64, np.uint8, np.float16, np.float32, np.float64, np.bool_, np.complex128, ">f8"]


def expected_shape(fn: str, arg: str, dims: dict[str, int]) -> tuple[int, ...]:
    B, S, n, m = dims["B"], dims["S"], dims["n"], dims["m"]
    return {
        "x": (8,), "u": (2,), "w": (2,), "k": (2,), "Bw": (8, 2), "x0": (B, 8), "u_seq": (B, S, 2),
        "w_seq": (B, S, 2), "k_seq": (B, S, 2), "K": (2, 8), "M": (n, n), "A": (n, n), "B": (n, m),
    }[arg]  # fmt: skip


def good_elements(arg: str) -> st.SearchStrategy[float]:
    if arg in ("k", "k_seq"):
        return st.floats(100.0, 5000.0)
    r = GOOD_RANGE[arg]
    return st.floats(-r, r)


@st.composite
def fuzz_array(draw: st.DrawFn, fn: str, arg: str, dims: dict[str, int]) -> Any:
    shape = expected_shape(fn, arg, dims)
    kind = draw(st.sampled_from(["good", "good", "good", "anyfloat", "anyshape", "dtype", "list", "scalar"]))
    if kind == "good":
        return draw(hnp.arrays(np.float64, shape, elements=good_elements(arg)))
    if kind == "anyfloat":
        return draw(hnp.arrays(np.float64, shape, elements=st.floats(allow_nan=True, allow_infinity=True)))
    if kind == "anyshape":
        shp = draw(hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=9))
        return draw(hnp.arrays(np.float64, shp, elements=good_elements(arg)))
    if kind == "dtype":
        dt = np.dtype(draw(st.sampled_from(DTYPES)))
        return draw(hnp.arrays(dt, shape))
    if kind == "list":
        return draw(hnp.arrays(np.float64, shape, elements=st.floats(allow_nan=True, allow_infinity=True))).tolist()
    return draw(st.one_of(st.none(), st.floats(), st.integers(), st.text(max_size=3), st.just([]), st.just([[]])))


def convert(value: Any) -> tuple[str, np.ndarray | None]:
    """How np.asarray(value, float) fares: ('ok', array), ('either', None) for complex, ('invalid', None)."""
    if isinstance(value, np.ndarray) and value.dtype.kind == "c":
        return "either", None  # complex: np.asarray(..., float) drops the imaginary part with a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return "ok", np.asarray(value, dtype=float)
        except Exception:
            return "invalid", None


def shapes_consistent(fn: str, shp: dict[str, tuple[int, ...]]) -> bool:
    """The structural shape rules of the contract, on the converted arrays."""
    fixed = {"x": (8,), "u": (2,), "w": (2,), "k": (2,), "Bw": (8, 2), "K": (2, 8)}
    for a, s in shp.items():
        if a in fixed and s != fixed[a]:
            return False
    if fn in ("simulate", "simulate_fixed_gain"):
        x0 = shp["x0"]
        if len(x0) != 2 or x0[1] != 8:
            return False
        seqs = [shp[a] for a in ("u_seq", "w_seq", "k_seq") if a in shp]
        if any(len(s) != 3 or s[2] != 2 or s[0] != x0[0] or s[1] != seqs[0][1] for s in seqs):
            return False
    if fn == "expm":
        M = shp["M"]
        return len(M) == 2 and M[0] == M[1]
    if fn in ("zoh", "paper_zoh"):
        A, B = shp["A"], shp["B"]
        return len(A) == 2 and A[0] == A[1] and len(B) == 2 and B[0] == A[0]
    return True


def classify_arrays(fn: str, kw: dict[str, Any]) -> list[str]:
    """Verdicts on the array arguments: 'valid', 'invalid' (an fjms error must come) or 'either'."""
    out = []
    conv: dict[str, np.ndarray] = {}
    for a in POSITIONAL[fn] + ["k", "Bw"]:
        if a not in kw or a == "Ts":
            continue
        v, arr = convert(kw[a])
        out.append(v)
        if arr is not None:
            conv[a] = arr
    if "invalid" in out or "either" in out:
        return out
    if not shapes_consistent(fn, {a: c.shape for a, c in conv.items()}):
        return ["invalid"]
    if not all(np.all(np.isfinite(c)) for c in conv.values()):
        return ["invalid"]
    if any(a in ("k", "k_seq") and not np.all(c > 0) for a, c in conv.items()):
        return ["invalid"]
    if any(c.size == 0 for c in conv.values()):
        return ["either"]  # empty batch / horizon / system: the contract does not say
    if any(np.abs(c).max() > 1e3 * (GOOD_RANGE.get(a, 5000.0)) for a, c in conv.items()):
        return ["either"]  # finite but huge: overflow to inf/NaN or an fjms error are both fine
    if fn in ("expm", "zoh", "paper_zoh") and any(np.abs(c).sum(axis=0).max() > 500.0 for c in conv.values()):
        return ["either"]  # exp(M) may not be representable (e^710 = inf): refusing is fine
    return ["valid"]


def classify_Ts(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return "either"
    return "valid" if math.isfinite(v) and 0 < v <= 1.0 else ("either" if math.isfinite(v) and v > 0 else "invalid")


def classify_substeps(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, int):
        return "either"
    return "valid" if 1 <= v <= 20 else "invalid"


TS_STRATEGY = st.one_of(st.floats(1e-6, 0.05), st.floats(), st.integers(-3, 3), st.none(), st.just("0.01"))
SUBSTEPS_STRATEGY = st.one_of(
    st.integers(1, 20), st.integers(-(2**70), 0), st.sampled_from([2**64, 2**70]), st.floats(-3, 20), st.none()
)
THREADS_STRATEGY = st.one_of(st.none(), st.integers(-2, 3), st.just(2**64))


def check_result(fn: str, res: Any, kw: dict[str, Any], dims: dict[str, int]) -> None:
    def arr(r: Any, shape: tuple[int, ...]) -> None:
        assert isinstance(r, np.ndarray) and r.dtype == np.float64 and r.shape == shape, (type(r), shape)

    if fn in ("dynamics", "rk4_step"):
        arr(res, (8,))
    elif fn in ("simulate", "simulate_fixed_gain"):
        seq = np.asarray(kw["w_seq"], dtype=float)
        Bn, Sn = seq.shape[0], seq.shape[1]
        arr(res.states, (Bn, Sn + 1, 8))
        arr(res.inputs, (Bn, Sn, 2))
        d = res.diverged_at
        assert isinstance(d, np.ndarray) and d.shape == (Bn,) and d.dtype == np.int64
        for b in range(Bn):
            j = int(d[b])
            assert j == -1 or 1 <= j <= Sn
            if j == -1:
                assert np.all(np.isfinite(res.states[b]))
            else:
                assert np.all(np.isfinite(res.states[b, :j])) and np.all(np.isnan(res.states[b, j:]))
    elif fn == "expm":
        n = np.asarray(kw["M"], dtype=float).shape[0]
        arr(res, (n, n))
    else:
        A = np.asarray(kw["A"], dtype=float)
        Bm = np.asarray(kw["B"], dtype=float)
        assert isinstance(res, tuple) and len(res) == 2
        arr(res[0], A.shape)
        arr(res[1], Bm.shape)


def run_fuzz(fn: str, data: st.DataObject) -> None:
    dims = {
        "B": data.draw(st.integers(0, 3)),
        "S": data.draw(st.integers(0, 4)),
        "n": data.draw(st.integers(0, 6)),
        "m": data.draw(st.integers(0, 3)),
    }
    _, base = valid_args(fn)
    kw: dict[str, Any] = {}
    verdicts = []
    for arg in base:
        if arg == "Ts":
            kw[arg] = data.draw(TS_STRATEGY, label=arg)
            verdicts.append(classify_Ts(kw[arg]))
        elif arg == "substeps":
            kw[arg] = data.draw(SUBSTEPS_STRATEGY, label=arg)
            verdicts.append(classify_substeps(kw[arg]))
        elif arg == "threads":
            kw[arg] = data.draw(THREADS_STRATEGY, label=arg)
            verdicts.append("valid" if kw[arg] in (None, 1, 2) else "either")
        else:
            kw[arg] = data.draw(fuzz_array(fn, arg, dims), label=arg)
    verdicts += classify_arrays(fn, kw)
    if fn == "paper_zoh" and "invalid" not in verdicts:
        verdicts.append("either")  # a random A may be singular: refusing it is correct
    try:
        res = invoke(fn, kw)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - a pyo3 PanicException is a BaseException
        assert isinstance(exc, FjmsError), f"{fn} raised {type(exc).__module__}.{type(exc).__name__}: {exc!r}"
        assert any(v != "valid" for v in verdicts), f"{fn} rejected valid input: {exc!r}"
        return
    assert "invalid" not in verdicts, f"{fn} accepted invalid input ({verdicts})"
    check_result(fn, res, kw, dims)


FUZZ_FUNCTIONS = ["dynamics", "rk4_step", "simulate", "simulate_fixed_gain", "expm", "zoh", "paper_zoh"]


@pytest.mark.parametrize("fn", FUZZ_FUNCTIONS)
@settings(max_examples=150)
@given(data=st.data())
def test_fuzz(fn: str, data: st.DataObject) -> None:
    """Hypothesis fuzzing of every binding: only fjms.errors exceptions or a correct result."""
    run_fuzz(fn, data)


@pytest.mark.slow
@pytest.mark.parametrize("fn", FUZZ_FUNCTIONS)
@settings(max_examples=3000)
@given(data=st.data())
def test_fuzz_long(fn: str, data: st.DataObject) -> None:
    """The same fuzzing with 20x the examples."""
    run_fuzz(fn, data)


@pytest.mark.parametrize("fn", POSITIONAL)
def test_integer_too_large_for_float(fn: str) -> None:
    """Python ints beyond the float range (np.asarray raises OverflowError) are an fjms error too."""
    _, kw = valid_args(fn)
    arg = POSITIONAL[fn][0]
    bad = np.asarray(kw[arg]).tolist()
    target = bad
    while isinstance(target[0], list):
        target = target[0]
    target[0] = 10**400
    with pytest.raises(FjmsError) as info:
        call_with(fn, **{arg: bad})
    assert names(str(info.value), arg), str(info.value)


@pytest.mark.parametrize("fn", ["rk4_step", "simulate", "simulate_fixed_gain", "zoh", "paper_zoh"])
def test_sample_time_integer_too_large(fn: str) -> None:
    with pytest.raises(FjmsError) as info:
        call_with(fn, Ts=10**400)
    assert names(str(info.value), "Ts"), str(info.value)


@pytest.mark.parametrize("fn", ["zoh", "paper_zoh"])
@pytest.mark.parametrize("m", [0, 1, 3])
def test_empty_system(fn: str, m: int) -> None:
    """n = 0 (no states): an empty answer or an fjms error, never a Rust panic."""
    f = getattr(discretize, fn)
    try:
        Ad, Bd = f(np.zeros((0, 0)), np.zeros((0, m)), 0.01)
    except FjmsError:
        return
    assert Ad.shape == (0, 0) and Bd.shape == (0, m)
