//! The closed-form eigensolver against nalgebra's iterative `SymmetricEigen`, on
//! random, nearly degenerate, exactly degenerate and diagonal matrices.

// Component loops index several arrays in step.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, SymmetricEigen};
use pennate_dti::eig3::{compose_sym3, eig_sym3};
use pennate_dti::synth::Rng;

fn mat(d: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(d[0], d[1], d[3], d[1], d[2], d[4], d[3], d[4], d[5])
}

/// Checks values against nalgebra, and A v = λ v, orthonormality, right-handedness.
fn check(d: [f64; 6], tol: f64) {
    let a = mat(&d);
    let scale = a.abs().max().max(1e-300);
    let e = eig_sym3(&d);
    let mut reference: Vec<f64> = SymmetricEigen::new(a).eigenvalues.iter().copied().collect();
    reference.sort_by(|x, y| y.total_cmp(x));
    for k in 0..3 {
        assert!(
            (e.values[k] - reference[k]).abs() <= tol * scale,
            "{d:?}: value {k} {} vs nalgebra {}",
            e.values[k],
            reference[k]
        );
        let v = nalgebra::Vector3::from(e.vectors[k]);
        assert!(
            (v.norm() - 1.0).abs() < 1e-12,
            "{d:?}: |v{k}| = {}",
            v.norm()
        );
        let r = a * v - v * e.values[k];
        assert!(
            r.norm() <= tol * scale,
            "{d:?}: residual of v{k} {:e}",
            r.norm()
        );
        for m in k + 1..3 {
            let w = nalgebra::Vector3::from(e.vectors[m]);
            assert!(
                v.dot(&w).abs() < 1e-12,
                "{d:?}: v{k}.v{m} = {:e}",
                v.dot(&w)
            );
        }
    }
    let c = nalgebra::Vector3::from(e.vectors[0]).cross(&nalgebra::Vector3::from(e.vectors[1]));
    assert!((c - nalgebra::Vector3::from(e.vectors[2])).norm() < 1e-12);
    // the decomposition rebuilds the matrix
    let back = compose_sym3(&e.values, &e.vectors);
    for i in 0..6 {
        assert!(
            (back[i] - d[i]).abs() <= tol * scale,
            "{d:?}: rebuilt {back:?}"
        );
    }
}

fn random_rotation(rng: &mut Rng) -> [[f64; 3]; 3] {
    let mut q = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.iter_mut().for_each(|x| *x /= n);
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ],
        [
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ],
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

#[test]
fn random_symmetric_matrices_match_nalgebra() {
    let mut rng = Rng::new(7);
    for _ in 0..20_000 {
        let d = [
            rng.normal(),
            rng.normal(),
            rng.normal(),
            rng.normal(),
            rng.normal(),
            rng.normal(),
        ];
        check(d, 1e-13);
    }
}

#[test]
fn diffusion_tensors_in_mm2_per_s_match_nalgebra() {
    let mut rng = Rng::new(11);
    for _ in 0..20_000 {
        let l = [
            3e-3 * rng.uniform(),
            3e-3 * rng.uniform(),
            3e-3 * rng.uniform() - 5e-4,
        ];
        let d = compose_sym3(&l, &random_rotation(&mut rng));
        check(d, 1e-13);
    }
}

#[test]
fn repeated_and_nearly_repeated_roots_are_robust() {
    let mut rng = Rng::new(3);
    for &gap in &[0.0, 1e-16, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4] {
        for _ in 0..2_000 {
            let r = random_rotation(&mut rng);
            // λ1 = λ2 (prolate) and λ2 = λ3 (oblate), and a triple root
            check(compose_sym3(&[1.0 + gap, 1.0, 0.3], &r), 1e-13);
            check(compose_sym3(&[2.0, 0.5 + gap, 0.5], &r), 1e-13);
            check(compose_sym3(&[1.0 + gap, 1.0, 1.0 - gap], &r), 1e-13);
        }
    }
    // exactly diagonal, zero and identity
    check([3.0, 0.0, 1.0, 0.0, 0.0, 2.0], 1e-15);
    check([1.0, 0.0, 1.0, 0.0, 0.0, 1.0], 1e-15);
    let z = eig_sym3(&[0.0; 6]);
    assert_eq!(z.values, [0.0; 3]);
}

#[test]
fn well_separated_eigenvectors_are_recovered_exactly() {
    let mut rng = Rng::new(5);
    for _ in 0..5_000 {
        let r = random_rotation(&mut rng);
        let e = eig_sym3(&compose_sym3(&[2.2e-3, 1.2e-3, 1.0e-3], &r));
        for k in 0..3 {
            let dot: f64 = (0..3).map(|a| e.vectors[k][a] * r[k][a]).sum();
            assert!(1.0 - dot.abs() < 1e-12, "vector {k}: |cos| = {}", dot.abs());
        }
    }
}

/// The structure-of-arrays solver agrees with the scalar one (values to 1e-13 of
/// the scale, vectors up to sign) on every lane it does not mark special.
#[test]
fn lane_solver_matches_scalar_solver() {
    use pennate_dti::eig3::eig_sym3_lanes;
    const B: usize = 32;
    let mut rng = Rng::new(99);
    let mut specials = 0;
    for round in 0..2_000 {
        let mut d = [[0.0; B]; 6];
        let mut mats = Vec::new();
        for l in 0..B {
            let m = match (round + l) % 5 {
                0 => [
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                ],
                1 => compose_sym3(&[2.2e-3, 1.2e-3, 1.0e-3], &random_rotation(&mut rng)),
                2 => compose_sym3(
                    &[1.0 + 1e-12 * rng.uniform(), 1.0, 0.2],
                    &random_rotation(&mut rng),
                ),
                3 => compose_sym3(
                    &[1.0, 0.3 + 1e-9 * rng.uniform(), 0.3],
                    &random_rotation(&mut rng),
                ),
                _ => compose_sym3(
                    &[1e-3, 1e-3, 1e-3 * (1.0 - 1e-13)],
                    &random_rotation(&mut rng),
                ),
            };
            for e in 0..6 {
                d[e][l] = m[e];
            }
            mats.push(m);
        }
        let mut vals = [[0.0; B]; 3];
        let mut vecs = [[[0.0; B]; 3]; 3];
        let mut special = [false; B];
        eig_sym3_lanes(&d, &mut vals, &mut vecs, &mut special);
        for l in 0..B {
            if special[l] {
                specials += 1;
                continue;
            }
            let m = mats[l];
            let scale = m.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let s = eig_sym3(&m);
            let a = mat(&m);
            for k in 0..3 {
                assert!(
                    (vals[k][l] - s.values[k]).abs() <= 1e-13 * scale,
                    "lane {l}: {:?} vs {:?}",
                    vals[k][l],
                    s.values
                );
                let v = nalgebra::Vector3::new(vecs[k][0][l], vecs[k][1][l], vecs[k][2][l]);
                assert!((v.norm() - 1.0).abs() < 1e-12);
                assert!(
                    (a * v - v * vals[k][l]).norm() <= 1e-13 * scale,
                    "lane {l}: residual"
                );
            }
        }
    }
    // only the near-triple-root case may be handed back to the scalar solver
    assert!(specials <= 2_000 * B / 5 + 1, "{specials} special lanes");
}
