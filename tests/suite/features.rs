//! Features must not depend on triangulation, order, placement or scale
//! (DESIGN.md, "Features"): the counts of regions, lines and corners and the sorted
//! region areas are compared before and after each metamorphic transformation.

use glam::{DMat3, DQuat, DVec3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tilekit::csg::Solid;
use tilekit::features::{self, Features};
use tilekit::mesh::{LoadOptions, Mesh, model_from_mesh, remesh};

/// Features of a mesh loaded the way the pipeline loads it (weld + validate).
pub fn features_of(mesh: &Mesh) -> Features {
    let model = model_from_mesh(mesh.clone(), &LoadOptions::default()).expect("valid solid");
    features::extract(&model.mesh, &model.tolerances)
}

fn counts(f: &Features) -> (usize, usize, usize) {
    (f.regions.len(), f.lines.len(), f.corners.len())
}

fn assert_same_features(
    name: &str,
    what: &str,
    base: &Features,
    other: &Features,
    area_scale: f64,
) {
    assert_eq!(
        counts(base),
        counts(other),
        "{name}: (regions, lines, corners) changed after {what}"
    );
    let a = base.sorted_region_areas();
    let b = other.sorted_region_areas();
    let total: f64 = a.iter().sum();
    for (x, y) in a.iter().zip(&b) {
        assert!(
            (x * area_scale - y).abs() <= 1e-9 * total * area_scale,
            "{name}: region area {x} became {y} after {what}"
        );
    }
}

/// A random proper rotation and a translation of up to 500 mm per axis.
pub fn random_motion(rng: &mut StdRng) -> (DMat3, DVec3) {
    let axis = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize_or(DVec3::Z);
    let rotation = DMat3::from_quat(DQuat::from_axis_angle(
        axis,
        rng.random_range(0.0..std::f64::consts::TAU),
    ));
    let offset = DVec3::new(
        rng.random_range(-500.0..500.0),
        rng.random_range(-500.0..500.0),
        rng.random_range(-500.0..500.0),
    );
    (rotation, offset)
}

pub fn random_rigid_motion(mesh: &Mesh, rng: &mut StdRng) -> Mesh {
    let (rotation, offset) = random_motion(rng);
    mesh.transformed(rotation, offset)
}

/// Every metamorphic check on one mesh.
pub fn check_invariance(name: &str, mesh: &Mesh, seed: u64) {
    check_morphs(name, mesh, seed, true);
}

/// The metamorphic checks on one mesh; `splits` false leaves out those that add
/// vertices (centroid and midpoint splits), for a mesh whose load kept vertices
/// closer than ε apart: new vertices between those land within ε of each other,
/// and the reload welds them, which changes the surface itself at the scale of ε.
pub fn check_morphs(name: &str, mesh: &Mesh, seed: u64, splits: bool) {
    let mut rng = StdRng::seed_from_u64(seed);
    // Work on the welded mesh, as the pipeline does (STL files arrive as soups).
    let welded = model_from_mesh(mesh.clone(), &LoadOptions::default())
        .expect("valid solid")
        .mesh;
    let mesh = &welded;
    let epsilon = model_from_mesh(mesh.clone(), &LoadOptions::default())
        .expect("valid solid")
        .tolerances
        .epsilon;
    let base = features_of(mesh);
    assert!(!base.corners.is_empty(), "{name}: no corners at all");

    let moved = random_rigid_motion(mesh, &mut rng);
    assert_same_features(
        name,
        "a random rotation and translation",
        &base,
        &features_of(&moved),
        1.0,
    );

    let scaled = mesh.scaled(3.7);
    assert_same_features(
        name,
        "scaling by 3.7",
        &base,
        &features_of(&scaled),
        3.7 * 3.7,
    );

    if splits {
        check_splits(name, mesh, &base);
    }

    let flipped = remesh::flip_planar_diagonals(mesh, 0.5f64.to_radians().cos());
    let changed = flipped
        .triangles
        .iter()
        .zip(&mesh.triangles)
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        changed > 0 || mesh.triangles.len() < 4,
        "{name}: no diagonal was flippable"
    );
    assert_same_features(
        name,
        "flipping diagonals inside planar regions",
        &base,
        &features_of(&flipped),
        1.0,
    );

    let shuffled = remesh::shuffle(mesh, &mut rng);
    assert_same_features(
        name,
        "shuffling vertices and faces",
        &base,
        &features_of(&shuffled),
        1.0,
    );

    // All of them at once, in a different order.
    let moved = random_rigid_motion(mesh, &mut rng);
    let refined = if splits {
        // Triangles smaller than 3ε are left whole: their centroid would be within ε
        // of a corner, which the reload welds (a move, not a re-triangulation).
        remesh::split_at_centroids_apart(&moved, 2.0 * epsilon)
    } else {
        moved
    };
    let combined = remesh::shuffle(&remesh::flip_planar_diagonals(&refined, 0.9999), &mut rng);
    assert_same_features(
        name,
        "all transformations combined",
        &base,
        &features_of(&combined),
        1.0,
    );
}

fn windowed_wall() -> Mesh {
    let wall = Solid::cuboid(DVec3::new(40.0, 4.0, 20.0));
    let windows = Solid::union_all((0..3).map(|i| {
        let x = 5.0 + 12.0 * i as f64;
        Solid::box_between(DVec3::new(x, -1.0, 5.0), DVec3::new(x + 6.0, 1.5, 14.0))
    }));
    wall.difference(&windows).to_mesh()
}

#[test]
fn windowed_wall_counts() {
    let f = features_of(&windowed_wall());
    // Box: 6 regions, 12 lines, 8 corners; each recessed window adds 5, 12, 8.
    assert_eq!(counts(&f), (6 + 3 * 5, 12 + 3 * 12, 8 + 3 * 8));
}

#[test]
fn windowed_wall_is_invariant() {
    check_invariance("windowed wall", &windowed_wall(), 1);
}

#[test]
fn curved_solid_is_invariant() {
    // Tessellated curves give many corners; they must be stable too.
    let solid = Solid::cylinder(10.0, 10.0, 5.0, 24)
        .union(&Solid::sphere(6.0, 16).translate(DVec3::new(0.0, 0.0, 5.0)));
    check_invariance("cylinder with dome", &solid.to_mesh(), 2);
}

/// Centroid and midpoint splits leave the features as they were.
fn check_splits(name: &str, mesh: &Mesh, base: &Features) {
    let split = remesh::split_at_centroids(mesh);
    assert_eq!(split.triangles.len(), 3 * mesh.triangles.len());
    assert_same_features(
        name,
        "splitting every triangle at its centroid",
        base,
        &features_of(&split),
        1.0,
    );

    let refined = remesh::split_at_midpoints(mesh);
    assert_eq!(refined.triangles.len(), 4 * mesh.triangles.len());
    assert_same_features(
        name,
        "splitting every edge at its midpoint",
        base,
        &features_of(&refined),
        1.0,
    );
}

/// A closed cylinder of `sides` flat sides, radius 100 mm and height 10 mm.
fn cylinder(sides: usize) -> Mesh {
    let (r, h) = (100.0, 10.0);
    let mut positions = vec![DVec3::ZERO, DVec3::new(0.0, 0.0, h)];
    for i in 0..sides {
        let a = std::f64::consts::TAU * i as f64 / sides as f64;
        positions.push(DVec3::new(r * a.cos(), r * a.sin(), 0.0));
        positions.push(DVec3::new(r * a.cos(), r * a.sin(), h));
    }
    let mut triangles = Vec::new();
    for i in 0..sides as u32 {
        let j = (i + 1) % sides as u32;
        let (p0, q0, p1, q1) = (2 + 2 * i, 3 + 2 * i, 2 + 2 * j, 3 + 2 * j);
        triangles.extend([[p0, p1, q1], [p0, q1, q0], [0, p1, p0], [1, q0, q1]]);
    }
    Mesh::new(positions, triangles)
}

/// Issue 15: neighbours on a finely divided curved surface agree pairwise, and the
/// chain made a 1024-sided cylinder's whole side one "planar region". Every region
/// must lie within ε of its own plane, as an independent check of each vertex shows.
#[test]
fn a_curved_surface_is_never_one_planar_region() {
    let mesh = cylinder(1024);
    let model = model_from_mesh(mesh, &LoadOptions::default()).unwrap();
    let features = features::extract(&model.mesh, &model.tolerances);
    let epsilon = model.tolerances.epsilon;
    assert!(
        features.regions.len() > 3,
        "{} regions",
        features.regions.len()
    );
    for (i, region) in features.regions.iter().enumerate() {
        for &t in &region.triangles {
            for p in model.mesh.corners(t as usize) {
                let off = region.normal.dot(p) - region.offset;
                assert!(
                    off.abs() <= 2.0 * epsilon,
                    "region {i} ({} triangles): a vertex {off} mm off its plane (ε = {epsilon})",
                    region.triangles.len()
                );
            }
        }
    }
    // The flat caps stay one region each.
    let caps = features
        .regions
        .iter()
        .filter(|r| r.normal.z.abs() > 0.999)
        .count();
    assert_eq!(caps, 2);
    // A cylinder of 64 sides keeps one region per side (its sides meet at 5.6°).
    let coarse = model_from_mesh(cylinder(64), &LoadOptions::default()).unwrap();
    let regions = features::extract(&coarse.mesh, &coarse.tolerances)
        .regions
        .len();
    assert_eq!(regions, 66);
}

/// A 20 mm cube whose top face is cut into a fan around a vertex `inset` in from the
/// middle of its front edge and `lift` above the face: the front triangle is then
/// `inset` high, and the lift tilts it by atan(lift / inset).
fn cube_with_a_thin_top_triangle(inset: f64, lift: f64) -> Mesh {
    let s = 20.0;
    let corner = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    let positions = vec![
        corner(0.0, 0.0, 0.0),            // 0 A0
        corner(s, 0.0, 0.0),              // 1 B0
        corner(s, s, 0.0),                // 2 C0
        corner(0.0, s, 0.0),              // 3 D0
        corner(0.0, 0.0, s),              // 4 A
        corner(s, 0.0, s),                // 5 B
        corner(s, s, s),                  // 6 C
        corner(0.0, s, s),                // 7 D
        corner(0.5 * s, inset, s + lift), // 8 v
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
        [4, 5, 8],
        [5, 6, 8],
        [6, 7, 8],
        [7, 4, 8],
    ];
    Mesh {
        positions,
        triangles,
    }
}

/// Issue 15: noise below ε must not start regions. A triangle 2ε high whose apex
/// sits 0.4ε above its face is tilted by 11°, far past the 0.5° normal tolerance,
/// yet every vertex lies within ε of the face's plane: the face stays one region (the
/// jittered fence had a region, and new corner types, from such a triangle). Lifted
/// by 3ε, the apex is a real bump and the face is no longer one plane.
#[test]
fn a_thin_triangle_tilted_by_noise_below_epsilon_stays_in_its_face() {
    let plain = model_from_mesh(
        cube_with_a_thin_top_triangle(5.0, 0.0),
        &LoadOptions::default(),
    )
    .unwrap();
    let epsilon = plain.tolerances.epsilon;
    let regions = |inset: f64, lift: f64| {
        let model = model_from_mesh(
            cube_with_a_thin_top_triangle(inset, lift),
            &LoadOptions::default(),
        )
        .unwrap();
        assert_eq!(model.tolerances.epsilon, epsilon);
        features::extract(&model.mesh, &model.tolerances)
            .regions
            .len()
    };
    assert_eq!(regions(5.0, 0.0), 6);
    let tilt = (0.4f64 / 2.0).atan().to_degrees();
    assert!(tilt > 10.0, "{tilt}°");
    assert_eq!(regions(2.0 * epsilon, 0.4 * epsilon), 6);
    assert!(regions(2.0 * epsilon, 3.0 * epsilon) > 6);
    assert!(regions(5.0, 3.0 * epsilon) > 6);
}

/// A curved surface is cut into ε-patches, but the patches of one surface meet
/// smoothly: their boundaries are neither feature lines nor corners. A 327 680-
/// triangle sphere had 152 286 corners, and its analysis would have taken about
/// 40 minutes.
#[test]
fn the_patches_of_a_curved_surface_make_no_lines_or_corners() {
    // 800 segments: neighbouring facets 0.45° apart, within the normal tolerance.
    let sphere = Solid::sphere(50.0, 800).to_mesh();
    let model = model_from_mesh(sphere, &LoadOptions::default()).unwrap();
    let features = features::extract(&model.mesh, &model.tolerances);
    assert!(
        features.regions.len() > 1,
        "{} regions",
        features.regions.len()
    );
    assert_eq!(features.lines.len(), 0);
    assert_eq!(features.corners.len(), 0);
    // A cylinder's side is patches too; its two rims stay creases, one line each
    // (the 1024 segments turn by 0.35°, within the straightness tolerance).
    let model = model_from_mesh(cylinder(1024), &LoadOptions::default()).unwrap();
    let features = features::extract(&model.mesh, &model.tolerances);
    assert_eq!(features.lines.len(), 2);
}
