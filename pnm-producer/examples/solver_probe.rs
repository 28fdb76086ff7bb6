use std::time::Instant;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{MatMut, Side};
use pnm_producer::network::Network;
use pnm_producer::Scene;

fn main() {
    let dims: Vec<u32> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let mut scene = Scene::default();
    scene.lattice.particles = [dims[0], dims[1], dims[2]];
    let net = Network::build(&scene).unwrap();
    let n = net.node_count;
    let mut trip = Vec::new();
    for j in 0..n {
        let mut d = net.far_conductance[j];
        for k in net.neighbours(j) { d += net.adj_conductance[k]; let i = net.adj_node[k] as usize; if i > j { trip.push(Triplet::new(i, j, -net.adj_conductance[k])); } }
        trip.push(Triplet::new(j, j, d));
    }
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip).unwrap();
    let t0 = Instant::now();
    let sym = SymbolicLlt::try_new(a.symbolic(), Side::Lower).unwrap();
    println!("n={n} symbolic {:?}", t0.elapsed());
    let sc = faer::sparse::linalg::cholesky::factorize_symbolic_cholesky(a.symbolic(), Side::Lower, Default::default(), Default::default()).unwrap();
    let kind = match sc.raw() { faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Simplicial(_) => "simplicial", _ => "supernodal" };
    println!("nnz(L) = {} ({kind}), nnz/n = {:.1}", sc.len_val(), sc.len_val() as f64 / n as f64);
    for _ in 0..3 {
        let t0 = Instant::now();
        let llt = Llt::try_new_with_symbolic(sym.clone(), a.as_ref(), Side::Lower).unwrap();
        let tf = t0.elapsed();
        let mut b = vec![1.0; n];
        let t0 = Instant::now();
        for _ in 0..10 { llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut b, n, 1)); }
        println!("factor {:?} solve {:?}", tf, t0.elapsed() / 10);
    }
}
