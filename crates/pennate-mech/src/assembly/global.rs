//! Global assembly: the unknown numbering and sparsity pattern (built once),
//! and the parallel loop that computes element systems ([`super::local`]) and
//! scatters them into the free–free block (global; no physics here).

use std::sync::Arc;

use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use pennate_mesh::{Field, Mesh, ValueLabel};
use rayon::prelude::*;

use super::local::{Constitutive, LocalSystem, element_system};
use crate::error::{GaussPointError, MechError};
use crate::linear::FactorIndex;
use crate::loads::ElementLoads;
use crate::space::{ElementSpace, Spaces};

/// The free index of a constrained unknown.
pub const CONSTRAINED: usize = usize::MAX;

/// The unknown numbering and the CSC pattern of the free–free block.
pub struct Pattern {
    /// Unknowns: displacement dofs (0..n_u) then pressures (n_u..n_u+n_p).
    pub n_total: usize,
    /// Displacement unknowns.
    pub n_u: usize,
    /// Unknown → free index (or [`CONSTRAINED`]).
    pub free: Vec<usize>,
    /// Free unknowns (the size of the linear systems).
    pub n_free: usize,
    /// CSC pattern of the free–free block, in the direct path's index type
    /// ([`FactorIndex`], u32) and shared with the linear solver
    /// ([`crate::linear::LinearSolver::with_shared_pattern`]): one copy of
    /// 4 bytes a nonzero instead of a usize pattern here and a u32 copy in
    /// the solver (≈ 456 MiB less at 295 k unknowns; docs/notes/mech.md,
    /// issue 17 ninth session).
    pub symbolic: Arc<SymbolicSparseColMat<FactorIndex>>,
    /// Per element, where each local (row, col) pair's entry lies in the CSC
    /// value array ([`ElementPositions`]).
    pub positions: ElementPositions,
    /// Position of each free unknown's diagonal entry.
    pub diagonal: Vec<usize>,
}

/// Per element, for each local (row, col) pair in row-major order, where its
/// entry lies in the CSC values of the free–free block.
pub enum ElementPositions {
    /// The entry's offset within its column's rows (its position is the
    /// column's start plus the offset), `u16::MAX` if the row or the column is
    /// constrained. 2 bytes an entry instead of 4: the table is 89² entries per
    /// Q2/Q1 element, 127 MB as u32 at 111 k unknowns (docs/notes/mech.md,
    /// issue 17 sixth session). Used whenever every column has fewer than
    /// `u16::MAX` entries (a Q2/Q1 column has ≈ 400).
    Offsets(Vec<Vec<u16>>),
    /// The position itself, `u32::MAX` if constrained: for patterns with a
    /// longer column (contact couplings of many elements).
    Positions(Vec<Vec<u32>>),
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
    /// Numbers the unknowns of `elements` (`n_u` displacement and `n_p`
    /// pressure unknowns, `constrained` removed) and builds the pattern;
    /// refuses a free–free block of more nonzeros than [`FactorIndex`] counts.
    pub fn new(
        elements: &[ElementSpace],
        n_u: usize,
        n_p: usize,
        constrained: &[usize],
    ) -> Result<Pattern, MechError> {
        Pattern::with_couplings(elements, n_u, n_p, constrained, &[])
    }

    /// As [`Pattern::new`], with the blocks between the unknowns of each
    /// element pair `(a, b)` of `couplings` too (contact between bodies).
    pub fn with_couplings(
        elements: &[ElementSpace],
        n_u: usize,
        n_p: usize,
        constrained: &[usize],
        couplings: &[(usize, usize)],
    ) -> Result<Pattern, MechError> {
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
        let locals: Vec<Vec<usize>> = elements
            .par_iter()
            .map(|e| local_unknowns(e, n_u))
            .collect();
        let (col_ptr, row_idx) = columns(&locals, &free, n_free, elements.len(), couplings)?;
        let positions = element_positions(&locals, &free, &col_ptr, &row_idx);
        let diagonal = (0..n_free)
            .into_par_iter()
            .map(|c| {
                let (start, end) = (col_ptr[c] as usize, col_ptr[c + 1] as usize);
                start
                    + row_idx[start..end]
                        .binary_search(&(c as FactorIndex))
                        .unwrap_or(0)
            })
            .collect();
        let symbolic = SymbolicSparseColMat::new_checked(n_free, n_free, col_ptr, None, row_idx);
        Ok(Pattern {
            n_total,
            n_u,
            free,
            n_free,
            symbolic: Arc::new(symbolic),
            positions,
            diagonal,
        })
    }

    /// Calls `add(i, position)` for each local pair i (row-major) of element
    /// `e` (local unknowns `loc`) whose row and column are free, in order.
    fn for_each_position(&self, e: usize, loc: &[usize], mut add: impl FnMut(usize, usize)) {
        match &self.positions {
            ElementPositions::Offsets(offsets) => {
                let cp = self.symbolic.col_ptr();
                let starts: Vec<usize> = loc
                    .iter()
                    .map(|&u| match self.free[u] {
                        CONSTRAINED => 0,
                        f => cp[f] as usize,
                    })
                    .collect();
                let size = loc.len();
                for (a, row) in offsets[e].chunks_exact(size).enumerate() {
                    for (b, &o) in row.iter().enumerate() {
                        if o != u16::MAX {
                            add(a * size + b, starts[b] + o as usize);
                        }
                    }
                }
            }
            ElementPositions::Positions(positions) => {
                for (i, &pk) in positions[e].iter().enumerate() {
                    if pk != u32::MAX {
                        add(i, pk as usize);
                    }
                }
            }
        }
    }

    /// Each free unknown's reference position (mm), from `parameters`, the
    /// position of each geometry parameter's node ([`parameter_positions`]):
    /// a displacement unknown's node, a pressure the mean of the centroids
    /// of the elements holding it (near its vertex). For nested dissection's
    /// coordinate cuts, where only rough positions matter.
    pub fn unknown_positions(
        &self,
        elements: &[ElementSpace],
        parameters: &[[f64; 3]],
    ) -> Vec<[f64; 3]> {
        let mut x = vec![[0.0; 3]; self.n_free];
        let mut count = vec![0u32; self.n_free];
        for el in elements {
            let nloc = el.nloc().max(1);
            let node = |k: usize| parameters[el.u_dofs[0][k]];
            let mut centroid = [0.0; 3];
            for k in 0..el.nloc() {
                let p = node(k);
                for c in 0..3 {
                    centroid[c] += p[c] / nloc as f64;
                    let f = self.free[el.u_dofs[c][k]];
                    if f != CONSTRAINED {
                        x[f] = p;
                        count[f] = 1;
                    }
                }
            }
            for &q in &el.p_dofs {
                let f = self.free[self.n_u + q];
                if f != CONSTRAINED {
                    for c in 0..3 {
                        x[f][c] += centroid[c];
                    }
                    count[f] += 1;
                }
            }
        }
        for (xi, &n) in x.iter_mut().zip(&count) {
            if n > 1 {
                xi.iter_mut().for_each(|v| *v /= n as f64);
            }
        }
        x
    }

    /// The pattern as a faer reference.
    pub fn symbolic_ref(&self) -> SymbolicSparseColMatRef<'_, FactorIndex> {
        SymbolicSparseColMat::as_ref(&self.symbolic)
    }

    /// The range of column `col`'s entries in the CSC values.
    pub fn column_range(&self, col: usize) -> std::ops::Range<usize> {
        let cp = self.symbolic.col_ptr();
        cp[col] as usize..cp[col + 1] as usize
    }

    /// The row (free unknown) of the CSC entry at `position`.
    pub fn row_of(&self, position: usize) -> usize {
        self.symbolic.row_idx()[position] as usize
    }

    /// Stored entries of the free–free block.
    pub fn nnz(&self) -> usize {
        self.symbolic.row_idx().len()
    }
}

/// The CSC column pointers and sorted row indices of the free–free block of
/// elements with local unknowns `locals` (free numbering `free`), each element
/// pair of `couplings` coupled both ways.
///
/// Built column by column in parallel (rayon): each column's rows are the free
/// unknowns of the elements holding it and of their coupled partners, gathered
/// once each with a marker array and then sorted. A set has one sorted list,
/// so the pattern is the serial build's bit for bit
/// (`tests::the_parallel_pattern_is_the_serial_one`). The serial build pushed
/// every element's whole list into each of its columns and sorted the
/// duplicates away: 140 s of wall at 295 k unknowns (docs/notes/mech.md,
/// issue 17 sixth session). Indices are [`FactorIndex`]: a block of more
/// nonzeros than it counts, or more unknowns than its signed counterpart
/// (faer's `SymbolicSparseColMat::new_checked` asserts nrows, ncols ≤
/// `I::Signed::MAX`, i32::MAX for u32), is refused.
fn columns(
    locals: &[Vec<usize>],
    free: &[usize],
    n_free: usize,
    n_elements: usize,
    couplings: &[(usize, usize)],
) -> Result<(Vec<FactorIndex>, Vec<FactorIndex>), MechError> {
    let max_unknowns = i32::MAX as usize;
    if n_free > max_unknowns {
        return Err(too_many(&format!("{n_free} free unknowns"), max_unknowns));
    }
    let free_lists: Vec<Vec<usize>> = locals
        .par_iter()
        .map(|loc| {
            loc.iter()
                .map(|&u| free[u])
                .filter(|&f| f != CONSTRAINED)
                .collect()
        })
        .collect();
    let elements_of = incidence(&free_lists, n_free);
    let mut partner_lists: Vec<Vec<usize>> = vec![Vec::new(); n_elements];
    for &(a, b) in couplings {
        partner_lists[a].push(b);
        partner_lists[b].push(a);
    }
    const CHUNK: usize = 512;
    let chunks: Vec<(Vec<FactorIndex>, Vec<usize>)> = (0..n_free.div_ceil(CHUNK))
        .into_par_iter()
        .map_init(
            || vec![usize::MAX; n_free],
            |mark, k| {
                let (mut rows, mut lengths) = (Vec::new(), Vec::new());
                for c in k * CHUNK..((k + 1) * CHUNK).min(n_free) {
                    let start = rows.len();
                    let (b, e) = (elements_of.0[c], elements_of.0[c + 1]);
                    for &el in &elements_of.1[b..e] {
                        let partners = partner_lists[el].iter().map(|&p| &free_lists[p]);
                        for list in std::iter::once(&free_lists[el]).chain(partners) {
                            for &r in list {
                                if mark[r] != c {
                                    mark[r] = c;
                                    // r < n_free ≤ i32::MAX (checked above)
                                    rows.push(r as FactorIndex);
                                }
                            }
                        }
                    }
                    rows[start..].sort_unstable();
                    lengths.push(rows.len() - start);
                }
                (rows, lengths)
            },
        )
        .collect();
    let nnz: usize = chunks.iter().map(|(r, _)| r.len()).sum();
    if nnz > FactorIndex::MAX as usize {
        return Err(too_many(
            &format!("{nnz} nonzeros"),
            FactorIndex::MAX as usize,
        ));
    }
    let mut col_ptr = Vec::with_capacity(n_free + 1);
    let mut row_idx = Vec::with_capacity(nnz);
    col_ptr.push(0 as FactorIndex);
    for (rows, lengths) in chunks {
        row_idx.extend_from_slice(&rows);
        for l in lengths {
            // every partial sum ≤ nnz ≤ FactorIndex::MAX (checked above)
            col_ptr.push(col_ptr.last().unwrap() + l as FactorIndex);
        }
    }
    Ok((col_ptr, row_idx))
}

/// The refusal of a free–free block larger than [`FactorIndex`] indexes
/// (`what`: its count; `limit`: the most the solver indexes). Shared with
/// the linear solver's own refusal of a usize pattern too large.
pub(crate) fn too_many(what: &str, limit: usize) -> MechError {
    MechError::Linear(format!(
        "the tangent has {what}, more than the {limit} the solver indexes; use fewer or \
         lower-order elements"
    ))
}

/// For each free unknown, the elements whose `free_lists` hold it (CSR:
/// pointers, element indices in increasing order).
fn incidence(free_lists: &[Vec<usize>], n_free: usize) -> (Vec<usize>, Vec<usize>) {
    let mut ptr = vec![0usize; n_free + 1];
    for list in free_lists {
        for &f in list {
            ptr[f + 1] += 1;
        }
    }
    for i in 0..n_free {
        ptr[i + 1] += ptr[i];
    }
    let mut next = ptr.clone();
    let mut elements = vec![0usize; ptr[n_free]];
    for (e, list) in free_lists.iter().enumerate() {
        for &f in list {
            elements[next[f]] = e;
            next[f] += 1;
        }
    }
    (ptr, elements)
}

/// The table of [`ElementPositions`] for elements of local unknowns `locals`.
fn element_positions(
    locals: &[Vec<usize>],
    free: &[usize],
    col_ptr: &[FactorIndex],
    row_idx: &[FactorIndex],
) -> ElementPositions {
    // local pair (a, b)'s entry: (its column's start, its offset within it)
    let entry = |ua: usize, ub: usize| -> Option<(usize, usize)> {
        let (ra, cb) = (free[ua], free[ub]);
        if ra == CONSTRAINED || cb == CONSTRAINED {
            return None;
        }
        let (start, end) = (col_ptr[cb] as usize, col_ptr[cb + 1] as usize);
        let k = row_idx[start..end]
            .binary_search(&(ra as FactorIndex))
            .expect("entry in pattern");
        Some((start, k))
    };
    let longest = col_ptr
        .windows(2)
        .map(|w| (w[1] - w[0]) as usize)
        .max()
        .unwrap_or(0);
    if longest < u16::MAX as usize {
        ElementPositions::Offsets(table(locals, u16::MAX, |ua, ub| {
            entry(ua, ub).map(|(_, k)| k as u16)
        }))
    } else {
        ElementPositions::Positions(table(locals, u32::MAX, |ua, ub| {
            entry(ua, ub).map(|(start, k)| (start + k) as u32)
        }))
    }
}

/// Per element, `value(row unknown, column unknown)` for each local pair in
/// row-major order, `sentinel` where it has none.
fn table<T: Copy + Send + Sync>(
    locals: &[Vec<usize>],
    sentinel: T,
    value: impl Fn(usize, usize) -> Option<T> + Sync,
) -> Vec<Vec<T>> {
    locals
        .par_iter()
        .map(|loc| {
            let size = loc.len();
            let mut t = vec![sentinel; size * size];
            for (a, &ua) in loc.iter().enumerate() {
                for (b, &ub) in loc.iter().enumerate() {
                    if let Some(v) = value(ua, ub) {
                        t[a * size + b] = v;
                    }
                }
            }
            t
        })
        .collect()
}

/// An assembled state.
pub(crate) struct Assembled {
    /// Full residual (all unknowns), external loads included.
    pub residual: Vec<f64>,
    /// CSC values of the free block (if a tangent was requested).
    pub values: Vec<f64>,
    /// K_fc · Δx_c for the requested constrained increment.
    pub predictor: Vec<f64>,
}

/// What the global assembly needs of a problem at one load fraction: the
/// discretisation, the constitutive data at that load and the external loads.
pub(crate) struct Forms<'a> {
    pub mesh: &'a Mesh,
    pub spaces: &'a Spaces,
    pub pattern: &'a Pattern,
    pub loads: &'a ElementLoads,
    /// Contact pairs: their forces are external loads of the slave faces' elements.
    pub contact: &'a crate::contact::ContactSet,
    pub constitutive: Constitutive<'a>,
    /// Per-element laws replacing `constitutive.law`; `None`: one law.
    pub element_laws: Option<&'a crate::solver::ElementLaws>,
    /// The load fraction external loads are scaled by.
    pub load: f64,
}

/// Elements computed in parallel per batch before their scatter.
const CHUNK: usize = 64;

impl Forms<'_> {
    /// Residual at (x, p) and, with `tangent`, the free-block tangent values in
    /// `buffer` (a recycled allocation); `external` adds the loads; `increment`
    /// (constrained unknowns' pending change) asks for the predictor K_fc·Δx_c.
    pub fn assemble(
        &self,
        x: &[f64],
        p: &[f64],
        tangent: bool,
        external: bool,
        increment: Option<&[f64]>,
        buffer: Vec<f64>,
    ) -> Result<Assembled, GaussPointError> {
        let pattern = self.pattern;
        let mut out = Assembled {
            residual: vec![0.0; pattern.n_total],
            values: if tangent {
                let mut v = buffer;
                v.clear();
                v.resize(pattern.nnz(), 0.0);
                v
            } else {
                Vec::new()
            },
            predictor: vec![
                0.0;
                if increment.is_some() {
                    pattern.n_free
                } else {
                    0
                }
            ],
        };
        let ne = self.spaces.elements.len();
        let mut start = 0;
        while start < ne {
            let end = (start + CHUNK).min(ne);
            let locals: Vec<Result<LocalSystem, GaussPointError>> = (start..end)
                .into_par_iter()
                .map(|e| self.local(e, x, p, tangent, external))
                .collect();
            for (k, ls) in locals.into_iter().enumerate() {
                self.scatter(start + k, &ls?, tangent, increment, &mut out);
            }
            start = end;
        }
        if external {
            self.contact
                .add_coupled(self.spaces, pattern, x, tangent, increment, &mut out);
        }
        Ok(out)
    }

    /// Element `e`'s local system, external loads included when asked.
    fn local(
        &self,
        e: usize,
        x: &[f64],
        p: &[f64],
        tangent: bool,
        external: bool,
    ) -> Result<LocalSystem, GaussPointError> {
        let el = &self.spaces.elements[e];
        let mut ls = LocalSystem::default();
        let id = self.mesh.element(e).id;
        match self.element_laws {
            None => element_system(el, id, x, p, &self.constitutive, tangent, &mut ls)?,
            Some(el_laws) => {
                let own = Constitutive {
                    law: el_laws.laws[el_laws.law_of_element[e]].as_ref(),
                    ..self.constitutive
                };
                element_system(el, id, x, p, &own, tangent, &mut ls)?
            }
        }
        if external {
            self.loads.add_to(e, el, x, self.load, tangent, &mut ls);
            self.contact.add_to(e, el, x, self.load, tangent, &mut ls);
        }
        Ok(ls)
    }

    /// Adds element `e`'s local system into the global residual, tangent values
    /// and predictor.
    fn scatter(
        &self,
        e: usize,
        ls: &LocalSystem,
        tangent: bool,
        increment: Option<&[f64]>,
        out: &mut Assembled,
    ) {
        let pattern = self.pattern;
        let loc = local_unknowns(&self.spaces.elements[e], self.spaces.n_u);
        for (a, &u) in loc.iter().enumerate() {
            out.residual[u] += ls.residual[a];
        }
        if !tangent {
            return;
        }
        pattern.for_each_position(e, &loc, |i, pk| out.values[pk] += ls.tangent[i]);
        let Some(inc) = increment else {
            return;
        };
        let size = ls.size;
        for (a, &ua) in loc.iter().enumerate() {
            let fa = pattern.free[ua];
            if fa == CONSTRAINED {
                continue;
            }
            let mut s = 0.0;
            for (b, &ub) in loc.iter().enumerate() {
                if pattern.free[ub] == CONSTRAINED && inc[ub] != 0.0 {
                    s += ls.tangent[a * size + b] * inc[ub];
                }
            }
            out.predictor[fa] += s;
        }
    }
}

/// The position (mm) of each parameter's node in the geometry field
/// `reference`, one entry per parameter: a node's value parameters give
/// the position, and every parameter of the node (a cubic Hermite node's
/// derivatives too, whose own values are not positions) gets it. For a
/// Lagrange basis, each parameter's node is where its values say.
pub fn parameter_positions(reference: &Field, node_count: usize) -> Vec<[f64; 3]> {
    let values = reference.values();
    let mut out = vec![[0.0; 3]; values.len()];
    for n in 0..node_count {
        let parameters = reference.node_parameters(n);
        let mut p = [0.0; 3];
        for &(dof, c, label, version) in &parameters {
            if label == ValueLabel::Value && version == 0 && c < 3 {
                p[c] = values[dof];
            }
        }
        for &(dof, ..) in &parameters {
            out[dof] = p;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The serial build this file had before issue 17's seventh session
    /// (every element's list pushed into each of its columns, then sorted and
    /// deduplicated): the reference the parallel build must equal.
    fn serial_columns(
        locals: &[Vec<usize>],
        free: &[usize],
        n_free: usize,
        couplings: &[(usize, usize)],
    ) -> (Vec<usize>, Vec<usize>) {
        let free_of = |e: usize| -> Vec<usize> {
            locals[e]
                .iter()
                .map(|&u| free[u])
                .filter(|&f| f != CONSTRAINED)
                .collect()
        };
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n_free];
        for e in 0..locals.len() {
            let fr = free_of(e);
            for &c in &fr {
                cols[c].extend_from_slice(&fr);
            }
        }
        for &(a, b) in couplings {
            let (fa, fb) = (free_of(a), free_of(b));
            for &c in &fa {
                cols[c].extend_from_slice(&fb);
            }
            for &c in &fb {
                cols[c].extend_from_slice(&fa);
            }
        }
        let (mut col_ptr, mut row_idx) = (vec![0usize], Vec::new());
        for c in cols.iter_mut() {
            c.sort_unstable();
            c.dedup();
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx)
    }

    /// Elements of a 1-D chain of `n` cells of `nodes` nodes (shared end
    /// nodes), 3 displacement dofs per node from `first_node` on and
    /// `pressures` pressure unknowns per cell from `first_p` on.
    fn chain(
        n: usize,
        nodes: usize,
        pressures: usize,
        first_node: usize,
        n_nodes_total: usize,
        first_p: usize,
    ) -> Vec<ElementSpace> {
        (0..n)
            .map(|e| {
                let ids: Vec<usize> = (0..nodes)
                    .map(|k| first_node + e * (nodes - 1) + k)
                    .collect();
                ElementSpace {
                    u_dofs: std::array::from_fn(|c| {
                        ids.iter().map(|&i| c * n_nodes_total + i).collect()
                    }),
                    p_dofs: (0..pressures)
                        .map(|k| first_p + e * pressures / 2 + k)
                        .collect(),
                    gauss: Vec::new(),
                }
            })
            .collect()
    }

    #[test]
    fn the_parallel_pattern_is_the_serial_one() {
        // two bodies of different element types (27-node cells with 8
        // pressures; 8-node cells with 1), some unknowns constrained, contact
        // couplings between the bodies and a repeated pair
        let body_a_nodes = 40 * 26 + 1;
        let body_b_nodes = 300 * 7 + 1;
        let n_nodes = body_a_nodes + body_b_nodes;
        let n_u = 3 * n_nodes;
        let mut elements = chain(40, 27, 8, 0, n_nodes, 0);
        let p_b = 40 * 4 + 8;
        elements.extend(chain(300, 8, 1, body_a_nodes, n_nodes, p_b));
        let n_p = p_b + 300 / 2 + 1;
        let constrained: Vec<usize> = (0..n_u + n_p).filter(|u| u % 7 == 3).collect();
        let couplings = vec![(3, 45), (3, 46), (39, 339), (10, 200), (3, 45)];
        let pattern =
            Pattern::with_couplings(&elements, n_u, n_p, &constrained, &couplings).unwrap();
        let locals: Vec<Vec<usize>> = elements.iter().map(|e| local_unknowns(e, n_u)).collect();
        let (cp, ri) = serial_columns(&locals, &pattern.free, pattern.n_free, &couplings);
        let widen = |v: &[FactorIndex]| v.iter().map(|&k| k as usize).collect::<Vec<_>>();
        assert!(pattern.n_free > 5_000, "{}", pattern.n_free);
        assert_eq!(widen(pattern.symbolic.col_ptr()), cp);
        assert_eq!(widen(pattern.symbolic.row_idx()), ri);
        // and without couplings
        let plain = Pattern::new(&elements, n_u, n_p, &constrained).unwrap();
        let (cp, ri) = serial_columns(&locals, &plain.free, plain.n_free, &[]);
        assert_eq!(widen(plain.symbolic.col_ptr()), cp);
        assert_eq!(widen(plain.symbolic.row_idx()), ri);
        // each column's range and rows through the accessors
        let c = plain.n_free / 2;
        let rows: Vec<usize> = plain.column_range(c).map(|q| plain.row_of(q)).collect();
        assert_eq!(rows, ri[cp[c]..cp[c + 1]]);
        assert!(plain.nnz() < pattern.nnz());
    }

    /// A cubic Hermite node's parameters (values and derivatives) all get
    /// the node's position, not their own values (a derivative ∂x/∂ξ is
    /// not a place); a Lagrange node's parameters get their values.
    #[test]
    fn every_parameter_of_a_node_is_placed_at_the_node() {
        use pennate_mesh::generate::{BoxBasis, generate_box};
        for basis in [BoxBasis::CubicHermite, BoxBasis::QuadraticLagrange] {
            let g = generate_box([4.0, 2.0, 1.0], [2, 1, 1], basis);
            let at = parameter_positions(&g.coordinates, g.mesh.node_count());
            assert_eq!(at.len(), g.coordinates.values().len());
            let mut derivatives = 0;
            for n in 0..g.mesh.node_count() {
                let value = |c| (g.coordinates.node_value(n, c, ValueLabel::Value, 0)).unwrap();
                let node = [value(0), value(1), value(2)];
                for (dof, _, label, _) in g.coordinates.node_parameters(n) {
                    assert_eq!(at[dof], node, "{basis:?} node {n} parameter {dof}");
                    derivatives += usize::from(label != ValueLabel::Value);
                }
            }
            // the Hermite box has 7 derivatives per component and node
            let expect = match basis {
                BoxBasis::CubicHermite => 7 * 3 * g.mesh.node_count(),
                _ => 0,
            };
            assert_eq!(derivatives, expect, "{basis:?}");
        }
    }
}
