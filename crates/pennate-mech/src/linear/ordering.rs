//! Fill-reducing orderings for the direct path's LDLᵀ (and any other
//! factorisation of a tangent pattern, e.g. an incomplete one): the choice
//! ([`Ordering`]) and a nested-dissection ordering ([`nested_dissection`]).
//!
//! faer offers AMD and custom orderings only. AMD's fill grows fast on 3-D
//! meshes: the 56×14×14 Q2/Q1 block (295 401 unknowns) had a 962 M-entry
//! factor (7.2 GiB, n^1.6 from 111 k), more memory than DOLFINx + MUMPS
//! (docs/notes/mech.md, issue 17 sixth session). Nested dissection (George
//! 1973; George & Liu 1981, ch. 8) orders the unknowns of a separator after
//! the two parts it splits, recursively, so the factor's fill stays inside
//! the parts and the separators' dense blocks. Written here because no
//! maintained crate does it: `metis` binds the C library (a C build the
//! project avoids), `feral-metis`/`feral-scotch` are months-old 0.x pure-Rust
//! ports, and scirs2-sparse's BFS dissection sits in a large dependency tree.
//!
//! The graph is that of supervariables (unknowns with the same closed
//! neighbourhood: a node's x, y, z displacements), a third of the size.
//! With the unknowns' reference positions (what `Solver` hands it), each
//! part is cut by a coordinate plane across its longest extent at the
//! weighted median, and the separator is the graph's vertices that touch
//! both sides, thinned: a plane of nodes across the mesh. Without positions
//! the separators are level sets of a breadth-first search from a
//! pseudo-peripheral vertex (George & Liu's automatic nested dissection),
//! thinned the same way; on a hexahedral mesh a level set from a corner is
//! an L-shaped shell, and the fill was 1.275 × AMD's (docs/notes/mech.md,
//! issue 17 seventh session), so `auto` uses nested dissection only with
//! positions. The leaves (up
//! to [`LEAF`] supervariables) are ordered by faer's AMD. Everything here is
//! deterministic (the two parts are ordered in parallel, and concatenated in
//! a fixed order), so results do not depend on the thread count.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::amd;

/// Which fill-reducing ordering the LDLᵀ uses (`[solver] ordering`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Ordering {
    /// faer's approximate minimum degree.
    Amd,
    /// [`nested_dissection`].
    NestedDissection,
    /// Nested dissection from [`AUTO_NESTED_DISSECTION_UNKNOWNS`] unknowns
    /// on, AMD below.
    #[default]
    Auto,
}

/// The size (unknowns) from which [`Ordering::Auto`] takes nested
/// dissection: the measured crossing point (docs/notes/mech.md, issue 17
/// seventh session), above every test problem, so they keep AMD and their
/// results bit for bit.
pub const AUTO_NESTED_DISSECTION_UNKNOWNS: usize = 50_000;

impl Ordering {
    /// The ordering of a `[solver] ordering` value: `"amd"`,
    /// `"nested_dissection"` or `"auto"`.
    pub fn from_name(name: &str) -> Option<Ordering> {
        match name {
            "amd" => Some(Ordering::Amd),
            "nested_dissection" => Some(Ordering::NestedDissection),
            "auto" => Some(Ordering::Auto),
            _ => None,
        }
    }

    /// Whether a tangent of `n` unknowns is ordered by nested dissection.
    pub fn uses_nested_dissection(self, n: usize) -> bool {
        match self {
            Ordering::Amd => false,
            Ordering::NestedDissection => true,
            Ordering::Auto => n >= AUTO_NESTED_DISSECTION_UNKNOWNS,
        }
    }
}

/// Supervariables at most in a leaf of the dissection, ordered by AMD
/// (≈ 500 unknowns of a Q2/Q1 mesh: below that a separator saves little).
pub const LEAF: usize = 160;

/// Index types of a pattern this module reads.
pub trait PatternIndex: faer::Index {
    /// The index as usize.
    fn index(self) -> usize;
}
impl PatternIndex for u32 {
    fn index(self) -> usize {
        self as usize
    }
}
impl PatternIndex for usize {
    fn index(self) -> usize {
        self
    }
}

/// A nested-dissection ordering of the square `pattern` (its structure is
/// symmetrised; the diagonal is ignored): `order[k]` is the unknown
/// eliminated k-th (faer's forward permutation, new → old).
///
/// With `positions` (each unknown's reference position, mm) the parts are
/// split by coordinate planes — across the longest extent, at the weighted
/// median — and the separator is the part of the mesh graph's boundary
/// between them, thinned ([`thin`]): recursive coordinate bisection, whose
/// plane separators are what nested dissection needs on a 3-D mesh (a
/// breadth-first level set from a corner of a cube is an L-shaped shell,
/// about twice a plane). Without them, the level sets of a breadth-first
/// search are the cuts.
pub fn nested_dissection<I: PatternIndex>(
    pattern: SymbolicSparseColMatRef<'_, I>,
    positions: Option<&[[f64; 3]]>,
) -> Vec<usize> {
    let n = pattern.nrows();
    let adjacency = symmetric_adjacency(pattern);
    let (members, mut graph) = supervariables(&adjacency);
    drop(adjacency);
    if let Some(x) = positions.filter(|x| x.len() == n) {
        graph.position = members.iter().map(|m| x[m[0]]).collect();
    }
    let mut order = Vec::with_capacity(n);
    for s in dissect(graph) {
        order.extend_from_slice(&members[s as usize]);
    }
    debug_assert_eq!(order.len(), n);
    order
}

/// The inverse of a permutation `forward` (old → new).
pub fn inverse(forward: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; forward.len()];
    for (k, &old) in forward.iter().enumerate() {
        inv[old] = k;
    }
    inv
}

/// An undirected graph in CSR form (no self loops, sorted neighbours), with
/// vertex weights (unknowns per supervariable) and each vertex's label (its
/// supervariable) in the whole graph.
struct Graph {
    ptr: Vec<usize>,
    adj: Vec<u32>,
    weight: Vec<u32>,
    label: Vec<u32>,
    /// Each vertex's position (empty: cut by breadth-first levels).
    position: Vec<[f64; 3]>,
}

impl Graph {
    fn len(&self) -> usize {
        self.weight.len()
    }
    fn neighbours(&self, v: usize) -> &[u32] {
        &self.adj[self.ptr[v]..self.ptr[v + 1]]
    }
    /// The subgraph induced by `part` (vertices of `self`, increasing).
    fn induced(&self, part: &[u32]) -> Graph {
        let mut local = vec![u32::MAX; self.len()];
        for (i, &v) in part.iter().enumerate() {
            local[v as usize] = i as u32;
        }
        let mut ptr = Vec::with_capacity(part.len() + 1);
        ptr.push(0);
        let mut adj = Vec::new();
        for &v in part {
            adj.extend(
                self.neighbours(v as usize)
                    .iter()
                    .map(|&u| local[u as usize])
                    .filter(|&u| u != u32::MAX),
            );
            ptr.push(adj.len());
        }
        Graph {
            ptr,
            adj,
            weight: part.iter().map(|&v| self.weight[v as usize]).collect(),
            label: part.iter().map(|&v| self.label[v as usize]).collect(),
            position: if self.position.is_empty() {
                Vec::new()
            } else {
                part.iter().map(|&v| self.position[v as usize]).collect()
            },
        }
    }
}

/// Each unknown's neighbours in the symmetrised pattern, sorted, without itself.
fn symmetric_adjacency<I: PatternIndex>(pattern: SymbolicSparseColMatRef<'_, I>) -> Vec<Vec<u32>> {
    let n = pattern.nrows();
    let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for c in 0..n {
        for &r in &ri[cp[c].index()..cp[c + 1].index()] {
            let r = r.index();
            if r != c {
                adj[c].push(r as u32);
                adj[r].push(c as u32);
            }
        }
    }
    use rayon::prelude::*;
    adj.par_iter_mut().for_each(|a| {
        a.sort_unstable();
        a.dedup();
    });
    adj
}

/// Groups unknowns with the same closed neighbourhood (v and its neighbours)
/// into supervariables: their members (increasing) and the quotient graph.
/// Members of one supervariable are indistinguishable to elimination
/// (George & Liu 1981, §5.5), so ordering them together costs no fill.
fn supervariables(adjacency: &[Vec<u32>]) -> (Vec<Vec<usize>>, Graph) {
    let n = adjacency.len();
    // an order-independent hash of the closed neighbourhood
    let mix = |v: usize| {
        (v as u64 + 1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(29)
    };
    let key = |v: usize| -> (usize, u64) {
        let h = adjacency[v]
            .iter()
            .fold(mix(v), |h, &u| h.wrapping_add(mix(u as usize)));
        (adjacency[v].len(), h)
    };
    let mut by_key: Vec<(usize, u64, usize)> = (0..n)
        .map(|v| {
            let (d, h) = key(v);
            (d, h, v)
        })
        .collect();
    by_key.sort_unstable();
    let closed = |v: usize| -> Vec<u32> {
        let mut c = adjacency[v].clone();
        let at = c.partition_point(|&u| (u as usize) < v);
        c.insert(at, v as u32);
        c
    };
    let mut of = vec![u32::MAX; n];
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut start = 0;
    while start < n {
        let mut end = start;
        while end < n && by_key[end].0 == by_key[start].0 && by_key[end].1 == by_key[start].1 {
            end += 1;
        }
        // within a run of one key, group by the closed neighbourhood itself
        let mut run: Vec<(Vec<u32>, usize)> = by_key[start..end]
            .iter()
            .map(|&(_, _, v)| (closed(v), v))
            .collect();
        run.sort_unstable();
        let mut i = 0;
        while i < run.len() {
            let mut j = i;
            let mut group = Vec::new();
            while j < run.len() && run[j].0 == run[i].0 {
                group.push(run[j].1);
                j += 1;
            }
            group.sort_unstable();
            members.push(group);
            i = j;
        }
        start = end;
    }
    // number supervariables by their first member, for a stable result
    members.sort_unstable_by_key(|m| m[0]);
    for (s, m) in members.iter().enumerate() {
        for &v in m {
            of[v] = s as u32;
        }
    }
    let mut ptr = Vec::with_capacity(members.len() + 1);
    ptr.push(0);
    let mut adj = Vec::new();
    for (s, m) in members.iter().enumerate() {
        let first = adj.len();
        adj.extend(
            adjacency[m[0]]
                .iter()
                .map(|&u| of[u as usize])
                .filter(|&t| t as usize != s),
        );
        adj[first..].sort_unstable();
        let mut w = first;
        for k in first..adj.len() {
            if k == first || adj[k] != adj[w - 1] {
                adj[w] = adj[k];
                w += 1;
            }
        }
        adj.truncate(w);
        ptr.push(adj.len());
    }
    let graph = Graph {
        ptr,
        adj,
        weight: members.iter().map(|m| m.len() as u32).collect(),
        label: (0..members.len() as u32).collect(),
        position: Vec::new(),
    };
    (members, graph)
}

/// The labels of `g`'s vertices in elimination order: the parts split by a
/// separator first (recursively), the separator last.
fn dissect(g: Graph) -> Vec<u32> {
    if g.len() <= LEAF {
        return leaf_order(&g);
    }
    let Some((a, b, separator)) = split(&g) else {
        return leaf_order(&g);
    };
    if a.len().max(b.len()) == g.len() {
        // nothing split off (all on one plane): no further dissection
        return leaf_order(&g);
    }
    let (ga, gb) = (g.induced(&a), g.induced(&b));
    let mut tail: Vec<u32> = separator.iter().map(|&v| g.label[v as usize]).collect();
    drop(g);
    let (mut order, ob) = if ga.len() + gb.len() > 4 * LEAF {
        rayon::join(|| dissect(ga), || dissect(gb))
    } else {
        (dissect(ga), dissect(gb))
    };
    order.extend(ob);
    order.append(&mut tail);
    order
}

/// Breadth-first levels of `g`'s component of `root`: each vertex's level
/// (`u32::MAX` outside the component) and the number of levels.
fn levels(g: &Graph, root: usize) -> (Vec<u32>, usize) {
    let mut level = vec![u32::MAX; g.len()];
    let mut frontier = vec![root as u32];
    level[root] = 0;
    let mut depth = 0;
    while !frontier.is_empty() {
        depth += 1;
        let mut next = Vec::new();
        for &v in &frontier {
            for &u in g.neighbours(v as usize) {
                if level[u as usize] == u32::MAX {
                    level[u as usize] = depth as u32;
                    next.push(u);
                }
            }
        }
        frontier = next;
    }
    (level, depth)
}

/// A pseudo-peripheral vertex of the component of vertex 0 (George & Liu
/// 1979: repeat the search from a least-degree vertex of the last level
/// while the eccentricity grows) and its levels.
fn peripheral_levels(g: &Graph) -> (Vec<u32>, usize) {
    let mut root = 0;
    let (mut level, mut depth) = levels(g, root);
    for _ in 0..8 {
        let last = (0..g.len())
            .filter(|&v| level[v] as usize == depth - 1)
            .min_by_key(|&v| (g.neighbours(v).len(), v))
            .unwrap_or(root);
        let (l2, d2) = levels(g, last);
        if d2 <= depth {
            break;
        }
        (root, level, depth) = (last, l2, d2);
    }
    let _ = root;
    (level, depth)
}

/// Splits `g` into two parts and a separator (vertices of `g`, each list
/// increasing), or `None` where no level set separates (too few levels).
/// A disconnected graph is split between its first component and the rest,
/// with an empty separator.
fn split(g: &Graph) -> Option<(Vec<u32>, Vec<u32>, Vec<u32>)> {
    if !g.position.is_empty() {
        return Some(coordinate_split(g));
    }
    let (level, depth) = peripheral_levels(g);
    if level.contains(&u32::MAX) {
        let (a, b) = (0..g.len() as u32).partition(|&v| level[v as usize] != u32::MAX);
        return Some((a, b, Vec::new()));
    }
    if depth < 3 {
        return None;
    }
    let mut per_level = vec![0u64; depth];
    for v in 0..g.len() {
        per_level[level[v] as usize] += g.weight[v] as u64;
    }
    let total: u64 = per_level.iter().sum();
    // the lightest level set among those leaving each side ≥ 30 % of the
    // weight; the middle one when none does (a thin, badly shaped graph)
    let mut below = 0u64;
    let mut best: Option<(u64, u64, usize)> = None;
    let mut middle = 1;
    for (k, &w) in per_level.iter().enumerate() {
        if k > 0 && k + 1 < depth {
            let above = total - below - w;
            if 2 * below < total {
                middle = k;
            }
            if 10 * below.min(above) >= 3 * total {
                let key = (w, below.abs_diff(above), k);
                if best.is_none_or(|b| (key.0, key.1) < (b.0, b.1)) {
                    best = Some(key);
                }
            }
        }
        below += w;
    }
    let k = best.map_or(middle, |b| b.2) as u32;
    Some(thin(g, &level, k))
}

/// Splits `g` by the plane across its longest coordinate extent at the
/// weighted median: level 0 below the plane, 2 on or above it, and level 1
/// the vertices above that touch one below — the separator, then thinned.
fn coordinate_split(g: &Graph) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for x in &g.position {
        for c in 0..3 {
            lo[c] = lo[c].min(x[c]);
            hi[c] = hi[c].max(x[c]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let mut by: Vec<u32> = (0..g.len() as u32).collect();
    by.sort_unstable_by(|&a, &b| {
        g.position[a as usize][axis]
            .total_cmp(&g.position[b as usize][axis])
            .then(a.cmp(&b))
    });
    let total: u64 = g.weight.iter().map(|&w| w as u64).sum();
    let mut below = 0u64;
    let mut cut = g.position[by[by.len() / 2] as usize][axis];
    for &v in &by {
        below += g.weight[v as usize] as u64;
        if 2 * below >= total {
            cut = g.position[v as usize][axis];
            break;
        }
    }
    // a cut at the top would leave nothing above: take the plane below it
    if cut >= hi[axis] {
        cut = by
            .iter()
            .map(|&v| g.position[v as usize][axis])
            .filter(|&x| x < hi[axis])
            .fold(lo[axis], f64::max);
    }
    let above = |v: usize| g.position[v][axis] > cut;
    let level: Vec<u32> = (0..g.len())
        .map(|v| {
            if !above(v) {
                0
            } else if g.neighbours(v).iter().any(|&u| !above(u as usize)) {
                1
            } else {
                2
            }
        })
        .collect();
    thin(g, &level, 1)
}

/// Parts and separator from level set `k` of `level`: the levels below and
/// above, and level `k` thinned to its vertices that touch both sides (a
/// vertex of it without a neighbour above joins the part below, then one
/// without a neighbour in that part joins the part above; neither move
/// joins the two parts). On a quadratic mesh a level set is two node layers
/// thick and thinning keeps one.
fn thin(g: &Graph, level: &[u32], k: u32) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    // 0: part a, 1: separator, 2: part b
    let mut side: Vec<u8> = level
        .iter()
        .map(|&l| match l.cmp(&k) {
            std::cmp::Ordering::Less => 0,
            std::cmp::Ordering::Equal => 1,
            std::cmp::Ordering::Greater => 2,
        })
        .collect();
    for v in 0..g.len() {
        if side[v] == 1 && !g.neighbours(v).iter().any(|&u| level[u as usize] == k + 1) {
            side[v] = 0;
        }
    }
    for v in 0..g.len() {
        if side[v] == 1 && !g.neighbours(v).iter().any(|&u| side[u as usize] == 0) {
            side[v] = 2;
        }
    }
    let pick = |s: u8| -> Vec<u32> {
        (0..g.len() as u32)
            .filter(|&v| side[v as usize] == s)
            .collect()
    };
    (pick(0), pick(2), pick(1))
}

/// The labels of `g`'s vertices in faer's AMD order of the graph.
fn leaf_order(g: &Graph) -> Vec<u32> {
    let n = g.len();
    if n <= 1 {
        return g.label.clone();
    }
    // AMD reads the pattern of A + Aᵀ: the adjacency with the diagonal
    let mut cp: Vec<u32> = Vec::with_capacity(n + 1);
    let mut ri: Vec<u32> = Vec::with_capacity(g.adj.len() + n);
    cp.push(0);
    for v in 0..n {
        let nb = g.neighbours(v);
        let at = nb.partition_point(|&u| (u as usize) < v);
        ri.extend_from_slice(&nb[..at]);
        ri.push(v as u32);
        ri.extend_from_slice(&nb[at..]);
        cp.push(ri.len() as u32);
    }
    let a = SymbolicSparseColMatRef::new_checked(n, n, &cp, None, &ri);
    let (mut perm, mut perm_inv) = (vec![0u32; n], vec![0u32; n]);
    let mut mem = MemBuffer::new(amd::order_scratch::<u32>(n, ri.len()));
    let done = amd::order(
        &mut perm,
        &mut perm_inv,
        a,
        amd::Control::default(),
        MemStack::new(&mut mem),
    );
    match done {
        Ok(_) => perm.iter().map(|&v| g.label[v as usize]).collect(),
        // AMD fails only on index overflow, impossible at a leaf's size
        Err(_) => g.label.clone(),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use faer::sparse::SymbolicSparseColMat;
    use faer::sparse::linalg::cholesky::{SymmetricOrdering, factorize_symbolic_cholesky};

    /// The pattern of Q1 hexahedra on an nx×ny×nz grid of cells with `dofs`
    /// unknowns per node (all unknowns of two nodes of one cell coupled).
    pub(crate) fn grid_pattern(
        nx: usize,
        ny: usize,
        nz: usize,
        dofs: usize,
    ) -> SymbolicSparseColMat<usize> {
        let node = |i: usize, j: usize, k: usize| (k * (ny + 1) + j) * (nx + 1) + i;
        let n_nodes = (nx + 1) * (ny + 1) * (nz + 1);
        let mut nb: Vec<Vec<usize>> = vec![Vec::new(); n_nodes];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let cell: Vec<usize> = (0..8)
                        .map(|c| node(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)))
                        .collect();
                    for &a in &cell {
                        nb[a].extend_from_slice(&cell);
                    }
                }
            }
        }
        let mut cp = vec![0usize];
        let mut ri = Vec::new();
        for col in 0..n_nodes * dofs {
            let mut rows: Vec<usize> = nb[col / dofs]
                .iter()
                .flat_map(|&m| (0..dofs).map(move |d| m * dofs + d))
                .collect();
            rows.sort_unstable();
            rows.dedup();
            ri.extend_from_slice(&rows);
            cp.push(ri.len());
        }
        SymbolicSparseColMat::new_checked(n_nodes * dofs, n_nodes * dofs, cp, None, ri)
    }

    #[test]
    fn the_ordering_is_a_permutation() {
        for (nx, ny, nz, d) in [(1, 1, 1, 3), (5, 4, 3, 3), (20, 6, 6, 3), (9, 9, 9, 1)] {
            let p = grid_pattern(nx, ny, nz, d);
            let order = nested_dissection(p.as_ref(), None);
            let mut seen = vec![false; p.nrows()];
            for &v in &order {
                assert!(!seen[v], "{v} twice");
                seen[v] = true;
            }
            assert_eq!(order.len(), p.nrows());
            let inv = inverse(&order);
            assert!((0..order.len()).all(|k| inv[order[k]] == k));
        }
    }

    #[test]
    fn a_disconnected_pattern_is_ordered_whole() {
        // two blocks with no entry between them, and an isolated unknown
        let a = grid_pattern(8, 4, 4, 2);
        let n = a.nrows();
        let (cp, ri) = (a.col_ptr(), a.row_idx());
        let mut col_ptr = cp.to_vec();
        let mut row_idx = ri.to_vec();
        for c in 0..n {
            row_idx.extend(ri[cp[c]..cp[c + 1]].iter().map(|&r| r + n));
            col_ptr.push(row_idx.len());
        }
        row_idx.push(2 * n);
        col_ptr.push(row_idx.len());
        let p = SymbolicSparseColMat::new_checked(2 * n + 1, 2 * n + 1, col_ptr, None, row_idx);
        let mut order = nested_dissection(p.as_ref(), None);
        order.sort_unstable();
        assert_eq!(order, (0..2 * n + 1).collect::<Vec<_>>());
    }

    #[test]
    fn names_are_parsed_and_auto_switches_by_size() {
        assert_eq!(Ordering::from_name("amd"), Some(Ordering::Amd));
        assert_eq!(
            Ordering::from_name("nested_dissection"),
            Some(Ordering::NestedDissection)
        );
        assert_eq!(Ordering::from_name("auto"), Some(Ordering::Auto));
        assert_eq!(Ordering::from_name("metis"), None);
        let n = AUTO_NESTED_DISSECTION_UNKNOWNS;
        assert!(!Ordering::Auto.uses_nested_dissection(n - 1));
        assert!(Ordering::Auto.uses_nested_dissection(n));
        assert!(!Ordering::Amd.uses_nested_dissection(10 * n));
        assert!(Ordering::NestedDissection.uses_nested_dissection(1));
    }

    /// Positions of `grid_pattern`'s unknowns (unit cells).
    pub(crate) fn grid_positions(nx: usize, ny: usize, dofs: usize, n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|u| {
                let node = u / dofs;
                let (i, j, k) = (
                    node % (nx + 1),
                    (node / (nx + 1)) % (ny + 1),
                    node / ((nx + 1) * (ny + 1)),
                );
                [i as f64, j as f64, k as f64]
            })
            .collect()
    }

    /// Factor entries of the LDLᵀ of `p`'s upper part under AMD or nested
    /// dissection (with `positions`, if given).
    pub(crate) fn factor_entries(
        p: &SymbolicSparseColMat<usize>,
        nested: bool,
        positions: Option<&[[f64; 3]]>,
    ) -> usize {
        let n = p.nrows();
        let (cp, ri) = (p.col_ptr(), p.row_idx());
        let mut ucp = vec![0usize];
        let mut uri = Vec::new();
        for c in 0..n {
            uri.extend(ri[cp[c]..cp[c + 1]].iter().filter(|&&r| r <= c));
            ucp.push(uri.len());
        }
        let upper = SymbolicSparseColMat::new_checked(n, n, ucp, None, uri);
        let forward = nested_dissection(p.as_ref(), positions);
        let inv = inverse(&forward);
        let ordering = if nested {
            SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(&forward, &inv, n))
        } else {
            SymmetricOrdering::Amd
        };
        factorize_symbolic_cholesky(
            upper.as_ref(),
            faer::Side::Upper,
            ordering,
            Default::default(),
        )
        .unwrap()
        .len_val()
    }

    #[test]
    fn on_a_structured_block_its_fill_is_below_amds() {
        // a 28×14×14 block of hexahedra, 3 unknowns a node (36 k unknowns).
        // Measured (factor entries, coordinate cuts / AMD): 0.654 here,
        // 0.623 on 20×20×20, 0.762 on 40×10×10, 0.911 on 32×8×8 (a thin
        // bar, where AMD's is nearly banded already); level-set cuts on
        // 32×8×8: 1.275 (worse than AMD: the L-shaped shells)
        let (nx, ny, nz) = (28, 14, 14);
        let p = grid_pattern(nx, ny, nz, 3);
        let x = grid_positions(nx, ny, 3, p.nrows());
        let amd = factor_entries(&p, false, None);
        let geometric = factor_entries(&p, true, Some(&x));
        let levels = factor_entries(&p, true, None);
        let (rg, rl) = (geometric as f64 / amd as f64, levels as f64 / amd as f64);
        eprintln!(
            "AMD {amd}, coordinate cuts {geometric} ({rg:.3}), level sets {levels} ({rl:.3})"
        );
        assert!(rg < 0.8, "ratio {rg}");
    }
}
