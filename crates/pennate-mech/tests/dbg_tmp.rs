use pennate_mech::*;
use pennate_mesh::generate::{BoxBasis, land_ellipsoid};
fn run(counts: [usize;3], basis: BoxBasis, pressure: f64) {
    let g = land_ellipsoid(counts, basis);
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let problem = Problem { mesh: g.mesh.clone(), reference: g.coordinates.clone(),
        material: Material::Guccione(Guccione { c: 0.01, bf: 1.0, bt: 1.0, bfs: 1.0 }),
        fibres: FibreSource::Uniform { fibre: [1.0, 0.0, 0.0], sheet: [0.0, 1.0, 0.0] }, active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint { target: Target::Faces(faces("base")), displacement: [Some(0.0); 3] }],
        loads: vec![Load::Pressure { faces: faces("endocardium"), pressure }], quadrature: None, pressure_datum: None };
    let mut s = Solver::new(problem).unwrap();
    let r = s.solve(&SolverOptions { load_steps: 8, max_iterations: 25, ..Default::default() });
    match r { Ok(sol) => { let n = g.mesh.group("apex_endocardium").unwrap().nodes[0]; println!("{counts:?} {basis:?} p={pressure}: apex z {:.3} its {} cuts {}", sol.x[g.coordinates.dof(n, 2, pennate_mesh::ValueLabel::Value, 0).unwrap()], sol.history.len(), sol.cuts); }
      Err(e) => println!("{counts:?} {basis:?} p={pressure}: {e}") }
}
#[test]
fn dbg() {
    run([8,6,2], BoxBasis::QuadraticLagrange, 0.004);
    run([8,6,3], BoxBasis::QuadraticLagrange, 0.004);
    run([12,8,2], BoxBasis::QuadraticLagrange, 0.004);
}
