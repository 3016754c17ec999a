//! Global assembly: the sparsity pattern once, then parallel element kernels and a
//! scatter into the free–free block (global; no physics here).

use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};

use crate::space::ElementSpace;

pub const CONSTRAINED: usize = usize::MAX;

/// The unknown numbering and the CSC pattern of the free–free block.
pub struct Pattern {
    /// Unknowns: displacement dofs (0..n_u) then pressures (n_u..n_u+n_p).
    pub n_total: usize,
    pub n_u: usize,
    /// Unknown → free index (or [`CONSTRAINED`]).
    pub free: Vec<usize>,
    pub n_free: usize,
    pub symbolic: SymbolicSparseColMat<usize>,
    /// Per element, for each local (row, col) pair in row-major order, the position
    /// in the CSC value array, or `u32::MAX` if either is constrained.
    pub positions: Vec<Vec<u32>>,
    /// Position of each free unknown's diagonal entry.
    pub diagonal: Vec<usize>,
}

/// Global unknown of each local dof of an element (x, y, z blocks, then pressure).
pub fn local_unknowns(el: &ElementSpace, n_u: usize) -> Vec<usize> {
    let mut v = Vec::with_capacity(el.size());
    for c in 0..3 {
        v.extend_from_slice(&el.u_dofs[c]);
    }
    v.extend(el.p_dofs.iter().map(|p| n_u + p));
    v
}

impl Pattern {
    pub fn new(
        elements: &[ElementSpace],
        n_u: usize,
        n_p: usize,
        constrained: &[usize],
    ) -> Pattern {
        let n_total = n_u + n_p;
        let mut free = vec![0usize; n_total];
        for &c in constrained {
            free[c] = CONSTRAINED;
        }
        let mut n_free = 0;
        for f in free.iter_mut() {
            if *f != CONSTRAINED {
                *f = n_free;
                n_free += 1;
            }
        }
        // column lists
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n_free];
        let locals: Vec<Vec<usize>> = elements.iter().map(|e| local_unknowns(e, n_u)).collect();
        for loc in &locals {
            let fr: Vec<usize> = loc
                .iter()
                .map(|&u| free[u])
                .filter(|&f| f != CONSTRAINED)
                .collect();
            for &c in &fr {
                cols[c].extend_from_slice(&fr);
            }
        }
        let mut col_ptr = Vec::with_capacity(n_free + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0usize);
        for c in cols.iter_mut() {
            c.sort_unstable();
            c.dedup();
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        drop(cols);
        let positions = locals
            .iter()
            .map(|loc| {
                let size = loc.len();
                let mut pos = vec![u32::MAX; size * size];
                for (a, &ua) in loc.iter().enumerate() {
                    let ra = free[ua];
                    if ra == CONSTRAINED {
                        continue;
                    }
                    for (b, &ub) in loc.iter().enumerate() {
                        let cb = free[ub];
                        if cb == CONSTRAINED {
                            continue;
                        }
                        let start = col_ptr[cb];
                        let end = col_ptr[cb + 1];
                        let k = row_idx[start..end]
                            .binary_search(&ra)
                            .expect("entry in pattern");
                        pos[a * size + b] = (start + k) as u32;
                    }
                }
                pos
            })
            .collect();
        let diagonal = (0..n_free)
            .map(|c| {
                col_ptr[c]
                    + row_idx[col_ptr[c]..col_ptr[c + 1]]
                        .binary_search(&c)
                        .unwrap_or(0)
            })
            .collect();
        let symbolic = SymbolicSparseColMat::new_checked(n_free, n_free, col_ptr, None, row_idx);
        Pattern {
            n_total,
            n_u,
            free,
            n_free,
            symbolic,
            positions,
            diagonal,
        }
    }

    pub fn symbolic_ref(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.symbolic.as_ref()
    }

    pub fn nnz(&self) -> usize {
        self.symbolic.row_idx().len()
    }
}
