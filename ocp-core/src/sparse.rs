//! Compressed sparse column matrices with a fixed pattern whose values are
//! refilled in place from triplet lists.

/// The largest absolute entry of `v` (0 for an empty one; NaN is ignored,
/// as `f64::max` does).
pub fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// A CSC matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Csc {
    /// Rows.
    pub nrows: usize,
    /// Columns.
    pub ncols: usize,
    /// Where each column starts in `rowval` and `nzval` (`ncols + 1` entries).
    pub colptr: Vec<usize>,
    /// Row of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl Csc {
    /// The matrix of the columns `cols`, in that order.
    pub fn select_columns(&self, cols: &[usize]) -> Csc {
        let mut colptr = Vec::with_capacity(cols.len() + 1);
        colptr.push(0);
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        for &c in cols {
            let r = self.colptr[c]..self.colptr[c + 1];
            rowval.extend_from_slice(&self.rowval[r.clone()]);
            nzval.extend_from_slice(&self.nzval[r]);
            colptr.push(rowval.len());
        }
        Csc {
            nrows: self.nrows,
            ncols: cols.len(),
            colptr,
            rowval,
            nzval,
        }
    }

    /// `y += A x`.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncols {
            let xc = x[c];
            if xc == 0.0 {
                continue;
            }
            for k in self.colptr[c]..self.colptr[c + 1] {
                y[self.rowval[k]] += self.nzval[k] * xc;
            }
        }
    }
    /// `y += A' x`.
    pub fn tr_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncols {
            let mut s = 0.0;
            for k in self.colptr[c]..self.colptr[c + 1] {
                s += self.nzval[k] * x[self.rowval[k]];
            }
            y[c] += s;
        }
    }
    /// `y += A x` for a matrix holding the upper triangle of a symmetric one.
    pub fn sym_upper_mul_add(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                let (r, v) = (self.rowval[k], self.nzval[k]);
                y[r] += v * x[c];
                if r != c {
                    y[c] += v * x[r];
                }
            }
        }
    }
    /// `x' A x` for a matrix holding the upper triangle of a symmetric one.
    pub fn sym_upper_quad(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                let r = self.rowval[k];
                let v = self.nzval[k] * x[r] * x[c];
                s += if r == c { v } else { 2.0 * v };
            }
        }
        s
    }
    /// `A'`, with sorted row indices when `A`'s are.
    pub fn transpose(&self) -> Csc {
        let mut count = vec![0usize; self.nrows + 1];
        for &r in &self.rowval {
            count[r + 1] += 1;
        }
        for r in 0..self.nrows {
            count[r + 1] += count[r];
        }
        let colptr = count.clone();
        let mut next = count;
        let mut rowval = vec![0; self.nnz()];
        let mut nzval = vec![0.0; self.nnz()];
        for c in 0..self.ncols {
            for k in self.colptr[c]..self.colptr[c + 1] {
                let r = self.rowval[k];
                rowval[next[r]] = c;
                nzval[next[r]] = self.nzval[k];
                next[r] += 1;
            }
        }
        Csc {
            nrows: self.ncols,
            ncols: self.nrows,
            colptr,
            rowval,
            nzval,
        }
    }
    /// Stored entries.
    pub fn nnz(&self) -> usize {
        self.rowval.len()
    }
}

/// A pattern built once from a list of (possibly repeated) `(row, col)`
/// entries; [`Assembler::fill`] sums values given in the same order.
#[derive(Clone, Debug)]
pub struct Assembler {
    /// The assembled matrix (its values the last `fill`'s).
    pub matrix: Csc,
    slot: Vec<usize>,
}

impl Assembler {
    /// The pattern of `entries` (repeats allowed) in an `nrows x ncols` matrix.
    pub fn new(nrows: usize, ncols: usize, entries: &[(usize, usize)]) -> Assembler {
        // the entries sorted by column then row (their order, not a hash
        // map: a Jacobian has tens of thousands of entries and every solve
        // and mesh builds its patterns again), each repeat given the slot
        // of the first of its run
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_unstable_by_key(|&k| (entries[k].1, entries[k].0));
        let mut slot = vec![0; entries.len()];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut colptr = vec![0; ncols + 1];
        let mut last = None;
        for &k in &order {
            let (r, c) = entries[k];
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[k] = rowval.len() - 1;
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        let nnz = rowval.len();
        Assembler {
            matrix: Csc {
                nrows,
                ncols,
                colptr,
                rowval,
                nzval: vec![0.0; nnz],
            },
            slot,
        }
    }

    /// Sets the values: `values[k]` belongs to `entries[k]` of the constructor.
    pub fn fill(&mut self, values: &[f64]) {
        self.matrix.nzval.iter_mut().for_each(|v| *v = 0.0);
        for (&s, &v) in self.slot.iter().zip(values) {
            self.matrix.nzval[s] += v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assemble_and_multiply() {
        let mut a = Assembler::new(2, 3, &[(0, 0), (1, 2), (0, 0), (1, 0)]);
        a.fill(&[1.0, 2.0, 3.0, 4.0]);
        let m = &a.matrix;
        assert_eq!(m.colptr, vec![0, 2, 2, 3]);
        let mut y = vec![0.0; 2];
        m.mul_add(&[1.0, 5.0, 1.0], &mut y);
        assert_eq!(y, vec![4.0, 6.0]);
        let mut z = vec![0.0; 3];
        m.tr_mul_add(&[1.0, 1.0], &mut z);
        assert_eq!(z, vec![8.0, 0.0, 2.0]);
    }
}
