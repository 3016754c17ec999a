//! Sign consistency of fibre directions. An eigenvector's sign is arbitrary; a
//! fibre field on a mesh wants one. The thesis flips each vector to point along
//! a reference axis (e.g. the muscle's long axis); [`dominant_axis`] finds that
//! axis from the data when none is given (principal eigenvector of the mean
//! dyadic `⟨v vᵀ⟩`, a sign-free average).

use crate::eig3::eig_sym3;

/// Flips every vector with a negative component along `axis`; returns the
/// number flipped.
pub fn orient_to_axis(vectors: &mut [[f64; 3]], axis: [f64; 3]) -> usize {
    let mut flips = 0;
    for v in vectors.iter_mut() {
        if v[0] * axis[0] + v[1] * axis[1] + v[2] * axis[2] < 0.0 {
            *v = [-v[0], -v[1], -v[2]];
            flips += 1;
        }
    }
    flips
}

/// Principal eigenvector of `Σ v vᵀ`: the axis most vectors lie along, up to sign
/// (returned with its largest component positive). `None` for no vectors.
pub fn dominant_axis(vectors: &[[f64; 3]]) -> Option<[f64; 3]> {
    if vectors.is_empty() {
        return None;
    }
    let mut t = [0.0; 6];
    for v in vectors {
        t[0] += v[0] * v[0];
        t[1] += v[0] * v[1];
        t[2] += v[1] * v[1];
        t[3] += v[0] * v[2];
        t[4] += v[1] * v[2];
        t[5] += v[2] * v[2];
    }
    Some(crate::metrics::canonical_sign(eig_sym3(&t).vectors[0]))
}
