//! Problem data of `min qᵀx  s.t.  A x + s = b,  s ∈ K`: the sparsity pattern of `A` (CSC) and
//! the cone list, validated once; values arrive per solve.

use crate::error::{FjmsError, Result};

/// One entry of the cone list: the orthant `("l", n)` or a PSD block `("s", n)` (`n` = order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConeSpec {
    /// `n` non-negative rows.
    Nonneg(usize),
    /// A PSD block of order `n` (`n (n + 1) / 2` rows).
    Psd(usize),
}

impl ConeSpec {
    /// Number of rows of `A` it covers.
    pub fn rows(&self) -> usize {
        match *self {
            ConeSpec::Nonneg(n) => n,
            ConeSpec::Psd(n) => n * (n + 1) / 2,
        }
    }
}

/// Column-compressed sparsity pattern of `A` (`m × n`), indices sorted within each column.
#[derive(Debug, Clone, PartialEq)]
pub struct CscPattern {
    /// Rows `m`.
    pub nrows: usize,
    /// Columns `n` (variables).
    pub ncols: usize,
    /// Column pointers (length `n + 1`).
    pub indptr: Vec<usize>,
    /// Row indices (length `nnz`).
    pub indices: Vec<usize>,
}

impl CscPattern {
    /// The pattern of a 0 × 0 matrix (a placeholder while a solve borrows the real one).
    pub fn empty() -> Self {
        CscPattern { nrows: 0, ncols: 0, indptr: vec![0], indices: Vec::new() }
    }

    /// Validated pattern: monotone `indptr` from 0 to `nnz`, rows in range, strictly increasing
    /// within each column.
    pub fn new(nrows: usize, ncols: usize, indptr: Vec<usize>, indices: Vec<usize>) -> Result<Self> {
        if indptr.len() != ncols + 1 {
            return Err(FjmsError::shape("A.indptr", format!("({},)", ncols + 1), format!("({},)", indptr.len())));
        }
        if indptr[0] != 0 || indptr[ncols] != indices.len() {
            return Err(FjmsError::Parameter {
                name: "A.indptr".into(),
                bound: format!("to start at 0 and end at nnz = {}", indices.len()),
                value: format!("[{}, …, {}]", indptr[0], indptr[ncols]),
            });
        }
        for j in 0..ncols {
            if indptr[j + 1] < indptr[j] {
                return Err(FjmsError::param(format!("A.indptr[{}]", j + 1), "non-decreasing", indptr[j + 1] as f64));
            }
            let col = &indices[indptr[j]..indptr[j + 1]];
            for (q, &r) in col.iter().enumerate() {
                if r >= nrows {
                    return Err(FjmsError::param(
                        format!("A.indices[{}]", indptr[j] + q),
                        format!("< m = {nrows}"),
                        r as f64,
                    ));
                }
                if q > 0 && col[q - 1] >= r {
                    return Err(FjmsError::param(
                        format!("A.indices[{}]", indptr[j] + q),
                        "strictly increasing within a column (no duplicates)",
                        r as f64,
                    ));
                }
            }
        }
        Ok(CscPattern { nrows, ncols, indptr, indices })
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }
}

/// Checks that the cones cover exactly the rows of `A` and are non-empty.
pub fn check_cones(cones: &[ConeSpec], nrows: usize) -> Result<()> {
    if cones.is_empty() {
        return Err(FjmsError::Parameter { name: "cones".into(), bound: "non-empty".into(), value: "[]".into() });
    }
    for (i, c) in cones.iter().enumerate() {
        let n = match *c {
            ConeSpec::Nonneg(n) | ConeSpec::Psd(n) => n,
        };
        if n < 1 {
            return Err(FjmsError::param(format!("cones[{i}]"), "of size >= 1", n as f64));
        }
    }
    let total: usize = cones.iter().map(ConeSpec::rows).sum();
    if total != nrows {
        return Err(FjmsError::Parameter {
            name: "cones".into(),
            bound: format!("to cover the m = {nrows} rows of A"),
            value: format!("{total} rows"),
        });
    }
    Ok(())
}
