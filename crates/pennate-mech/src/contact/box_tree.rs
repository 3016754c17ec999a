//! A median-split bounding-box tree over items given by their boxes, with a
//! branch-and-bound nearest-item search, shared by the rigid masters made of
//! mesh faces ([`super::mesh_master`]) and of triangles
//! ([`super::triangles`]).
//!
//! Written by hand (~100 lines) rather than taken from a spatial-index crate
//! (rstar, kiddo): the distance to an item is computed by the caller — an
//! exact projection onto a curved patch for mesh faces, which those crates
//! take only as objects with a closed-form distance — and the search needs
//! the boxes as lower bounds to prune before that costly projection.

/// Items per leaf.
const LEAF: usize = 4;

/// An axis-aligned box (lo, hi), mm.
pub(crate) type Aabb = ([f64; 3], [f64; 3]);

/// One node: its box and either two children or a range of `order`.
#[derive(Clone, Debug)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// (left, right) child indices, or `None` for a leaf.
    children: Option<(usize, usize)>,
    /// The items of a leaf: `order[start..end]`.
    range: (usize, usize),
}

/// The tree over the boxes of items 0..n; see the module doc.
#[derive(Clone, Debug)]
pub(crate) struct BoxTree {
    boxes: Vec<Aabb>,
    nodes: Vec<Node>,
    order: Vec<usize>,
}

/// Squared distance from `p` to the box (0 inside it).
fn box_distance2((lo, hi): &Aabb, p: &[f64; 3]) -> f64 {
    (0..3)
        .map(|i| (lo[i] - p[i]).max(p[i] - hi[i]).max(0.0).powi(2))
        .sum()
}

impl BoxTree {
    /// The tree of `boxes` (item k's box is `boxes[k]`).
    pub(crate) fn new(boxes: Vec<Aabb>) -> BoxTree {
        let n = boxes.len();
        let mut tree = BoxTree {
            boxes,
            nodes: Vec::new(),
            order: (0..n).collect(),
        };
        if n > 0 {
            tree.build(0, n);
        }
        tree
    }

    /// Builds the subtree of `order[start..end]`; returns its node index.
    fn build(&mut self, start: usize, end: usize) -> usize {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &k in &self.order[start..end] {
            let (a, b) = self.boxes[k];
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
        let index = self.nodes.len();
        self.nodes.push(Node {
            lo,
            hi,
            children: None,
            range: (start, end),
        });
        if end - start > LEAF {
            // median split of the box centres along the longest side
            let axis = (0..3)
                .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
                .unwrap_or(0);
            let centre = |k: usize| {
                let (a, b) = self.boxes[k];
                a[axis] + b[axis]
            };
            let mid = start + (end - start) / 2;
            let mut slice = self.order[start..end].to_vec();
            slice.select_nth_unstable_by(mid - start, |&a, &b| centre(a).total_cmp(&centre(b)));
            self.order[start..end].copy_from_slice(&slice);
            let left = self.build(start, mid);
            let right = self.build(mid, end);
            self.nodes[index].children = Some((left, right));
        }
        index
    }

    /// The item nearest to `p`: `measure(k)` gives item k's squared distance
    /// to `p` and what the caller keeps of it; it is called only for items
    /// whose box is not farther than the best found so far (nearer subtrees
    /// first). The first item of least distance wins. `None` for no items.
    pub(crate) fn nearest<T>(
        &self,
        p: &[f64; 3],
        mut measure: impl FnMut(usize) -> (f64, T),
    ) -> Option<(T, f64)> {
        let mut best: Option<(T, f64)> = None;
        let farther =
            |bound: f64, best: &Option<(T, f64)>| best.as_ref().is_some_and(|b| bound > b.1);
        let mut stack = if self.nodes.is_empty() {
            vec![]
        } else {
            vec![0usize]
        };
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if farther(box_distance2(&(node.lo, node.hi), p), &best) {
                continue;
            }
            match node.children {
                Some((l, r)) => {
                    let d = |c: usize| box_distance2(&(self.nodes[c].lo, self.nodes[c].hi), p);
                    // the nearer child is searched first (pushed last)
                    if d(l) <= d(r) {
                        stack.extend([r, l]);
                    } else {
                        stack.extend([l, r]);
                    }
                }
                None => {
                    for &k in &self.order[node.range.0..node.range.1] {
                        if farther(box_distance2(&self.boxes[k], p), &best) {
                            continue;
                        }
                        let (d2, value) = measure(k);
                        if best.as_ref().is_none_or(|b| d2 < b.1) {
                            best = Some((value, d2));
                        }
                    }
                }
            }
        }
        best
    }

    /// Every item whose box lies within `reach` (mm, Euclidean box-to-box
    /// distance) of the box `query`, in ascending order: the subtrees
    /// farther than `reach` are skipped, so a query costs O(log n + found).
    pub(crate) fn within(&self, query: &Aabb, reach: f64) -> Vec<usize> {
        let r2 = reach * reach;
        let mut found = Vec::new();
        let mut stack = if self.nodes.is_empty() {
            vec![]
        } else {
            vec![0usize]
        };
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            if box_box_distance2(&(node.lo, node.hi), query) > r2 {
                continue;
            }
            match node.children {
                Some((l, r)) => stack.extend([l, r]),
                None => found.extend(
                    self.order[node.range.0..node.range.1]
                        .iter()
                        .filter(|&&k| box_box_distance2(&self.boxes[k], query) <= r2),
                ),
            }
        }
        found.sort_unstable();
        found
    }
}

/// Squared distance between two boxes (0 if they overlap).
fn box_box_distance2((alo, ahi): &Aabb, (blo, bhi): &Aabb) -> f64 {
    (0..3)
        .map(|i| (alo[i] - bhi[i]).max(blo[i] - ahi[i]).max(0.0).powi(2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points as zero-size boxes: the tree's nearest is the brute-force
    /// nearest, and far items are not measured.
    #[test]
    fn the_nearest_item_is_the_brute_force_nearest_and_far_items_are_skipped() {
        let pts: Vec<[f64; 3]> = (0..200)
            .map(|k| {
                let t = k as f64;
                [(t * 0.37).sin() * 10.0, (t * 0.71).cos() * 10.0, t * 0.05]
            })
            .collect();
        let tree = BoxTree::new(pts.iter().map(|&q| (q, q)).collect());
        let d2 = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>();
        for q in [[0.0, 0.0, 0.0], [3.0, -2.0, 5.0], [20.0, 20.0, 20.0]] {
            let mut measured = 0;
            let (k, dist2) = tree
                .nearest(&q, |k| {
                    measured += 1;
                    (d2(&pts[k], &q), k)
                })
                .unwrap();
            let brute = (0..pts.len())
                .min_by(|&a, &b| d2(&pts[a], &q).total_cmp(&d2(&pts[b], &q)))
                .unwrap();
            assert_eq!(k, brute);
            assert_eq!(dist2, d2(&pts[brute], &q));
            assert!(
                measured < pts.len() / 4,
                "measured {measured} of {}",
                pts.len()
            );
        }
        assert!(
            BoxTree::new(vec![])
                .nearest(&[0.0; 3], |k| (0.0, k))
                .is_none()
        );
    }

    /// The range query returns exactly the brute-force set of boxes within
    /// the reach of the query box.
    #[test]
    fn the_boxes_within_reach_are_the_brute_force_ones() {
        let boxes: Vec<Aabb> = (0..300)
            .map(|k| {
                let t = k as f64;
                let c = [(t * 0.37).sin() * 10.0, (t * 0.71).cos() * 10.0, t * 0.05];
                (c, [c[0] + 0.3, c[1] + 0.2, c[2] + 0.1])
            })
            .collect();
        let tree = BoxTree::new(boxes.clone());
        for (q, reach) in [
            (([0.0; 3], [1.0; 3]), 0.5),
            (([3.0, -2.0, 5.0], [3.5, -1.0, 6.0]), 2.0),
            (([40.0; 3], [41.0; 3]), 1.0),
            (([-20.0; 3], [20.0; 3]), 0.0),
        ] {
            let brute: Vec<usize> = (0..boxes.len())
                .filter(|&k| box_box_distance2(&boxes[k], &q) <= reach * reach)
                .collect();
            assert_eq!(tree.within(&q, reach), brute);
        }
        assert_eq!(
            tree.within(&([40.0; 3], [41.0; 3]), 1.0),
            Vec::<usize>::new()
        );
        assert_eq!(tree.within(&([-20.0; 3], [20.0; 3]), 0.0).len(), 300);
    }
}
