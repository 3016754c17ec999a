//! Flexible GMRES (Saad 1993; *Iterative Methods*, 2nd ed., Alg. 9.6) with its
//! Krylov basis V (restart + 1 vectors) and the preconditioned vectors Z
//! (restart vectors) in two flat buffers allocated once per solve and reused
//! across restart cycles. The arithmetic is the crate's [`super::super::gmres`]
//! step for step (modified Gram–Schmidt, Givens rotations, the same sums in
//! the same order), so the results are that function's bit for bit
//! (`the_flat_fgmres_is_the_shared_gmres_bit_for_bit`); what changes is the
//! allocation pattern: one (2·restart + 1)·n block instead of 2·restart
//! vectors of n pushed and dropped per cycle (each above glibc's mmap
//! threshold, whose dynamic raise after the first free can leave the freed
//! vectors in the heap and the resident set high).

/// Solves A x = b from x = 0 with right preconditioning `precond` (which may
/// change from call to call: flexible), to relative residual `tol` or
/// `max_restarts` cycles of `restart` iterations. Returns x, the iterations
/// taken and the true relative residual ‖b − A x‖/‖b‖.
pub(super) fn fgmres(
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
    precond: &mut dyn FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    tol: f64,
    restart: usize,
    max_restarts: usize,
) -> (Vec<f64>, usize, f64) {
    let n = b.len();
    let bn = norm(b).max(1e-300);
    let mut x = vec![0.0; n];
    let mut total = 0usize;
    // V's vectors at [k n, (k + 1) n), Z's likewise; H column-major by k
    let mut v = vec![0.0; (restart + 1) * n];
    let mut z = vec![0.0; restart * n];
    let mut h = vec![0.0; (restart + 1) * restart];
    let at = |i: usize, k: usize| k * (restart + 1) + i;
    for _ in 0..max_restarts {
        let ax = apply(&x);
        let r: Vec<f64> = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
        let beta = norm(&r);
        let rel = beta / bn;
        if rel <= tol {
            return (x, total, rel);
        }
        v[..n].iter_mut().zip(&r).for_each(|(vi, a)| *vi = a / beta);
        h.iter_mut().for_each(|e| *e = 0.0);
        let mut cs = vec![0.0; restart];
        let mut sn = vec![0.0; restart];
        let mut g = vec![0.0; restart + 1];
        g[0] = beta;
        let mut k_used = 0;
        for k in 0..restart {
            let zk = precond(&v[k * n..(k + 1) * n]);
            let mut w = apply(&zk);
            z[k * n..(k + 1) * n].copy_from_slice(&zk);
            drop(zk);
            for i in 0..=k {
                let vi = &v[i * n..(i + 1) * n];
                let hik: f64 = w.iter().zip(vi).map(|(a, b)| a * b).sum();
                h[at(i, k)] = hik;
                for (wj, vj) in w.iter_mut().zip(vi) {
                    *wj -= hik * vj;
                }
            }
            let hn = norm(&w);
            h[at(k + 1, k)] = hn;
            for i in 0..k {
                let t = cs[i] * h[at(i, k)] + sn[i] * h[at(i + 1, k)];
                h[at(i + 1, k)] = -sn[i] * h[at(i, k)] + cs[i] * h[at(i + 1, k)];
                h[at(i, k)] = t;
            }
            let d = (h[at(k, k)] * h[at(k, k)] + h[at(k + 1, k)] * h[at(k + 1, k)]).sqrt();
            if d == 0.0 {
                k_used = k;
                break;
            }
            cs[k] = h[at(k, k)] / d;
            sn[k] = h[at(k + 1, k)] / d;
            h[at(k, k)] = d;
            h[at(k + 1, k)] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            total += 1;
            k_used = k + 1;
            if g[k + 1].abs() / bn <= tol || hn == 0.0 {
                break;
            }
            v[(k + 1) * n..(k + 2) * n]
                .iter_mut()
                .zip(&w)
                .for_each(|(vi, a)| *vi = a / hn);
        }
        // back substitution for y, then x += Z y
        let m = k_used;
        let mut y = vec![0.0; m];
        for i in (0..m).rev() {
            let mut s = g[i];
            for j in (i + 1)..m {
                s -= h[at(i, j)] * y[j];
            }
            y[i] = s / h[at(i, i)];
        }
        for (j, yj) in y.iter().enumerate() {
            for (xi, zi) in x.iter_mut().zip(&z[j * n..(j + 1) * n]) {
                *xi += yj * zi;
            }
        }
    }
    let ax = apply(&x);
    let r: Vec<f64> = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
    (x, total, norm(&r) / bn)
}

/// Bytes of the Krylov buffers for `n` unknowns and `restart` (the notes'
/// per-unknown accounting).
pub(super) fn krylov_bytes(n: usize, restart: usize) -> usize {
    (2 * restart + 1) * n * 8
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A nonsymmetric tridiagonal system with a preconditioner that changes
    /// from call to call (flexible): the flat FGMRES returns the shared
    /// `gmres`'s x, iteration count and residual exactly, with restarts
    /// (restart 7 on 60 unknowns) and without.
    #[test]
    fn the_flat_fgmres_is_the_shared_gmres_bit_for_bit() {
        let n = 60;
        let apply = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let mut s = (2.5 + (i as f64 * 0.3).sin()) * x[i];
                    if i > 0 {
                        s -= 1.1 * x[i - 1];
                    }
                    if i + 1 < n {
                        s -= 0.8 * x[i + 1];
                    }
                    s
                })
                .collect()
        };
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.731).cos()).collect();
        for (restart, cycles) in [(7, 40), (60, 1), (5, 2)] {
            let precond = || {
                let mut calls = 0usize;
                move |v: &[f64]| -> Vec<f64> {
                    calls += 1;
                    let w = 0.4 + 0.01 * (calls % 5) as f64;
                    v.iter().map(|a| w * a).collect()
                }
            };
            let (mut p1, mut p2) = (precond(), precond());
            let shared = crate::linear::gmres(&apply, &mut p1, &b, 1e-12, restart, cycles);
            let flat = fgmres(&apply, &mut p2, &b, 1e-12, restart, cycles);
            assert_eq!(shared.1, flat.1, "iterations, restart {restart}");
            assert_eq!(shared.2.to_bits(), flat.2.to_bits(), "residual");
            assert!(
                shared
                    .0
                    .iter()
                    .zip(&flat.0)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "x, restart {restart}"
            );
        }
    }
}
