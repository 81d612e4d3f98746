//! The LMIs of (42)+(50) (RCHC) and (53)–(56) (RCMHHC) evaluated at numbers: a transcription of
//! the numpy side of `fjms.lmi.formulation.lmi_blocks`, the single source of the formulation.
//! tests/test_verify_rust.py compares every block with `lmi_blocks` entry by entry (via
//! `fjms._core.LmiVerifier.blocks`) for both kinds and forms, with and without (56).
//!
//! Block sizes come from the data: n states (Ad), nu inputs (Bud), nw disturbances (Bwd), nq
//! uncertainty channels (E1d), nz outputs z₂ (C2d), ni constrained outputs z∞ (Cinfd).

use nalgebra::{DMatrix, DVector};

use super::{Form, Kind, Mats, Problem};

/// The numeric values an LMI is evaluated at (decision values and step data), in one set of
/// coordinates.
#[derive(Debug, Clone)]
pub(crate) struct Values {
    pub n: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub lam2: f64,
    pub tc: DVector<f64>,
    pub vc: Option<DMatrix<f64>>,
    pub inv_rho54: f64,
    pub rho: f64,
    pub x: Option<DVector<f64>>,
    pub ck: Option<f64>,
}

/// Writes `b` into `m` at (r0, c0) and its transpose at (c0, r0).
fn put_sym(m: &mut DMatrix<f64>, r0: usize, c0: usize, b: &DMatrix<f64>) {
    m.view_mut((r0, c0), b.shape()).copy_from(b);
    m.view_mut((c0, r0), (b.ncols(), b.nrows())).copy_from(&b.transpose());
}

fn diag_scale_cols(a: &DMatrix<f64>, t: &DVector<f64>) -> DMatrix<f64> {
    let mut out = a.clone();
    for (j, mut c) in out.column_iter_mut().enumerate() {
        c *= t[j];
    }
    out
}

/// `0.5 (X + Xᵀ)`, as `lmi_blocks`' `sym`.
fn sym(x: DMatrix<f64>) -> DMatrix<f64> {
    (&x + x.transpose()) * 0.5
}

/// The LMIs that must be ⪰ 0, named as `verify` reports them ("53", "54_1"…, "55", "56"), in the
/// order of `lmi_blocks`. The scalar (56) of the reduced form is a 1×1 matrix `c_k − ρ`.
pub(crate) fn lmi_blocks(m: &Mats, v: &Values, p: &Problem) -> Vec<(String, DMatrix<f64>)> {
    let n = m.ad.nrows();
    let (nz, nq, nw) = (m.c2d.nrows(), m.e1d.ncols(), m.bwd.ncols());
    let ni = m.cinfd.nrows();
    let an = &m.ad * &v.n + &m.bud * &v.r;
    let cn = &m.c2d * &v.n + &m.d2d * &v.r;
    let g = &m.f1d * &v.n + &m.f2d * &v.r;
    let e1t = diag_scale_cols(&m.e1d, &v.tc); // E1d Tc
    let e2t = diag_scale_cols(&m.e2d, &v.tc); // E2d Tc
    // (53): rows/columns [N | I_nz | Tc | N | λ² I_nw | Tc]
    let (o1, o2, o3, o4, o5) = (n, n + nz, n + nz + nq, 2 * n + nz + nq, 2 * n + nz + nq + nw);
    let size = o5 + nq;
    let mut m53 = DMatrix::zeros(size, size);
    m53.view_mut((0, 0), (n, n)).copy_from(&v.n);
    for i in 0..nz {
        m53[(o1 + i, o1 + i)] = 1.0;
    }
    for i in 0..nq {
        m53[(o2 + i, o2 + i)] = v.tc[i];
        m53[(o5 + i, o5 + i)] = v.tc[i];
    }
    m53.view_mut((o3, o3), (n, n)).copy_from(&v.n);
    for i in 0..nw {
        m53[(o4 + i, o4 + i)] = v.lam2;
    }
    put_sym(&mut m53, 0, o3, &an);
    put_sym(&mut m53, 0, o4, &(-&m.bwd));
    put_sym(&mut m53, 0, o5, &e1t);
    put_sym(&mut m53, o1, o3, &cn);
    put_sym(&mut m53, o1, o4, &(-&m.d2wd));
    put_sym(&mut m53, o1, o5, &e2t);
    put_sym(&mut m53, o2, o3, &g);
    let mut out = vec![("53".to_string(), sym(m53))];
    // (54): one per constrained output, rows e_iᵀ(C∞N + D∞R)
    let zn = &m.cinfd * &v.n + &m.dinfd * &v.r;
    for i in 0..ni {
        let ci = -zn.row(i).clone_owned();
        let b = match p.form {
            Form::Reduced => {
                let mut b = DMatrix::zeros(1 + n, 1 + n);
                b[(0, 0)] = v.inv_rho54;
                put_sym(&mut b, 0, 1, &DMatrix::from_row_slice(1, n, ci.as_slice()));
                b.view_mut((1, 1), (n, n)).copy_from(&v.n);
                b
            }
            Form::Paper => {
                let vc = v.vc.as_ref().map(|vc| vc.row(i).transpose()).unwrap_or_else(|| DVector::zeros(nq));
                let (a1, a2, a3) = (1, 1 + nq, 1 + nq + n);
                let mut b = DMatrix::zeros(a3 + nq, a3 + nq);
                b[(0, 0)] = v.inv_rho54;
                for j in 0..nq {
                    b[(a1 + j, a1 + j)] = vc[j];
                    b[(a3 + j, a3 + j)] = vc[j];
                }
                put_sym(&mut b, 0, a2, &DMatrix::from_row_slice(1, n, ci.as_slice()));
                put_sym(&mut b, a1, a2, &(-&g));
                b.view_mut((a2, a2), (n, n)).copy_from(&v.n);
                b
            }
        };
        let name = if ni == 1 { "54".to_string() } else { format!("54_{}", i + 1) };
        out.push((name, sym(b)));
    }
    if p.kind == Kind::Rcmhhc {
        let x = v.x.clone().unwrap_or_else(|| DVector::zeros(n));
        let bordered = |corner: f64| {
            let mut b = DMatrix::zeros(1 + n, 1 + n);
            b[(0, 0)] = corner;
            put_sym(&mut b, 1, 0, &DMatrix::from_column_slice(n, 1, x.as_slice()));
            b.view_mut((1, 1), (n, n)).copy_from(&v.n);
            sym(b)
        };
        out.push(("55".to_string(), bordered(v.rho)));
        if p.with_56 {
            let ck = v.ck.unwrap_or(f64::NAN);
            match p.form {
                Form::Reduced => out.push(("56".to_string(), DMatrix::from_element(1, 1, ck - v.rho))),
                Form::Paper => out.push(("56".to_string(), bordered(ck))),
            }
        }
    }
    out
}
