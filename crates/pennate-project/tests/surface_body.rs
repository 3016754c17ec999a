//! A rigid `[[body]]` given as a 2-D EX surface mesh (bilinear Lagrange or
//! bicubic Hermite elements, as Zinc/CMGUI export a bone surface): the
//! elements are the master surface, outward along x_ξ1 × x_ξ2
//! (`flip_normals` reverses it). Checked against the analytic plane and
//! cylinder, against the same surface as an STL, through a rotation, and
//! for the refusals of bad surface meshes.

use std::path::Path;
use std::sync::Arc;

use pennate_io::stl::{StlEncoding, Triangle, write_stl};
use pennate_mech::Solver;
use pennate_mesh::{
    Basis, Basis1D, ElementFieldDef, ElementFieldTemplate, Field, Mesh, NodeFieldTemplate, Region,
    ValueLabel,
};
use pennate_project::problem::ProblemFile;

#[path = "common/shapes.rs"]
mod shapes;
use shapes::box_triangles;

/// A point and its derivatives ∂/∂u, ∂/∂v, ∂²/∂u∂v of a surface map.
type Jet = [[f64; 3]; 4];

/// A 2-D mesh of `counts` elements over the parameters [0, 1]², placed by
/// `map` (the point and its u, v and uv derivatives): bilinear Lagrange, or
/// bicubic Hermite with the nodal derivatives ∂x/∂ξ = h ∂x/∂u (unit scale
/// factors). Nodes 1.. along u fastest, elements 1.. likewise, each with
/// local nodes (0,0), (1,0), (0,1), (1,1) so that x_ξ1 × x_ξ2 = x_u × x_v.
fn surface_mesh(counts: [usize; 2], map: &dyn Fn(f64, f64) -> Jet, hermite: bool) -> Region {
    surface_mesh_turning(counts, map, hermite, &[])
}

/// [`surface_mesh`] with the elements of identifiers `turned` (bilinear
/// only) given their nodes with ξ1 and ξ2 swapped: x_ξ1 × x_ξ2 reversed.
fn surface_mesh_turning(
    counts: [usize; 2],
    map: &dyn Fn(f64, f64) -> Jet,
    hermite: bool,
    turned: &[u32],
) -> Region {
    let (nu, nv) = (counts[0] + 1, counts[1] + 1);
    let h = [1.0 / counts[0] as f64, 1.0 / counts[1] as f64];
    let mut mesh = Mesh::new(2);
    let mut field = Field::coordinates(3);
    let labels: &[ValueLabel] = if hermite {
        &[
            ValueLabel::Value,
            ValueLabel::D1,
            ValueLabel::D2,
            ValueLabel::D12,
        ]
    } else {
        &[ValueLabel::Value]
    };
    let nt = Arc::new(NodeFieldTemplate::uniform(3, labels));
    let scale = [1.0, h[0], h[1], h[0] * h[1]];
    for j in 0..nv {
        for i in 0..nu {
            let n = mesh.add_node((i + nu * j + 1) as u32).unwrap();
            field.define_node(n, nt.clone());
            let jet = map(i as f64 * h[0], j as f64 * h[1]);
            for (k, label) in labels.iter().enumerate() {
                for c in 0..3 {
                    field.set_node_value(n, c, *label, 0, jet[k][c] * scale[k]);
                }
            }
        }
    }
    let b1 = if hermite {
        Basis1D::CubicHermite
    } else {
        Basis1D::LinearLagrange
    };
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        b1, 2,
    ))));
    for ej in 0..counts[1] {
        for ei in 0..counts[0] {
            let node = |a: usize, b: usize| (ei + a) + nu * (ej + b);
            let id = (ei + counts[0] * ej + 1) as u32;
            let mut nodes = vec![node(0, 0), node(1, 0), node(0, 1), node(1, 1)];
            if turned.contains(&id) {
                nodes.swap(1, 2);
            }
            let e = mesh.add_element(id, nodes).unwrap();
            field
                .define_element(&mesh, e, ElementFieldDef::uniform(eft.clone(), 3))
                .unwrap();
        }
    }
    Region {
        path: "/".into(),
        mesh,
        fields: vec![field],
        datapoints: None,
    }
}

/// The plane square [lo, hi]² at height z (u along x, v along y: normal +z),
/// or with u and v swapped (normal −z).
fn plane_map(lo: f64, hi: f64, z: f64, swapped: bool) -> impl Fn(f64, f64) -> Jet {
    move |u, v| {
        let (a, b) = if swapped { (v, u) } else { (u, v) };
        let d = hi - lo;
        let (du, dv) = if swapped {
            ([0.0, d, 0.0], [d, 0.0, 0.0])
        } else {
            ([d, 0.0, 0.0], [0.0, d, 0.0])
        };
        [[lo + d * a, lo + d * b, z], du, dv, [0.0; 3]]
    }
}

/// The cylinder of radius r about the x axis through (·, 0, zc): u along x
/// over [x0, x1], v the angle θ from θ0 to θ1 (measured from +z towards
/// +y), so that x_u × x_v points out of the cylinder.
fn cylinder_map(r: f64, zc: f64, x: [f64; 2], theta: [f64; 2]) -> impl Fn(f64, f64) -> Jet {
    move |u, v| {
        let (lx, lt) = (x[1] - x[0], theta[1] - theta[0]);
        let (s, c) = (theta[0] + lt * v).sin_cos();
        [
            [x[0] + lx * u, r * s, zc + r * c],
            [lx, 0.0, 0.0],
            [0.0, lt * r * c, -lt * r * s],
            [0.0; 3],
        ]
    }
}

/// The unit block (2 × 2 × 1 trilinear) on symmetry planes x0, y0, its top
/// held, pressed by `master` (a rigid `[[body]]` named "bone" and its keys,
/// or an analytic pair's keys with `analytic`).
fn block(master: &str, analytic: bool, size: [f64; 3], origin: [f64; 3]) -> String {
    let pair = if analytic {
        master.to_string()
    } else {
        format!(
            "{master}\n[[contact]]\nname = \"floor\"\nface = \"block.z0\"\nsurface = \"body\"\nmaster_body = \"bone\"\npenalty = 1.0\ntolerance = 1e-9\n"
        )
    };
    format!(
        r#"
[[body]]
name = "block"
offset = {origin:?}
[body.mesh]
generator = "box"
size = {size:?}
elements = [2, 2, 1]
basis = "linear-lagrange"
{pair}
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "block.x0"
fix = ["x"]
[[boundary]]
face = "block.y0"
fix = ["y"]
[[boundary]]
face = "block.z1"
fix = ["z"]
[solver]
load_steps = 2
"#
    )
}

/// Solves `text` in `dir`: the unknowns and the first pair's force (N) and
/// largest penetration (mm).
fn solve(text: &str, dir: &Path) -> (Vec<f64>, [f64; 3], f64) {
    let file = ProblemFile::parse(text).unwrap();
    let (built, _) = file.build(dir).unwrap();
    let mut s = Solver::new(built.problem).unwrap();
    for pair in built.contacts {
        s.add_contact(pair).unwrap();
    }
    let sol = s.solve(&built.options).unwrap();
    let r = &s.contact_report(&sol)[0];
    (sol.x, r.force, r.max_penetration)
}

/// A rigid body of the 2-D mesh file `file` with `extra` keys.
fn surface_body(file: &str, extra: &str) -> String {
    format!(
        "[[body]]\nname = \"bone\"\nrigid = true\nmotion = [0.0, 0.0, 0.2]\n{extra}\n[body.mesh]\nfile = \"{file}\"\n"
    )
}

fn write_ex(dir: &Path, name: &str, region: &Region) {
    pennate_io::ex::write_region(&dir.join(name), region).unwrap();
}

/// The plane z = 0 lifts the unit block by 0.2 mm (λ = 0.8, force
/// 2c₁(λ⁻² − λ) on the floor): as the analytic plane, as an STL slab, as
/// a 3 × 3 bilinear 2-D mesh (normal +z along ξ1 × ξ2), and as the same
/// mesh with ξ1 and ξ2 swapped (normal −z) and `flip_normals = true` —
/// every unknown of the 2-D mesh bodies within 1e-12 mm of the analytic
/// plane's, the forces within 1e-12 relative of it and of the closed form
/// to 1e-7 (the flat faces make the gaps equal to round-off).
#[test]
fn a_plane_given_as_a_2d_mesh_lifts_the_block_as_the_analytic_plane() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_ex(
        d,
        "plane.exf",
        &surface_mesh([3, 3], &plane_map(-1.0, 2.0, 0.0, false), false),
    );
    write_ex(
        d,
        "turned.exf",
        &surface_mesh([3, 3], &plane_map(-1.0, 2.0, 0.0, true), false),
    );
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    write_stl(&d.join("slab.stl"), "slab", &slab, StlEncoding::Ascii).unwrap();
    let analytic = "[[contact]]\nname = \"floor\"\nface = \"block.z0\"\nsurface = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\nmotion = [0.0, 0.0, 0.2]\npenalty = 1.0\ntolerance = 1e-9\n";
    let (size, origin) = ([1.0; 3], [0.0; 3]);
    let (x0, f0, _) = solve(&block(analytic, true, size, origin), d);
    let exact = 2.0 * 0.01 * (0.8f64.powi(-2) - 0.8);
    assert!((f0[2] - exact).abs() < 1e-7 * exact, "{f0:?}");
    let stl =
        "[[body]]\nname = \"bone\"\nrigid = true\nstl = \"slab.stl\"\nmotion = [0.0, 0.0, 0.2]\n";
    for (what, master) in [
        ("2-D mesh", surface_body("plane.exf", "")),
        (
            "flipped 2-D mesh",
            surface_body("turned.exf", "flip_normals = true"),
        ),
        ("STL", stl.to_string()),
    ] {
        let (x, f, _) = solve(&block(&master, false, size, origin), d);
        let off = x0
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-12, "{what}: {off:e}");
        assert!((f[2] - f0[2]).abs() < 1e-12 * f0[2], "{what}: {f:?} {f0:?}");
    }
}

/// The slab [−1, 2]² × [−1, 0] as a closed 2-D mesh (its six sides, 3 × 3
/// bilinear elements each, outward) lifts the block as the same slab as an
/// STL (12 triangles) — to round-off, the faces being flat — and a closed
/// mesh whose normals point in is refused naming `flip_normals`.
#[test]
fn a_closed_2d_mesh_and_the_same_stl_press_alike_and_inside_out_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let closed = box_surface([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0], 3, false);
    write_ex(d, "closed.exf", &closed);
    write_ex(
        d,
        "inside_out.exf",
        &box_surface([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0], 3, true),
    );
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    write_stl(&d.join("slab.stl"), "slab", &slab, StlEncoding::Ascii).unwrap();
    let (size, origin) = ([1.0; 3], [0.0; 3]);
    let stl =
        "[[body]]\nname = \"bone\"\nrigid = true\nstl = \"slab.stl\"\nmotion = [0.0, 0.0, 0.2]\n";
    let (xs, fs, ps) = solve(&block(stl, false, size, origin), d);
    let (xm, fm, pm) = solve(
        &block(&surface_body("closed.exf", ""), false, size, origin),
        d,
    );
    let off = xs
        .iter()
        .zip(&xm)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(off < 1e-12, "{off:e}");
    assert!((fs[2] - fm[2]).abs() < 1e-12 * fs[2], "{fs:?} {fm:?}");
    assert!((ps - pm).abs() < 1e-12, "{ps} {pm}");
    // the inside-out one: refused, and accepted once flipped
    let text = block(&surface_body("inside_out.exf", ""), false, size, origin);
    let err = format!(
        "{:#}",
        ProblemFile::parse(&text).unwrap().build(d).err().unwrap()
    );
    assert!(
        err.contains("body[1].mesh")
            && err.contains("'bone'")
            && err.contains("flip_normals = true"),
        "{err}"
    );
    let flipped = block(
        &surface_body("inside_out.exf", "flip_normals = true"),
        false,
        size,
        origin,
    );
    let (_, ff, _) = solve(&flipped, d);
    assert!((ff[2] - fs[2]).abs() < 1e-12 * fs[2]);
}

/// The six sides of the box [lo, hi], `n` × `n` bilinear elements each,
/// normals out (or in with `inward`), as one 2-D mesh with shared nodes.
fn box_surface(lo: [f64; 3], hi: [f64; 3], n: usize, inward: bool) -> Region {
    // each side as (origin corner, u edge, v edge) with u × v outward
    let e = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let sides: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        (lo, [0.0, e[1], 0.0], [e[0], 0.0, 0.0]), // z = lo, normal −z
        ([lo[0], lo[1], hi[2]], [e[0], 0.0, 0.0], [0.0, e[1], 0.0]), // z = hi, +z
        (lo, [e[0], 0.0, 0.0], [0.0, 0.0, e[2]]), // y = lo, −y
        ([lo[0], hi[1], lo[2]], [0.0, 0.0, e[2]], [e[0], 0.0, 0.0]), // y = hi, +y
        (lo, [0.0, 0.0, e[2]], [0.0, e[1], 0.0]), // x = lo, −x
        ([hi[0], lo[1], lo[2]], [0.0, e[1], 0.0], [0.0, 0.0, e[2]]), // x = hi, +x
    ];
    let mut mesh = Mesh::new(2);
    let mut field = Field::coordinates(3);
    let nt = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        2,
    ))));
    let mut index: std::collections::HashMap<[i64; 3], usize> = Default::default();
    let mut node_at = |mesh: &mut Mesh, field: &mut Field, p: [f64; 3]| {
        let key = p.map(|c| (c * 1e6).round() as i64);
        *index.entry(key).or_insert_with(|| {
            let id = mesh.node_count() as u32 + 1;
            let k = mesh.add_node(id).unwrap();
            field.define_node(k, nt.clone());
            for c in 0..3 {
                field.set_node_value(k, c, ValueLabel::Value, 0, p[c]);
            }
            k
        })
    };
    for (o, u, v) in sides {
        for j in 0..n {
            for i in 0..n {
                let at = |a: usize, b: usize| {
                    let (s, t) = ((i + a) as f64 / n as f64, (j + b) as f64 / n as f64);
                    [0, 1, 2].map(|c| o[c] + s * u[c] + t * v[c])
                };
                let mut corners: Vec<usize> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|&(a, b)| node_at(&mut mesh, &mut field, at(a, b)))
                    .collect();
                if inward {
                    corners.swap(1, 2); // ξ1 ↔ ξ2
                }
                let id = mesh.element_count() as u32 + 1;
                let el = mesh.add_element(id, corners).unwrap();
                field
                    .define_element(&mesh, el, ElementFieldDef::uniform(eft.clone(), 3))
                    .unwrap();
            }
        }
    }
    Region {
        path: "/".into(),
        mesh,
        fields: vec![field],
        datapoints: None,
    }
}

/// The cylinder R = 2 mm about x (top line at z = 0) as a bicubic Hermite
/// 2-D mesh, 2 × 8 elements over x ∈ [−1, 2], θ ∈ [−60°, 60°].
fn hermite_cylinder() -> Region {
    let third = std::f64::consts::FRAC_PI_3;
    surface_mesh(
        [2, 8],
        &cylinder_map(2.0, -2.0, [-1.0, 2.0], [-third, third]),
        true,
    )
}

/// The problem of the block (1 × 0.5 × 1 mm, its y0 face on the cylinder's
/// symmetry plane) indented 0.05 mm by the cylinder: `master` a rigid body
/// named "bone" or, `analytic`, the pair's keys.
fn indented(master: &str, analytic: bool) -> String {
    // the augmented Lagrangian's gap tolerance 1e-6 mm: at 1e-9 the Uzawa
    // updates of the curved contact do not settle in 25 (the known
    // over-constraint of Gauss-point enforcement at the patch's edge)
    block(master, analytic, [1.0, 0.5, 1.0], [0.0, 0.0, 0.0])
        .replace("motion = [0.0, 0.0, 0.2]", "motion = [0.0, 0.0, 0.05]")
        .replace("tolerance = 1e-9", "tolerance = 1e-6")
}

const ANALYTIC_CYLINDER: &str = "[[contact]]\nname = \"floor\"\nface = \"block.z0\"\nsurface = \"cylinder\"\npoint = [0.0, 0.0, -2.0]\naxis = [1.0, 0.0, 0.0]\nradius = 2.0\nmotion = [0.0, 0.0, 0.05]\npenalty = 1.0\ntolerance = 1e-9\n";

/// The Hermite cylinder as a rigid 2-D mesh body indents the block as the
/// analytic cylinder does: force within 1e-3 relative (the bicubic Hermite
/// circle's interpolation error at 15° per element, a few 1e-5 mm in
/// radius, is what is left). The penetrations are printed, not compared:
/// under the augmented Lagrangian's 1e-6 mm gap tolerance both are below
/// it, so a comparison could not fail.
#[test]
fn a_hermite_cylinder_given_as_a_2d_mesh_indents_the_block_as_the_analytic_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_ex(d, "cylinder.exf", &hermite_cylinder());
    let (_, fa, pa) = solve(&indented(ANALYTIC_CYLINDER, true), d);
    let (_, fm, pm) = solve(&indented(&surface_body("cylinder.exf", ""), false), d);
    let rel = (fm[2] - fa[2]).abs() / fa[2];
    eprintln!("analytic {fa:?} {pa:e}; 2-D mesh {fm:?} {pm:e}; relative {rel:.3e}");
    assert!(fa[2] > 1e-4, "the block is pressed: {fa:?}");
    assert!(rel < 1e-3, "{rel:e}");
}

/// The same Hermite cylinder as an STL of its own points (m × m cells per
/// element, closed below by a skirt far from the contact) converges to the
/// 2-D mesh's force as m grows (m = 2, 4, 8); the errors are printed and
/// must fall by at least 2.5 at each halving of the cells (measured:
/// 8.1e-2, 2.7e-2, 5.4e-4, ratios 3.0 and 50), the last below 2 %.
#[test]
fn the_hermite_cylinder_as_a_refined_stl_converges_to_the_2d_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cylinder = hermite_cylinder();
    write_ex(d, "cylinder.exf", &cylinder);
    let (_, fm, _) = solve(&indented(&surface_body("cylinder.exf", ""), false), d);
    let mut errors = Vec::new();
    for m in [2, 4, 8] {
        let t = sampled_stl(&cylinder, [2, 8], m, -3.0);
        write_stl(&d.join("cylinder.stl"), "cylinder", &t, StlEncoding::Binary).unwrap();
        let stl = "[[body]]\nname = \"bone\"\nrigid = true\nstl = \"cylinder.stl\"\nmotion = [0.0, 0.0, 0.05]\n";
        let (_, fs, _) = solve(&indented(stl, false), d);
        errors.push((fs[2] - fm[2]).abs() / fm[2]);
    }
    let shown: Vec<String> = errors.iter().map(|e| format!("{e:.3e}")).collect();
    eprintln!("STL against the 2-D mesh, m = 2, 4, 8: {shown:?}");
    for k in 0..2 {
        assert!(errors[k] >= 2.5 * errors[k + 1], "{errors:?}");
    }
    assert!(errors[2] < 2e-2, "{errors:?}");
}

/// A closed triangle surface through the points of the 2-D mesh `surface`
/// (`counts` elements, u along x fastest; `m` × `m` cells per element) and
/// a skirt dropped to z = `zb` with a flat bottom, outward. Each point is
/// evaluated once and the skirt reuses canonical x and y so that every
/// edge welds exactly.
fn sampled_stl(surface: &Region, counts: [usize; 2], m: usize, zb: f64) -> Vec<Triangle> {
    let (nu, nv) = (counts[0] * m + 1, counts[1] * m + 1);
    let field = &surface.fields[0];
    let at = |i: usize, j: usize| {
        let (ei, a) = (
            (i / m).min(counts[0] - 1),
            i - (i / m).min(counts[0] - 1) * m,
        );
        let (ej, b) = (
            (j / m).min(counts[1] - 1),
            j - (j / m).min(counts[1] - 1) * m,
        );
        let xi = [a as f64 / m as f64, b as f64 / m as f64];
        let v = field.evaluate(ei + counts[0] * ej, &xi, 0).unwrap().value;
        [v[0], v[1], v[2]]
    };
    let p: Vec<Vec<[f64; 3]>> = (0..nu)
        .map(|i| (0..nv).map(|j| at(i, j)).collect())
        .collect();
    let xs: Vec<f64> = (0..nu).map(|i| p[i][0][0]).collect();
    let ys: Vec<f64> = (0..nv).map(|j| p[0][j][1]).collect();
    let q = |i: usize, j: usize| [xs[i], ys[j], zb];
    let mut t = Vec::new();
    let mut quad = |a: [f64; 3], b: [f64; 3], c: [f64; 3], e: [f64; 3]| {
        t.push([a, b, c]);
        t.push([a, c, e]);
    };
    for i in 0..nu - 1 {
        for j in 0..nv - 1 {
            quad(p[i][j], p[i + 1][j], p[i + 1][j + 1], p[i][j + 1]);
            quad(q(i, j), q(i, j + 1), q(i + 1, j + 1), q(i + 1, j));
        }
    }
    let (il, jl) = (nu - 1, nv - 1);
    for i in 0..il {
        quad(p[i][0], q(i, 0), q(i + 1, 0), p[i + 1][0]);
        quad(p[i][jl], p[i + 1][jl], q(i + 1, jl), q(i, jl));
    }
    for j in 0..jl {
        quad(p[0][j], p[0][j + 1], q(0, j + 1), q(0, j));
        quad(p[il][j], q(il, j), q(il, j + 1), p[il][j + 1]);
    }
    t
}

/// The refusal of `text` built in `dir`, with its causes.
fn refusal(text: &str, dir: &Path) -> String {
    match ProblemFile::parse(text).unwrap().build(dir) {
        Ok(_) => panic!("accepted"),
        Err(e) => format!("{e:#}"),
    }
}

/// Bad 2-D surface meshes are refused before any solve, naming the key,
/// the body and the element (or node): an element turned against its
/// neighbours, a non-finite node, a 1-D mesh, `flip_normals` on a
/// volume mesh, on an STL and on a deformable body, `master_faces` on a
/// surface mesh.
#[test]
fn bad_surface_meshes_are_refused_naming_the_key_the_body_and_the_element() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // element 5 (the middle one of 3 × 3) with ξ1 and ξ2 swapped
    let plane = plane_map(-1.0, 2.0, 0.0, false);
    write_ex(
        d,
        "turned.exf",
        &surface_mesh_turning([3, 3], &plane, false, &[5]),
    );
    // the writer refuses non-finite values, so node 6's z is made `nan` in
    // the text (as a hand-edited or foreign export would have it)
    write_ex(d, "nan.exf", &surface_mesh([3, 3], &plane, false));
    let text = std::fs::read_to_string(d.join("nan.exf")).unwrap();
    let at = text.find("Node: 6\n").unwrap() + "Node: 6\n".len();
    let mut lines: Vec<String> = text[at..].lines().map(str::to_string).collect();
    lines[2] = "  nan".into();
    std::fs::write(
        d.join("nan.exf"),
        format!("{}{}\n", &text[..at], lines.join("\n")),
    )
    .unwrap();
    write_ex(d, "line.exf", &line_mesh());
    write_ex(
        d,
        "plane.exf",
        &surface_mesh([3, 3], &plane_map(-1.0, 2.0, 0.0, false), false),
    );
    let slab = box_triangles([-1.0, -1.0, -1.0], [2.0, 2.0, 0.0]);
    write_stl(&d.join("slab.stl"), "slab", &slab, StlEncoding::Ascii).unwrap();
    let (size, origin) = ([1.0; 3], [0.0; 3]);
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            block(&surface_body("turned.exf", ""), false, size, origin),
            vec!["body[1].mesh", "'bone'", "element 5", "oriented against"],
        ),
        (
            block(&surface_body("nan.exf", ""), false, size, origin),
            // the EX reader refuses it first, naming the file, line and node
            vec!["body[1].mesh", "'bone'", "nan.exf:", "node 6", "nan"],
        ),
        (
            block(&surface_body("line.exf", ""), false, size, origin),
            vec!["body[1].mesh", "'bone'", "1-D elements"],
        ),
        (
            block(
                "[[body]]\nname = \"bone\"\nrigid = true\nflip_normals = true\n[body.mesh]\ngenerator = \"box\"\nsize = [3.0, 3.0, 1.0]\nelements = [1, 1, 1]\nbasis = \"linear-lagrange\"\n",
                false,
                size,
                origin,
            ),
            vec!["body[1].flip_normals", "'bone'", "volume mesh"],
        ),
        (
            block(
                "[[body]]\nname = \"bone\"\nrigid = true\nstl = \"slab.stl\"\nflip_normals = true\n",
                false,
                size,
                origin,
            ),
            vec!["body[1].flip_normals", "'bone'", "STL"],
        ),
        (
            block(&surface_body("plane.exf", ""), false, size, origin).replace(
                "name = \"block\"\n",
                "name = \"block\"\nflip_normals = false\n",
            ),
            vec!["body[0].flip_normals", "'block'", "deformable"],
        ),
        (
            block(&surface_body("plane.exf", ""), false, size, origin).replace(
                "master_body = \"bone\"\n",
                "master_body = \"bone\"\nmaster_faces = \"x0\"\n",
            ),
            vec!["master_faces", "'bone'", "2-D surface mesh"],
        ),
    ];
    for (text, words) in cases {
        let err = refusal(&text, d);
        for w in words {
            assert!(err.contains(w), "`{w}` not in: {err}");
        }
    }
}

/// A 1-D mesh of two linear line elements (not a surface).
fn line_mesh() -> Region {
    let mut mesh = Mesh::new(1);
    let mut field = Field::coordinates(3);
    let nt = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    for k in 0..3 {
        let n = mesh.add_node(k + 1).unwrap();
        field.define_node(n, nt.clone());
        field.set_node_value(n, 0, ValueLabel::Value, 0, k as f64);
    }
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        1,
    ))));
    for k in 0..2 {
        let e = mesh.add_element(k as u32 + 1, vec![k, k + 1]).unwrap();
        field
            .define_element(&mesh, e, ElementFieldDef::uniform(eft.clone(), 3))
            .unwrap();
    }
    Region {
        path: "/".into(),
        mesh,
        fields: vec![field],
        datapoints: None,
    }
}

/// The Hermite cylinder body turned 10° about its own axis (x through
/// (·, 0, −2)) and lifted: its moved geometry (`moved_region`, what `solve`
/// writes as `deformed.bone.exf`/`.vtu`) is the closed-form rotation of the
/// reference at interior ξ of every element (1e-12 mm), at loads 1 and
/// 0.5; the block is indented as by the unturned cylinder to the Hermite
/// circle's interpolation error (1e-3 relative), and the same turn about
/// the origin (2 mm off the axis) moves the force by more than 1 %.
#[test]
fn a_turned_2d_mesh_body_moves_in_closed_form_and_presses_as_unturned_about_its_axis() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cylinder = hermite_cylinder();
    write_ex(d, "cylinder.exf", &cylinder);
    let turn = |centre: &str| format!("rotation_deg = [10.0, 0.0, 0.0]\ncentre = {centre}");
    let own = turn("[0.0, 0.0, -2.0]");
    let text = indented(&surface_body("cylinder.exf", &own), false);
    let (built, _) = ProblemFile::parse(&text).unwrap().build(d).unwrap();
    let bone = &built.rigid_bodies[0];
    for load in [1.0, 0.5] {
        let moved = bone.moved_region(load).unwrap();
        let (s, c) = (10f64 * load).to_radians().sin_cos();
        for e in 0..cylinder.mesh.element_count() {
            for xi in [[0.3, 0.6], [0.9, 0.1]] {
                let p = cylinder.fields[0].evaluate(e, &xi, 0).unwrap().value;
                let q = moved.fields[0].evaluate(e, &xi, 0).unwrap().value;
                // about x through (·, 0, −2), then lifted by load · 0.05
                let (y, z) = (p[1], p[2] + 2.0);
                let want = [p[0], c * y - s * z, s * y + c * z - 2.0 + 0.05 * load];
                for k in 0..3 {
                    assert!((q[k] - want[k]).abs() < 1e-12, "{e} {xi:?}: {q:?} {want:?}");
                }
            }
        }
    }
    let (_, f0, _) = solve(&indented(&surface_body("cylinder.exf", ""), false), d);
    let (_, f1, _) = solve(&text, d);
    let origin = turn("[0.0, 0.0, 0.0]");
    let (_, f2, _) = solve(&indented(&surface_body("cylinder.exf", &origin), false), d);
    let (own_err, off_err) = ((f1[2] - f0[2]).abs() / f0[2], (f2[2] - f0[2]).abs() / f0[2]);
    eprintln!("turned about its axis {own_err:.3e}, about the origin {off_err:.3e}");
    assert!(own_err < 1e-3, "{own_err:e}");
    assert!(off_err > 1e-2, "{off_err:e}");
}

/// A surface mesh made in code (not read from EX, whose reader refuses
/// non-finite values itself) with a non-finite node is refused by the
/// master's own check naming the node and an element of it; a 1-D mesh
/// and a turned element likewise, at the library level.
#[test]
fn the_surface_master_itself_refuses_non_finite_nodes_naming_node_and_element() {
    use pennate_mech::MeshSurface;
    let plane = plane_map(-1.0, 2.0, 0.0, false);
    let mut nan = surface_mesh([3, 3], &plane, false);
    let node = nan.mesh.node_index(6).unwrap();
    nan.fields[0].set_node_value(node, 2, ValueLabel::Value, 0, f64::NAN);
    let err = MeshSurface::of_surface_mesh(&nan.mesh, &nan.fields[0], false).unwrap_err();
    assert!(
        err.contains("node 6") && err.contains("element 1") && err.contains("non-finite"),
        "{err}"
    );
    let line = line_mesh();
    let err = MeshSurface::of_surface_mesh(&line.mesh, &line.fields[0], false).unwrap_err();
    assert!(err.contains("1-D"), "{err}");
    let turned = surface_mesh_turning([3, 3], &plane, false, &[1]);
    let err = MeshSurface::of_surface_mesh(&turned.mesh, &turned.fields[0], true).unwrap_err();
    assert!(err.contains("element 1 is oriented against"), "{err}");
    let good = surface_mesh([3, 3], &plane, false);
    let ok = MeshSurface::of_surface_mesh(&good.mesh, &good.fields[0], false).unwrap();
    assert_eq!(ok.face_count(), 9);
    // +z outward: a point 0.3 above is 0.3 apart, below −0.3 (penetrating)
    assert!((ok.gap([0.5, 0.5, 0.3]).gap - 0.3).abs() < 1e-14);
    let flipped = MeshSurface::of_surface_mesh(&good.mesh, &good.fields[0], true).unwrap();
    assert!((flipped.gap([0.5, 0.5, 0.3]).gap + 0.3).abs() < 1e-14);
}

/// A bilinear 2-D mesh of the elements `corners` (per element its four
/// corner points in local order (0,0), (1,0), (0,1), (1,1)), nodes welded
/// where points coincide exactly, elements numbered 1.. .
fn quads(corners: &[[[f64; 3]; 4]]) -> Region {
    let mut mesh = Mesh::new(2);
    let mut field = Field::coordinates(3);
    let nt = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        2,
    ))));
    let mut points: Vec<[f64; 3]> = Vec::new();
    for (k, quad) in corners.iter().enumerate() {
        let mut nodes = Vec::new();
        for p in quad {
            let n = match points.iter().position(|q| q == p) {
                Some(n) => n,
                None => {
                    let n = mesh.add_node(points.len() as u32 + 1).unwrap();
                    field.define_node(n, nt.clone());
                    for c in 0..3 {
                        field.set_node_value(n, c, ValueLabel::Value, 0, p[c]);
                    }
                    points.push(*p);
                    n
                }
            };
            nodes.push(n);
        }
        let e = mesh.add_element(k as u32 + 1, nodes).unwrap();
        field
            .define_element(&mesh, e, ElementFieldDef::uniform(eft.clone(), 3))
            .unwrap();
    }
    Region {
        path: "/".into(),
        mesh,
        fields: vec![field],
        datapoints: None,
    }
}

/// The six faces of the cube [o, o + a]³ with x_ξ1 × x_ξ2 outward (or
/// inward, `inside_out`), as corner quadruples for [`quads`].
fn cube_faces(o: [f64; 3], a: f64, inside_out: bool) -> Vec<[[f64; 3]; 4]> {
    let c = |i: u8, j: u8, k: u8| {
        [
            o[0] + a * i as f64,
            o[1] + a * j as f64,
            o[2] + a * k as f64,
        ]
    };
    // per face its corners (0,0), (1,0), (0,1), (1,1): z0 (ξ1 y, ξ2 x: −z),
    // z1 (x, y), y0 (x, z: −y), y1 (z, x), x0 (z, y: −x), x1 (y, z)
    let mut faces = vec![
        [c(0, 0, 0), c(0, 1, 0), c(1, 0, 0), c(1, 1, 0)],
        [c(0, 0, 1), c(1, 0, 1), c(0, 1, 1), c(1, 1, 1)],
        [c(0, 0, 0), c(1, 0, 0), c(0, 0, 1), c(1, 0, 1)],
        [c(0, 1, 0), c(0, 1, 1), c(1, 1, 0), c(1, 1, 1)],
        [c(0, 0, 0), c(0, 0, 1), c(0, 1, 0), c(0, 1, 1)],
        [c(1, 0, 0), c(1, 1, 0), c(1, 0, 1), c(1, 1, 1)],
    ];
    if inside_out {
        for f in &mut faces {
            f.swap(1, 2);
        }
    }
    faces
}

/// An element with a collapsed edge (corners (0,1) and (1,1) on one node,
/// as at a Zinc bone's pole, where x_ξ1 × x_ξ2 = 0 and a projected point
/// would get a NaN normal and gap) is refused naming the element and the
/// fix, though its centre has a normal.
#[test]
fn a_surface_element_with_a_collapsed_edge_is_refused_naming_it() {
    use pennate_mech::MeshSurface;
    let (p, q, r) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let mesh = quads(&[
        [
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [3.0, 1.0, 0.0],
        ],
        [p, q, r, r],
    ]);
    let err = MeshSurface::of_surface_mesh(&mesh.mesh, &mesh.fields[0], false).unwrap_err();
    assert!(
        err.contains("element 2 has a collapsed edge")
            && err.contains("split the pole")
            && err.contains("STL"),
        "{err}"
    );
}

/// Closedness and orientation are judged per connected piece: two closed
/// cubes (a tibia and a fibula in one file) pass when both point out, and
/// when the smaller is inside out — its enclosed volume negative though
/// the sum is positive — it is refused naming its lowest element (7).
#[test]
fn an_inside_out_closed_piece_is_refused_though_the_summed_volume_is_positive() {
    use pennate_mech::MeshSurface;
    let big = cube_faces([0.0; 3], 1.0, false);
    let both_out = quads(&[big.clone(), cube_faces([3.0, 0.0, 0.0], 0.5, false)].concat());
    MeshSurface::of_surface_mesh(&both_out.mesh, &both_out.fields[0], false).unwrap();
    let one_in = quads(&[big, cube_faces([3.0, 0.0, 0.0], 0.5, true)].concat());
    let err = MeshSurface::of_surface_mesh(&one_in.mesh, &one_in.fields[0], false).unwrap_err();
    assert!(
        err.contains("closed piece of the surface with element 7 (6 elements)")
            && err.contains("point")
            && err.contains("-1.2500e-1 mm³"),
        "{err}"
    );
}

/// The orientation refusal names an element of the smaller side that has a
/// neighbour on the other side, and that neighbour: elements 1, 2, 4, 5 of
/// 3 × 3 turned, element 1 touches only turned ones, so element 2 and its
/// neighbour 3 are named; the message gives the Hermite-safe fix.
#[test]
fn the_orientation_refusal_names_an_element_against_a_real_neighbour() {
    use pennate_mech::MeshSurface;
    let plane = plane_map(-1.0, 2.0, 0.0, false);
    let turned = surface_mesh_turning([3, 3], &plane, false, &[1, 2, 4, 5]);
    let err = MeshSurface::of_surface_mesh(&turned.mesh, &turned.fields[0], false).unwrap_err();
    assert!(
        err.contains("element 2 is oriented against its neighbour element 3")
            && err.contains("(4 of the 9 elements")
            && err.contains("d/ds1 and d/ds2")
            && err.contains("flip_normals"),
        "{err}"
    );
}
