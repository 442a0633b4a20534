//! Small meshes built in code, shared by the test modules.

use glam::DVec3;
use tilekit::mesh::Mesh;

/// An axis-aligned cube [0, s]³ with outward triangles (12 triangles, 8 vertices).
pub fn cube(s: f64) -> Mesh {
    let p = |x: u32, y: u32, z: u32| DVec3::new(x as f64 * s, y as f64 * s, z as f64 * s);
    let positions = vec![
        p(0, 0, 0),
        p(1, 0, 0),
        p(1, 1, 0),
        p(0, 1, 0),
        p(0, 0, 1),
        p(1, 0, 1),
        p(1, 1, 1),
        p(0, 1, 1),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2], // bottom (z = 0), facing down
        [4, 5, 6],
        [4, 6, 7], // top
        [0, 1, 5],
        [0, 5, 4], // front (y = 0)
        [1, 2, 6],
        [1, 6, 5], // right (x = s)
        [2, 3, 7],
        [2, 7, 6], // back (y = s)
        [3, 0, 4],
        [3, 4, 7], // left (x = 0)
    ];
    Mesh::new(positions, triangles)
}
