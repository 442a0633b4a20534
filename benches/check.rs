//! Kit checks at kit scale: the assembly order of 512 pieces (an 8 × 8 × 8 grid of
//! 2 mm blocks, each face split 5 × 5, 300 triangles a piece, listed top layer first);
//! a stress case of 512 spheres in staggered layers, whose boxes overlap along many
//! vertical sweeps while the spheres never collide, so no ray test ends early; and the
//! per-piece checks on one block. Run: `cargo bench --bench check`.

use std::time::Instant;

use glam::DVec3;
use tilekit::check;
use tilekit::csg::Solid;
use tilekit::mesh::Mesh;

/// Box `min`..`min + size` with every face an `m` × `m` grid of squares (two triangles
/// each), welded, outward.
fn gridded_box(min: DVec3, size: f64, m: usize) -> Mesh {
    let mut mesh = Mesh::default();
    let mut index = std::collections::HashMap::new();
    let mut vertex = |mesh: &mut Mesh, p: DVec3| -> u32 {
        let key = (p * 1e6).round().as_i64vec3().to_array();
        *index.entry(key).or_insert_with(|| {
            mesh.positions.push(p);
            mesh.positions.len() as u32 - 1
        })
    };
    // Each face: a corner and two edge vectors whose cross product points outwards.
    let faces = [
        (DVec3::ZERO, DVec3::Y, DVec3::X),
        (DVec3::Z, DVec3::X, DVec3::Y),
        (DVec3::ZERO, DVec3::X, DVec3::Z),
        (DVec3::Y, DVec3::Z, DVec3::X),
        (DVec3::ZERO, DVec3::Z, DVec3::Y),
        (DVec3::X, DVec3::Y, DVec3::Z),
    ];
    let step = size / m as f64;
    for (corner, u, v) in faces {
        for i in 0..m {
            for j in 0..m {
                let at = |a: usize, b: usize| {
                    min + corner * size + u * (a as f64 * step) + v * (b as f64 * step)
                };
                let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]
                    .map(|p| vertex(&mut mesh, p));
                mesh.triangles.push([q[0], q[1], q[2]]);
                mesh.triangles.push([q[0], q[2], q[3]]);
            }
        }
    }
    mesh
}

fn main() {
    let n = 8;
    let pieces: Vec<Mesh> = (0..n * n * n)
        .map(|k| {
            let (x, y, z) = (k % n, (k / n) % n, n - 1 - k / (n * n));
            gridded_box(DVec3::new(x as f64, y as f64, z as f64) * 2.0, 2.0, 5)
        })
        .collect();
    let triangles: usize = pieces.iter().map(|m| m.triangles.len()).sum();
    let directions = [DVec3::NEG_Z, DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y];
    let start = Instant::now();
    let order = check::assembly_order(&pieces, &directions, 0.05).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    assert!(order.complete());
    println!(
        "assembly_order: {} pieces, {triangles} triangles, {} directions: {seconds:.3} s",
        pieces.len(),
        directions.len()
    );

    // Every other layer shifted by (1, 1): a sphere's box (±0.6) overlaps those of its
    // four diagonal neighbours in the layers above and below, the spheres do not.
    let ball = Solid::sphere(0.6, 20).to_mesh();
    let spheres: Vec<Mesh> = (0..n * n * n)
        .map(|k| {
            let (x, y, z) = (k % n, (k / n) % n, n - 1 - k / (n * n));
            let shift = if z % 2 == 1 { 1.0 } else { 0.0 };
            ball.translated(DVec3::new(
                2.0 * x as f64 + shift,
                2.0 * y as f64 + shift,
                2.0 * z as f64,
            ))
        })
        .collect();
    let start = Instant::now();
    let order = check::assembly_order(&spheres, &directions, 0.05).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    assert!(order.complete());
    println!(
        "assembly_order, staggered spheres: {} pieces, {} triangles each: {seconds:.3} s",
        spheres.len(),
        ball.triangles.len()
    );

    let piece = &pieces[0];
    let start = Instant::now();
    let solid = check::solid_check(piece, 1e-6);
    println!(
        "solid_check, one piece: {:.2} ms (passed: {})",
        start.elapsed().as_secs_f64() * 1e3,
        solid.passed()
    );
    let start = Instant::now();
    let thickness = check::wall_thickness(piece, 0.8, 2000).unwrap();
    println!(
        "wall_thickness, one piece, 2000 samples: {:.2} ms (min {:?})",
        start.elapsed().as_secs_f64() * 1e3,
        thickness.min_found
    );
    let start = Instant::now();
    let d = check::hausdorff(
        piece,
        &pieces[1].translated(DVec3::new(-2.0, 0.0, 0.0)),
        2000,
    )
    .unwrap();
    println!(
        "hausdorff, two pieces, 2000 samples: {:.2} ms (distance {d:.2e})",
        start.elapsed().as_secs_f64() * 1e3
    );
}
