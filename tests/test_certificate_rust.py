"""The Rust certificate check and null-space projection (rust/src/verify/certificate.rs) against the numpy
reference of :mod:`fjms.lmi.certificate` (``engine="numpy"``).

Certificates: random ones of small LP/SDP data (z in the cone, ``Aᵀz = 0`` on a sparse A), the same made
to fail each way (``Aᵀz`` too large, z outside the cone, ``bᵀz ≥ 0``, NaN/inf, wrong length, overflow,
cones that do not cover z, another kind of cone), edge cases (empty orthant, 1×1 and 0×0 PSD blocks, no
columns), and the real per-step ones: every certificate the moving-horizon controller keeps or re-tries
along samples 0–21 of the paper scenario (benches/data/sdp_states.csv replayed as benches/sdp_bench.py
does; the σ = 0 problems of samples 4–20 are infeasible). Both engines must agree on pass/fail and the
reason, and on the numbers: ``bz``, ``z_norm`` relative; ``atz`` and ``min_eig`` to rounding of the
normalised z (absolute in ``‖z‖∞``: both are near 0 where a certificate passes).
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from fjms import _core
from fjms.errors import ParameterError, ShapeError
from fjms.lmi import certificate as C
from fjms.lmi.warm import WarmState

BENCHES = Path(__file__).resolve().parents[1] / "benches"

#: Relative agreement of bz and z_norm; absolute agreement of atz and min_eig in units of max(1, ‖z‖∞).
REL = 1e-12
ABS = 1e-13


def assert_agree(ref: C.CertificateCheck, got: C.CertificateCheck) -> None:
    assert (got.passed, got.reason) == (ref.passed, ref.reason)
    scale = max(1.0, ref.z_norm) if math.isfinite(ref.z_norm) else 1.0
    for field, atol in (("bz", 0.0), ("z_norm", 0.0), ("atz", ABS * scale), ("min_eig", ABS * scale)):
        a, g = getattr(ref, field), getattr(got, field)
        if math.isnan(a) or math.isinf(a):
            assert (math.isnan(g) and math.isnan(a)) or g == a, (field, a, g)
        else:
            assert abs(g - a) <= REL * abs(a) + atol, (field, a, g)


def both(A, b, z, cones) -> tuple[C.CertificateCheck, C.CertificateCheck]:
    """(numpy, Rust) checks of z, compared."""
    ref = C.check_infeasibility_certificate(A, b, z, cones, engine="numpy")
    got = C.check_infeasibility_certificate(A, b, z, cones)
    assert_agree(ref, got)
    return ref, got


def svec(S: np.ndarray) -> np.ndarray:
    """Clarabel's triangle of the symmetric S (lower triangle row by row, off-diagonals × √2)."""
    r, c = np.tril_indices(S.shape[0])
    return S[r, c] * np.where(r == c, 1.0, math.sqrt(2.0))


CONES = [("l", 3), ("s", 4), ("s", 1), ("l", 0), ("s", 3), ("l", 2)]


def certificate(rng, cones=CONES, n: int = 6, edit=None, rank_drop: bool = False):
    """(A csc (m, n), b, z, cones): z in the cones (a PSD block of rank k − 1 where ``rank_drop``, on the
    boundary), ``edit(z)`` applied, then a sparse A with ``Aᵀz = 0`` and b with ``bᵀz = −c``, c in [0.5, 3)."""
    parts = []
    for kind, k in cones:
        if kind == "l":
            parts.append(np.abs(rng.standard_normal(k)))
        else:
            G = rng.standard_normal((k, max(k - 1, 1) if rank_drop else k))
            parts.append(svec(G @ G.T))
    z = np.concatenate(parts)
    if edit is not None:
        edit(z)
    m = z.size
    A = np.zeros((m, n))
    for j in range(n):
        rows = rng.choice(m, size=max(2, m // 3), replace=False)
        A[rows, j] = rng.standard_normal(rows.size)
        i0 = rows[np.argmax(np.abs(z[rows]))]  # one entry makes the column orthogonal to z
        A[i0, j] -= (z @ A[:, j]) / z[i0]
    b = rng.standard_normal(m)
    i0 = int(np.argmax(np.abs(z)))
    b[i0] -= (b @ z + rng.uniform(0.5, 3.0)) / z[i0]
    return sp.csc_matrix(A), b, z, list(cones)


@pytest.mark.parametrize("seed", range(12))
def test_random_certificates_pass_alike(seed):
    rng = np.random.default_rng(seed)
    A, b, z, cones = certificate(rng, rank_drop=seed % 2 == 1)
    ref, got = both(A, b, z, cones)
    assert ref.passed and got.passed and got.bz == -1.0
    # CSR, a dense array and a COO matrix are read alike
    for form in (A.tocsr(), A.toarray(), A.tocoo()):
        assert_agree(ref, C.check_infeasibility_certificate(form, b, z, cones))


def _z_in(i_block: int, cones=CONES) -> slice:
    off = 0
    for i, (kind, k) in enumerate(cones):
        d = k if kind == "l" else k * (k + 1) // 2
        if i == i_block:
            return slice(off, off + d)
        off += d
    raise IndexError(i_block)


def test_each_failure_has_the_same_reason():
    rng = np.random.default_rng(100)
    A, b, z, cones = certificate(rng)
    # A'z too large
    A2 = A.copy()
    A2.data[0] += 1e-3
    assert both(A2, b, z, cones)[1].reason == "A'z too large"
    # an orthant entry, a PSD block below the tolerance (A and b made for that z)
    def negative_entry(z):
        z[_z_in(5)][0] = -1e-7
    assert both(*certificate(rng, edit=negative_entry))[1].reason == "z outside the cone"

    def negative_block(z):
        z[_z_in(1)][0] = -2.0  # the (0, 0) entry of the 4×4 block
    ref, got = both(*certificate(rng, edit=negative_block))
    assert got.reason == "z outside the cone" and got.min_eig < 0
    # b'z >= 0, b'z = 0
    assert both(A, -b, z, cones)[1].reason == "b'z >= 0"
    assert both(A, b, np.zeros_like(z), cones)[1].reason == "b'z >= 0"
    # NaN, inf, the wrong length
    for bad in (np.nan, np.inf, -np.inf):
        z2 = z.copy()
        z2[2] = bad
        got = both(A, b, z2, cones)[1]
        assert got.reason == "z not finite or of the wrong length"
        assert "nan" not in got.describe()
    assert math.isnan(both(A, b, z[1:], cones)[1].bz)
    # another kind of cone, as a tuple or as a Clarabel object; cones that cover fewer or more rows
    other = list(cones)
    other[4] = ("q", 6)
    assert both(A, b, z, other)[1].reason == "unsupported cone 'q'"
    other[4] = ("it's", 6)
    assert both(A, b, z, other)[1].reason == "unsupported cone \"it's\""
    clarabel = pytest.importorskip("clarabel")
    other[4] = clarabel.SecondOrderConeT(6)
    assert both(A, b, z, other)[1].reason == "unsupported cone 'SecondOrderConeT'"
    assert both(A, b, z, cones[:-1])[1].reason == "cones do not cover z"
    assert both(A, b, z, cones + [("s", 2)])[1].reason == "cones do not cover z"
    assert both(A, b, z, cones[:-1] + [("s", 3)])[1].reason == "cones do not cover z"  # past the end of z


def test_an_overflowing_normalisation_fails_alike():
    A = sp.csc_matrix(np.array([[1.0], [-1.0]]))
    got = both(A, np.array([-1.0, 0.0]), np.array([1e-300, 1e300]), [("l", 2)])[1]
    assert got.reason == "b'z or z/|b'z| overflows" and got.describe() == "certificate failed: " + got.reason
    got = both(A, np.array([-1e10, -1e10]), np.array([1e300, 1e300]), [("l", 2)])[1]  # b'z = -inf
    assert got.reason == "b'z or z/|b'z| overflows" and got.bz == -np.inf


def test_edge_cases_agree():
    A = sp.csc_matrix(np.array([[1.0], [-1.5]]))
    b = np.array([-1.0, -1.0])
    z = np.array([0.6, 0.4])
    # an empty orthant and a 0×0 PSD block cover no row; 1×1 blocks are their entries
    got = both(A, b, z, [("l", 0), ("s", 1), ("s", 0), ("s", 1)])[1]
    assert got.passed and got.min_eig == pytest.approx(0.4)
    got = both(A, b, z, [("s", 1), ("l", 1), ("l", 0)])[1]
    assert got.passed
    # A without columns: A'z = 0
    assert both(sp.csc_matrix((2, 0)), b, z, [("l", 2)])[1].passed
    # an empty problem: b'z = 0
    assert both(sp.csc_matrix((0, 3)), np.zeros(0), np.zeros(0), [])[1].reason == "b'z >= 0"
    # a certificate on the cone's boundary (a rank-deficient block, a zero entry) passes
    got = both(sp.csc_matrix(np.zeros((3, 1))), np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), [("s", 2)])[1]
    assert got.passed and got.min_eig == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("engine", C.ENGINES)
def test_malformed_data_raises_alike(engine):
    A = sp.csc_matrix(np.array([[1.0], [-1.0]]))
    b, z = np.array([-1.0, 0.0]), np.array([1.0, 1.0])

    def chk(A=A, b=b, cones=(("l", 2),)):
        return C.check_infeasibility_certificate(A, b, z, list(cones), engine=engine)

    assert chk().passed
    with pytest.raises(ShapeError, match=r"^b must have shape \(2,\)"):
        chk(b=np.array([-1.0]))
    with pytest.raises(ParameterError, match=r"^b\[1\] must be finite"):
        chk(b=np.array([-1.0, np.nan]))
    bad = A.copy()
    bad.data[1] = np.inf
    with pytest.raises(ParameterError, match=r"^A\.data\[1\] must be finite"):
        chk(A=bad)
    with pytest.raises(ParameterError, match=r"^cones\[1\] must be of size >= 0"):
        chk(cones=(("l", 2), ("s", -1)))
    with pytest.raises(ParameterError, match="engine"):
        C.check_infeasibility_certificate(A, b, z, [("l", 2)], engine="torch")


def test_the_rust_binding_refuses_inconsistent_compressed_arrays():
    ok = ((2, 2), "csc", np.array([0, 1, 2]), np.array([0, 1]), np.array([1.0, 2.0]))
    assert _core.CertificateGram(ok).shape == (2, 2)
    for i, bad, name in ((2, np.array([0, 1]), "A.indptr"), (3, np.array([0, 2]), r"A.indices\[1\]"),
                         (2, np.array([0, -1, 2]), r"A.indptr\[1\]"), (4, np.array([1.0]), "A.data")):
        args = list(ok)
        args[i] = bad
        with pytest.raises((ShapeError, ParameterError), match=name):
            _core.CertificateGram(tuple(args))
    with pytest.raises(ParameterError, match="A.format"):
        _core.CertificateGram(((2, 2), "coo", *ok[2:]))
    # int64 index arrays are read as well as scipy's int32
    g = _core.CertificateGram(((2, 2), "csr", np.array([0, 1, 2], dtype=np.int64), np.array([1, 0], dtype=np.int64),
                               np.array([1.0, 2.0])))
    assert g.factored and g.rank == 2


@pytest.mark.parametrize("seed", range(6))
def test_the_projections_agree(seed):
    """A kept certificate on new data (A's values moved): projected alike, then checked alike."""
    rng = np.random.default_rng(200 + seed)
    A, b, z, cones = certificate(rng, edit=lambda z: z.__iadd__(0.0))
    A1 = A.copy()
    A1.data *= 1.0 + 1e-4 * rng.standard_normal(A1.data.size)
    zn = C.project_null_space(A1, z, engine="numpy")
    zr = C.project_null_space(A1, z)
    assert np.max(np.abs(zr - zn)) <= 1e-13 * np.max(np.abs(z))
    assert np.max(np.abs(A1.T @ zr)) <= 1e-13 * np.max(np.abs(z))
    ref = C.check_projected_certificate(A1, b, z, cones, engine="numpy")
    got = C.check_projected_certificate(A1, b, z, cones)
    assert_agree(ref, got)
    # a kept gram gives the same; the Rust one-call check is the check of the projection
    g = C.certificate_gram(A1)
    assert g.factored and g.rank == A1.shape[1] and g.shape == A1.shape
    assert C.check_projected_certificate(A1, b, z, cones, g) == got
    assert C.check_infeasibility_certificate(A1, b, C.project_null_space(A1, z, g), cones) == got
    assert_agree(ref, C.check_projected_certificate(A1, b, z, cones, C.certificate_gram(A1, engine="numpy"),
                                                    engine="numpy"))


def test_rank_deficient_a_projects_alike():
    """A zero and a repeated column: the Cholesky factorisation of AᵀA fails in both engines; numpy's
    lstsq and the Rust pivoted QR give the same projection."""
    rng = np.random.default_rng(7)
    A, b, z, cones = certificate(rng)
    Ad = A.toarray()
    Ad = np.column_stack([Ad[:, :3], np.zeros(Ad.shape[0]), Ad[:, 1]])
    A2 = sp.csc_matrix(Ad)
    g = C.certificate_gram(A2)
    assert not g.factored and g.rank == 3
    assert C.certificate_gram(A2, engine="numpy")[1] is None
    w = rng.standard_normal(z.size)
    assert np.max(np.abs(C.project_null_space(A2, w, g) - C.project_null_space(A2, w, engine="numpy"))) < 1e-13
    assert_agree(C.check_projected_certificate(A2, b, z, cones, engine="numpy"),
                 C.check_projected_certificate(A2, b, z, cones, g))


def test_gram_of_another_engine_or_shape_is_refused():
    rng = np.random.default_rng(8)
    A, b, z, cones = certificate(rng)
    with pytest.raises(ParameterError, match="gram"):
        C.check_projected_certificate(A, b, z, cones, C.certificate_gram(A, engine="numpy"))
    with pytest.raises(ParameterError, match="gram"):
        C.check_projected_certificate(A, b, z, cones, C.certificate_gram(A), engine="numpy")
    with pytest.raises(ShapeError, match="gram"):
        C.check_projected_certificate(A, b, z, cones, C.certificate_gram(A[:, :3]))
    with pytest.raises(ShapeError, match="z must have shape"):
        C.project_null_space(A, z[1:])
    with pytest.raises(ShapeError, match="z must have shape"):
        C.project_null_space(A, z[1:], engine="numpy")
    # a z of the wrong length fails the projected check unprojected; NaN fails it
    for engine in C.ENGINES:
        assert C.check_projected_certificate(A, b, z[1:], cones, engine=engine).reason.startswith("z not finite")
        z2 = z.copy()
        z2[0] = np.nan
        assert C.check_projected_certificate(A, b, z2, cones, engine=engine).reason.startswith("z not finite")


def _sdp_bench():
    spec = importlib.util.spec_from_file_location("_sdp_bench_for_certificate_tests", BENCHES / "sdp_bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def per_step_certificates():
    """(z, A, b, cones, kept) of every certificate the controller keeps (``kept``: the solver's, on its
    data) or re-tries (the previous step's, on the new data) along samples 0–21 of the paper run."""
    from fjms import lmi

    bench = _sdp_bench()
    out: list[tuple] = []
    orig_get, orig_keep = WarmState.certificate, WarmState.keep_certificate

    def data(sdp):
        cd = lmi.compiled(sdp).conic_data()
        return cd.A.copy(), np.array(cd.b), list(cd.cones)

    def get(self, sdp):
        z = orig_get(self, sdp)
        if z is not None:
            out.append((np.array(z), *data(sdp), False))
        return z

    def keep(self, sdp, z):
        out.append((np.array(z), *data(sdp), True))
        return orig_keep(self, sdp, z)

    mp = pytest.MonkeyPatch()
    mp.setattr(WarmState, "certificate", get)
    mp.setattr(WarmState, "keep_certificate", keep)
    try:
        xs = bench.load_states()["paper"][:22]
        ctrl = bench.controller(bench.scenarios()["paper"], "ipm")
        ctrl.reset(xs[0])
        for x in xs:
            ctrl.step(x)
    finally:
        mp.undo()
    return out


def test_real_per_step_certificates_agree(per_step_certificates):
    kept = [c for c in per_step_certificates if c[4]]
    tried = [c for c in per_step_certificates if not c[4]]
    assert len(kept) >= 4 and len(tried) >= 4
    passed = failed = 0
    for z, A, b, cones, is_kept in per_step_certificates:
        ref, got = both(A, b, z, cones)
        if is_kept:
            assert got.passed  # the solver's certificate was kept because it passed
        else:
            proj_ref = C.check_projected_certificate(A, b, z, cones, engine="numpy")
            proj = C.check_projected_certificate(A, b, z, cones, C.certificate_gram(A))
            assert_agree(proj_ref, proj)
            passed += proj.passed
            failed += not proj.passed
            zr, zn = C.project_null_space(A, z), C.project_null_space(A, z, engine="numpy")
            assert np.max(np.abs(zr - zn)) <= 1e-13 * np.max(np.abs(z))
    assert passed and failed  # both outcomes are met along the run
