//! Load-stage validation: each defect class is refused with a message naming it, its
//! count and a location; `--repair` fixes what it promises to and says so.

use glam::DVec3;
use tilekit::mesh::{DefectKind, LoadError, LoadOptions, Mesh, model_from_mesh};

use crate::common::cube;

fn defects_of(mesh: Mesh) -> (Vec<DefectKind>, String) {
    match model_from_mesh(mesh, &LoadOptions::default()) {
        Ok(_) => panic!("invalid mesh accepted"),
        Err(error) => (
            error.defects().iter().map(|d| d.kind).collect(),
            error.to_string(),
        ),
    }
}

fn repaired(mesh: Mesh) -> tilekit::mesh::Model {
    let options = LoadOptions {
        repair: true,
        ..Default::default()
    };
    model_from_mesh(mesh, &options).expect("repair should make it valid")
}

#[test]
fn cube_is_valid_with_exact_volume_and_area() {
    let model = model_from_mesh(cube(2.0), &LoadOptions::default()).unwrap();
    assert_eq!(model.bodies.len(), 1);
    assert!((model.volume() - 8.0).abs() < 1e-12);
    assert!((model.area() - 24.0).abs() < 1e-12);
    assert!(model.repairs.is_empty());
}

#[test]
fn empty_mesh_is_refused() {
    let error = model_from_mesh(Mesh::default(), &LoadOptions::default()).unwrap_err();
    assert!(matches!(error, LoadError::Empty));
    assert!(error.to_string().contains("no triangles"));
}

#[test]
fn hole_is_named_with_count_and_location() {
    let mut mesh = cube(1.0);
    mesh.triangles.remove(2); // one top triangle
    let (kinds, message) = defects_of(mesh);
    assert_eq!(kinds, vec![DefectKind::BoundaryEdge]);
    assert!(
        message.contains("3 boundary edges (holes), first at ("),
        "{message}"
    );
}

#[test]
fn hole_is_filled_by_repair() {
    let mut mesh = cube(1.0);
    mesh.triangles.truncate(10); // both left triangles: a square hole
    let model = repaired(mesh);
    assert!((model.volume() - 1.0).abs() < 1e-12);
    assert!(
        model.repairs.iter().any(|r| r.contains("filled 1 holes")),
        "{:?}",
        model.repairs
    );
}

#[test]
fn non_manifold_edge_is_named() {
    let mut mesh = cube(1.0);
    // A fin sharing the bottom-front edge 0–1.
    mesh.positions.push(DVec3::new(0.5, -1.0, -1.0));
    mesh.triangles.push([0, 1, 8]);
    mesh.triangles.push([1, 0, 8]);
    let (kinds, message) = defects_of(mesh);
    assert!(kinds.contains(&DefectKind::NonManifoldEdge), "{kinds:?}");
    assert!(message.contains("non-manifold edge"), "{message}");
}

#[test]
fn flipped_face_is_named_and_repaired() {
    let mut mesh = cube(1.0);
    mesh.triangles[4].swap(1, 2);
    let (kinds, message) = defects_of(mesh.clone());
    assert_eq!(kinds, vec![DefectKind::FlippedTriangle]);
    assert!(message.contains("1 flipped triangle"), "{message}");
    let model = repaired(mesh);
    assert!((model.volume() - 1.0).abs() < 1e-12);
    assert!(
        model
            .repairs
            .iter()
            .any(|r| r.contains("flipped 1 triangles"))
    );
}

#[test]
fn inside_out_solid_is_named_and_repaired() {
    let mut mesh = cube(1.0);
    for t in &mut mesh.triangles {
        t.swap(1, 2);
    }
    let (kinds, message) = defects_of(mesh.clone());
    assert_eq!(kinds, vec![DefectKind::InsideOutBody]);
    assert!(message.contains("inside-out"), "{message}");
    let model = repaired(mesh);
    assert!((model.volume() - 1.0).abs() < 1e-12);
    assert!(model.repairs.iter().any(|r| r.contains("inside-out")));
}

#[test]
fn cavity_is_a_valid_second_body_not_inside_out() {
    let mut mesh = cube(3.0);
    let mut inner = cube(1.0).translated(DVec3::splat(1.0));
    for t in &mut inner.triangles {
        t.swap(1, 2);
    }
    mesh.append(&inner);
    let model = model_from_mesh(mesh, &LoadOptions::default()).unwrap();
    assert_eq!(model.bodies.len(), 2);
    assert!((model.volume() - 26.0).abs() < 1e-12);
}

#[test]
fn several_bodies_are_allowed_and_reported() {
    let mut mesh = cube(1.0);
    mesh.append(&cube(1.0).translated(DVec3::new(5.0, 0.0, 0.0)));
    let model = model_from_mesh(mesh, &LoadOptions::default()).unwrap();
    assert_eq!(model.bodies.len(), 2);
    assert!(model.bodies.iter().all(|b| (b.volume - 1.0).abs() < 1e-12));
}

#[test]
fn degenerate_triangle_is_named() {
    let mut mesh = cube(1.0);
    // Split the front quad's diagonal edge 0–5 with a collinear sliver: vertex 8 on
    // the edge, triangle (0, 8, 5) with zero area replaces nothing, so the surface
    // gains a collapsed triangle and a T-junction.
    mesh.positions.push(DVec3::new(0.5, 0.0, 0.5));
    mesh.triangles.push([0, 8, 5]);
    let (kinds, message) = defects_of(mesh);
    assert!(kinds.contains(&DefectKind::DegenerateTriangle), "{kinds:?}");
    assert!(message.contains("degenerate triangle"), "{message}");
}

#[test]
fn collapsed_triangle_after_welding_is_a_sliver_removed_with_a_note() {
    let mut mesh = cube(1.0);
    // A vertex within ε of vertex 0 used by an extra triangle: welding collapses it
    // into a needle on edge 0–1, which the sliver pass drops (issue 13).
    mesh.positions.push(DVec3::new(1e-9, 0.0, 0.0));
    mesh.triangles.push([0, 8, 1]);
    let model = model_from_mesh(mesh.clone(), &LoadOptions::default()).unwrap();
    assert_eq!(model.mesh.triangles.len(), 12);
    assert!((model.volume() - 1.0).abs() < 1e-12);
    assert!(model.repairs.is_empty());
    assert!(
        model
            .notes
            .iter()
            .any(|n| n.starts_with("removed 1 sliver")),
        "{:?}",
        model.notes
    );
    let model = repaired(mesh);
    assert_eq!(model.mesh.triangles.len(), 12);
    assert!(model.notes.iter().any(|n| n.contains("sliver")));
}

#[test]
fn non_finite_coordinates_are_named() {
    let mut mesh = cube(1.0);
    mesh.positions[3].y = f64::NAN;
    mesh.positions[6].z = f64::INFINITY;
    let (kinds, message) = defects_of(mesh);
    assert_eq!(kinds, vec![DefectKind::NonFiniteVertex]);
    // Vertex 3 is used by 4 triangles and vertex 6 by 5: 9 corner references.
    assert!(
        message.contains("9 vertex coordinates not finite"),
        "{message}"
    );
}

#[test]
fn non_manifold_vertex_is_named() {
    // Two cubes touching at one vertex: every edge is fine, the vertex is not.
    let mut mesh = cube(1.0);
    mesh.append(&cube(1.0).translated(DVec3::splat(1.0)));
    let (kinds, message) = defects_of(mesh);
    assert_eq!(kinds, vec![DefectKind::NonManifoldVertex]);
    assert!(
        message.contains("1 non-manifold vertex, first at (1.0000, 1.0000, 1.0000)"),
        "{message}"
    );
}

#[test]
fn double_sided_sheet_has_zero_volume() {
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ];
    // One triangle, both sides: every edge used twice in opposite directions.
    let mesh = Mesh::new(positions, vec![[0, 1, 2], [0, 2, 1]]);
    let (kinds, message) = defects_of(mesh);
    assert_eq!(kinds, vec![DefectKind::ZeroVolumeBody]);
    assert!(message.contains("zero volume"), "{message}");
}

#[test]
fn welding_joins_vertices_within_epsilon() {
    // A cube written as a triangle soup with tiny noise: valid after welding.
    let cube = cube(10.0);
    let mut soup = Mesh::default();
    for (k, t) in cube.triangles.iter().enumerate() {
        for (j, &v) in t.iter().enumerate() {
            let noise = 1e-5 * ((k * 3 + j) % 7) as f64;
            soup.positions
                .push(cube.positions[v as usize] + DVec3::splat(noise));
        }
        let base = (k * 3) as u32;
        soup.triangles.push([base, base + 1, base + 2]);
    }
    let model = model_from_mesh(soup, &LoadOptions::default()).unwrap();
    assert_eq!(model.mesh.positions.len(), 8);
}

#[test]
fn error_suggests_repair_only_when_it_can_help() {
    let mut mesh = cube(1.0);
    mesh.triangles.remove(0);
    let error = model_from_mesh(mesh, &LoadOptions::default()).unwrap_err();
    assert!(error.hint().is_some_and(|h| h.contains("--repair")));
    let mut mesh = cube(1.0);
    mesh.positions[0].x = f64::NAN;
    let error = model_from_mesh(mesh, &LoadOptions::default()).unwrap_err();
    assert!(error.hint().is_none());
}

/// A closed solid with many triangles for the property tests below.
fn windowed_block() -> Mesh {
    use tilekit::csg::Solid;
    let wall = Solid::cuboid(DVec3::new(30.0, 5.0, 12.0));
    let window = Solid::box_between(DVec3::new(4.0, -1.0, 3.0), DVec3::new(10.0, 2.0, 9.0));
    wall.difference(&window).to_mesh()
}

#[test]
fn removing_triangles_reports_exactly_their_boundary_edges() {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use std::collections::HashSet;
    let base = windowed_block();
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..50 {
        // Remove k triangles no two of which share a vertex: each leaves a hole of 3.
        let k = rng.random_range(1..4);
        let mut used: HashSet<u32> = HashSet::new();
        let mut removed = Vec::new();
        while removed.len() < k {
            let t = rng.random_range(0..base.triangles.len());
            let tri = base.triangles[t];
            if tri.iter().all(|v| !used.contains(v)) {
                used.extend(tri);
                removed.push(t);
            }
        }
        let mut mesh = base.clone();
        mesh.triangles = base
            .triangles
            .iter()
            .enumerate()
            .filter(|(t, _)| !removed.contains(t))
            .map(|(_, &tri)| tri)
            .collect();
        let error = model_from_mesh(mesh.clone(), &LoadOptions::default()).unwrap_err();
        let boundary = error
            .defects()
            .iter()
            .find(|d| d.kind == DefectKind::BoundaryEdge)
            .unwrap();
        assert_eq!(boundary.count, 3 * k);
        // Repair closes every such hole and restores the volume exactly: each hole
        // is a flat triangle, refilled by one triangle.
        let model = repaired(mesh);
        let expected = tilekit::mesh::model_from_mesh(base.clone(), &LoadOptions::default())
            .unwrap()
            .volume();
        assert!((model.volume() - expected).abs() < 1e-9 * expected);
    }
}

#[test]
fn flipping_random_triangles_reports_the_minority_and_repair_restores_volume() {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    let base = windowed_block();
    let expected = model_from_mesh(base.clone(), &LoadOptions::default())
        .unwrap()
        .volume();
    let mut rng = StdRng::seed_from_u64(11);
    for _ in 0..50 {
        let mut mesh = base.clone();
        let k = rng.random_range(1..mesh.triangles.len() / 4);
        let mut flipped = std::collections::BTreeSet::new();
        while flipped.len() < k {
            flipped.insert(rng.random_range(0..mesh.triangles.len()));
        }
        for &t in &flipped {
            mesh.triangles[t].swap(1, 2);
        }
        let error = model_from_mesh(mesh.clone(), &LoadOptions::default()).unwrap_err();
        let defect = error
            .defects()
            .iter()
            .find(|d| d.kind == DefectKind::FlippedTriangle)
            .unwrap();
        assert_eq!(defect.count, k);
        let model = repaired(mesh);
        assert!((model.volume() - expected).abs() < 1e-9 * expected);
    }
}
