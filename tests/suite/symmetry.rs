//! The symmetry stage (DESIGN.md "Symmetry", paper Sec. 3): exact class structures
//! of the fixtures derived from their geometry, self-symmetries, poses that really map
//! contexts onto contexts, invariance under motion, scaling and re-triangulation,
//! sensitivity to small flaws, determinism and the work done.
//!
//! Conventions used in the reasoning below: r is the model's default radius, 2 % of
//! the bounding-box diagonal; a corner's context is the surface within 2r of it; two
//! corners are in one class when a *proper* rigid motion (no mirroring) maps one
//! context onto the other, so mirror images are different unless the context has a
//! mirror symmetry of its own. ε = 1e-4 × diagonal.

use std::collections::HashMap;

use glam::{DMat3, DVec3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use tilekit::csg::Solid;
use tilekit::features::{self, Features};
use tilekit::fixtures::{self, FenceParams, TowerParams, WindowWallParams};
use tilekit::mesh::{LoadOptions, Mesh, Model, model_from_mesh, remesh};
use tilekit::symmetry::{self, ContextGeometry, RigidMotion, Symmetry, SymmetryConfig};

use crate::common::cube;
use crate::features::random_motion;

// ---- helpers ----------------------------------------------------------------------

pub struct Analysed {
    pub model: Model,
    pub features: Features,
    pub symmetry: Symmetry,
}

impl Analysed {
    fn position(&self, corner: usize) -> DVec3 {
        self.features.corners[corner].position
    }

    fn class_at(&self, p: DVec3) -> u32 {
        let corner = self
            .features
            .corners
            .iter()
            .position(|c| c.position.distance(p) < 1e-3)
            .unwrap_or_else(|| panic!("no corner at {p}"));
        self.symmetry.class_of_corner[corner]
    }
}

/// Load (weld + validate) like the pipeline, extract features, analyse symmetry with
/// radius `radius` or the model's default r.
pub fn analyse_with(mesh: &Mesh, radius: Option<f64>) -> Analysed {
    let model = model_from_mesh(mesh.clone(), &LoadOptions::default()).expect("valid solid");
    analyse_model(model, radius)
}

fn analyse_model(model: Model, radius: Option<f64>) -> Analysed {
    let features = features::extract(&model.mesh, &model.tolerances);
    let r = radius.unwrap_or(model.tolerances.radius);
    let symmetry = symmetry::analyze(
        &model.mesh,
        &features,
        &model.tolerances,
        &SymmetryConfig::with_radius(r),
    )
    .expect("symmetry analysis");
    Analysed {
        model,
        features,
        symmetry,
    }
}

pub fn analyse(mesh: &Mesh) -> Analysed {
    analyse_with(mesh, None)
}

fn fixture(name: &str) -> Analysed {
    analyse(&fixtures::build(name).unwrap())
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-3
}

/// The classes must be exactly the groups of corners with equal labels: same label ⇔
/// same class. A label that names the corner's position makes it a singleton.
fn assert_partition(name: &str, a: &Analysed, label: impl Fn(DVec3) -> String) {
    let mut class_of_label: HashMap<String, u32> = HashMap::new();
    let mut label_of_class: HashMap<u32, String> = HashMap::new();
    for c in 0..a.features.corners.len() {
        let p = a.position(c);
        let l = label(p);
        let k = a.symmetry.class_of_corner[c];
        let k0 = *class_of_label.entry(l.clone()).or_insert(k);
        assert_eq!(
            k0, k,
            "{name}: corner at {p:.3} ({l}) is in class {k}, others labelled so in class {k0}"
        );
        let l0 = label_of_class.entry(k).or_insert(l.clone());
        assert_eq!(
            *l0, l,
            "{name}: corner at {p:.3} ({l}) shares class {k} with corners labelled {l0}"
        );
    }
}

/// Counts of (class index) over a set of corners, as a sorted multiset of
/// (class, count).
fn class_counts(a: &Analysed, corners: impl Iterator<Item = usize>) -> Vec<(u32, usize)> {
    let mut counts: HashMap<u32, usize> = HashMap::new();
    for c in corners {
        *counts.entry(a.symmetry.class_of_corner[c]).or_default() += 1;
    }
    let mut v: Vec<(u32, usize)> = counts.into_iter().collect();
    v.sort_unstable();
    v
}

fn sign(v: f64) -> i32 {
    if v > 1e-6 {
        1
    } else if v < -1e-6 {
        -1
    } else {
        0
    }
}

// ---- 1. exact class structure of the fixtures --------------------------------------

#[test]
fn fence_posts_form_one_class_and_rail_junctions_two_mirror_classes() {
    // 210 × 10 × 60: diagonal 218.63, r = 4.37, 2r = 8.75.
    let a = fixture("fence");
    assert!(near(a.symmetry.radius, 0.02 * 218.632_111_9));
    // Post corners: the post is 10 wide (> 2r), 60 tall and the rails are ≥ 15 away
    // (lower rail from z = 15, upper rail top z = 46 vs post top 60), so each of the
    // 5 × 8 post corners sees a bare convex trihedral corner: one class of 40.
    // Rail–post junctions (16 rail ends × 4): the 4 × 6 rectangle sits centred on a
    // 10-wide post face; within 8.75 a corner sees its rectangle, the post edges and
    // nothing else (the other face of the post is 10 away, so end and middle posts
    // look the same). The 180° turn about the rail axis maps a rectangle's lower-left
    // to upper-right corner, the 180° turn about z maps a rail going +x to one going
    // −x with y flipped; the lower-left and lower-right corners are mirror images,
    // which no proper motion relates: two classes of 32.
    assert_eq!(a.symmetry.class_sizes(), vec![40, 32, 32]);
    assert_partition("fence", &a, |p| fence_label(p, false));
}

/// (side the rail leaves the post to) × (y side) × (above/below the rail centre) is
/// invariant under both 180° turns that map junctions onto each other.
fn fence_label(p: DVec3, ends_differ: bool) -> String {
    if near(p.y.abs(), 5.0) {
        return "post".into();
    }
    assert!(near(p.y.abs(), 2.0), "unexpected fence corner {p}");
    let post = (p.x / 50.0).round();
    let leaves = sign(p.x - 50.0 * post);
    let rail_centre = if p.z < 30.0 { 18.0 } else { 43.0 };
    let chirality = leaves * sign(p.y) * sign(p.z - rail_centre);
    let end = ends_differ && (post == 0.0 || post == 4.0);
    format!("junction {chirality} end {end}")
}

#[test]
fn fence_end_posts_differ_from_middle_posts_once_contexts_reach_across_a_post() {
    // At the default r (2r = 8.75 < post width 10) a junction corner cannot see the
    // far face of its post, so junctions at end posts and middle posts share classes.
    let default = fixture("fence");
    for (end, middle) in [
        (DVec3::new(5.0, -2.0, 15.0), DVec3::new(55.0, -2.0, 15.0)),
        (DVec3::new(195.0, 2.0, 46.0), DVec3::new(145.0, 2.0, 46.0)),
    ] {
        assert_eq!(default.class_at(end), default.class_at(middle));
    }
    // With r = 6 (2r = 12 > 10) a junction on a middle post sees the rail on the
    // other side 10 away, one on an end post sees a bare post face: the 64 junction
    // corners split into end (2 posts × 2 rails × 4 = 16) and middle (48) ones, each
    // still in two mirror classes: 8 + 8 + 24 + 24. Post corners now see the two
    // neighbouring corners of their top or bottom square at 10, still alike: 40.
    let mesh = fixtures::fence(&FenceParams::default()).unwrap();
    let wide = analyse_with(&mesh, Some(6.0));
    assert_eq!(wide.symmetry.class_sizes(), vec![40, 24, 24, 8, 8]);
    assert_partition("fence, r = 6", &wide, |p| fence_label(p, true));
}

/// Tower geometry (fixtures/README.md): outer circumradius 30, inner 25.67, wall 4,
/// merlons 6 × 4 × 5 on z = 60..65, door 10 × 18 from z = 4 in side 0 (−y).
fn tower_label(p: DVec3) -> String {
    let params = TowerParams::default();
    let rho = p.truncate().length();
    let outer_vertex = near(rho, params.radius);
    let inner_vertex = near(rho, params.inner_radius());
    if outer_vertex {
        // Bottom (z = 0) and crenel top (z = 60): the turn by 180° about the vertex's
        // bisector swaps them; the inner polygon is 4.33 away, beyond 2r = 3.48.
        assert!(near(p.z, 0.0) || near(p.z, 60.0));
        "outer vertex".into()
    } else if inner_vertex {
        format!("inner vertex z {:.0}", p.z)
    } else if near(p.z, 65.0) {
        "merlon top".into()
    } else if near(p.z, 60.0) || near(p.z, 22.0) {
        // One concave edge between two convex ones: merlon bases and door tops alike.
        "notch corner".into()
    } else {
        assert!(near(p.z, 4.0) && near(p.x.abs(), 5.0), "unexpected {p}");
        // The door is cut through side 0; its outer face is the one farther from the
        // axis.
        if rho > params.inner_radius() + 2.0 {
            // Sill below jamb, both meeting the outer face: a notch corner too.
            "notch corner".into()
        } else {
            "door inner bottom".into()
        }
    }
}

#[test]
fn tower_merlons_and_polygon_vertices_form_classes_the_door_breaks_only_locally() {
    // 55.43 × 55.43 × 65: smallest enclosing ball 87.1 across, r = 1.74, 2r = 3.48,
    // less than the 4 mm wall: no corner sees the one across the wall.
    let a = fixture("tower");
    // - Merlon tops (8 × 4 = 32): bare convex trihedral corners: one class of 32.
    // - Corners where one concave edge lies between two convex ones: merlon bases
    //   (32; merlon side on wall top), the door's 4 top corners (jamb under lintel)
    //   and its 2 outer bottom corners (jamb on sill, the outer face going on down to
    //   the ground 4 below, which is beyond 2r): one class of 38.
    // - Outer polygon vertices at z = 0 and z = 60 (16): see the 135° edge and a
    //   plane; the inner polygon is 30 − 25.67 = 4.33 > 2r away: one class.
    // - Inner vertices at the wall top (8) and where they meet the floor (8): two
    //   classes; the door (x = ±5) is 4.83 from the inner vertices of side 0.
    // - The door's 2 inner bottom corners: the sill is flush with the floor, so the
    //   jamb stands on one plane with the inner face; the two are mirror images: a
    //   class of 2. The door breaks the symmetry only there.
    assert_eq!(a.symmetry.class_sizes(), vec![38, 32, 16, 8, 8, 2]);
    assert_partition("tower", &a, tower_label);
    // Every class of merlon corners holds corners of all 8 merlons, 4 from each.
    for class in ["merlon top", "notch corner"] {
        let mut per_merlon = [0usize; 8];
        for c in 0..a.features.corners.len() {
            let p = a.position(c);
            if tower_label(p) == class && p.z > 50.0 {
                let side = (p.x.atan2(-p.y) / std::f64::consts::FRAC_PI_4).round() as i64;
                per_merlon[side.rem_euclid(8) as usize] += 1;
            }
        }
        assert_eq!(per_merlon, [4; 8], "{class}");
    }
}

#[test]
fn bridge_arches_repeat_and_end_faces_pair_up_by_half_turns() {
    // 120 × 20 × 44: diagonal 129.37, r = 2.59, 2r = 5.17.
    let a = fixture("bridge");
    // - z = 0: the opening ground corners (16) and the end faces' bottom corners (4)
    //   are bare box corners (piers 8 wide, springing 15 up): one class of 20.
    // - Arch vertices 2..6 of the half 16-gon (segment 3.9, so each sees only its
    //   neighbours' regular facets; vertex 0 is 7.65 away): 5 × 2 faces × 4 = 40.
    // - Arch vertices 1 and 7 (see the springing point and the jamb) and the springing
    //   points: mirror pairs, related across the wall by the 180° turn about z:
    //   {v1 front, v7 back} and {v7 front, v1 back}: 8 + 8, springing points 8 + 8.
    // - Deck top corners (4): a 4 mm slab with a convex quarter (mirror symmetric):
    //   one class. Deck underside outer corners and wall–deck corners: profiles
    //   without a mirror symmetry, paired by the half turn about z: 2 + 2 and 2 + 2.
    assert_eq!(
        a.symmetry.class_sizes(),
        vec![40, 20, 8, 8, 8, 8, 4, 2, 2, 2, 2]
    );
    assert_partition("bridge", &a, |p| {
        let chirality = |x_centre: f64| sign(p.x - x_centre) * sign(p.y);
        if near(p.z, 0.0) {
            return "box corner".into();
        }
        if near(p.z, 44.0) {
            return "deck top".into();
        }
        if near(p.z, 40.0) {
            let kind = if near(p.y.abs(), 10.0) {
                "underside"
            } else {
                "wall-deck"
            };
            return format!("{kind} {}", chirality(60.0));
        }
        // Arch k is centred at x = 8 + 10 + 28 k, z = 15.
        let k = ((p.x - 18.0) / 28.0).round();
        let centre = 18.0 + 28.0 * k;
        let angle = (p.z - 15.0).atan2(p.x - centre).to_degrees();
        let vertex = (angle / 22.5).round() as i32;
        match vertex {
            0 | 8 => format!("springing {}", chirality(centre)),
            1 | 7 => format!("vertex 1 {}", chirality(centre)),
            2..=6 => "regular arch vertex".into(),
            _ => panic!("unexpected bridge corner {p}"),
        }
    });
}

#[test]
fn house_windows_are_all_alike() {
    // 140 × 30 × 125: diagonal 190.07, r = 3.80, 2r = 7.60 < 20, the gap between
    // windows and to the edges. Per window: 4 corners on the face, 4 at the recess
    // bottom 1.5 deeper. Locally a face corner is a quarter-plane notch 1.5 deep
    // whose edges leave the context (window 10 × 15), so the 90° turns about the
    // window normal make all 4 face corners alike, and the same for the 4 recess
    // corners; front and back windows are related by the 180° turn about z: 96 + 96.
    // The 8 box corners are bare trihedral corners (edges 30, 125, 140): 8.
    let a = fixture("house");
    assert_eq!(a.symmetry.class_sizes(), vec![96, 96, 8]);
    assert_partition("house", &a, |p| {
        let on_box = |v: f64, size: f64| near(v, 0.0) || near(v, size);
        if on_box(p.x, 140.0) && on_box(p.y, 30.0) && on_box(p.z, 125.0) {
            "box".into()
        } else if on_box(p.y, 30.0) {
            "window face".into()
        } else {
            assert!(near(p.y, 1.5) || near(p.y, 28.5));
            "window recess".into()
        }
    });
    // The same classes with the same counts for each of the 24 windows.
    // Window (column c, floor f) spans x = 20 + 30c .. 30 + 30c, z = 20 + 35f .. 35 + 35f.
    let mut per_window: HashMap<(i64, i64, bool), Vec<usize>> = HashMap::new();
    for c in 0..a.features.corners.len() {
        let p = a.position(c);
        if p.x > 1.0 && p.x < 139.0 && p.z > 1.0 && p.z < 124.0 {
            let key = (
                ((p.x - 25.0) / 30.0).round() as i64,
                ((p.z - 27.5) / 35.0).round() as i64,
                p.y > 15.0,
            );
            per_window.entry(key).or_default().push(c);
        }
    }
    assert_eq!(per_window.len(), 24);
    let first = class_counts(&a, per_window.values().next().unwrap().iter().copied());
    assert_eq!(first.len(), 2);
    assert!(first.iter().all(|&(_, n)| n == 4));
    for corners in per_window.values() {
        assert_eq!(class_counts(&a, corners.iter().copied()), first);
    }
}

fn window_wall_label(p: DVec3) -> String {
    let on_box = |v: f64, size: f64| near(v, 0.0) || near(v, size);
    if on_box(p.x, 140.0) && on_box(p.z, 125.0) {
        "slab".into()
    } else if near(p.y, 0.0) {
        "window face".into()
    } else {
        assert!(near(p.y, 1.5), "unexpected {p}");
        "window recess".into()
    }
}

#[test]
fn window_wall_windows_are_alike_and_slab_corners_see_across_the_slab() {
    // 140 × 6 × 125: diagonal 187.78, 2r = 7.51 > 6: each slab corner sees the corner
    // across the slab (a 6 mm slab with a convex quarter, mirror symmetric): one class
    // of 8. The back face is within 2r of the windows (6 and 4.5 away) but it is a
    // plane for all of them alike: 48 + 48.
    let a = fixture("window-wall");
    assert_eq!(a.symmetry.class_sizes(), vec![48, 48, 8]);
    assert_partition("window wall", &a, window_wall_label);
}

/// Castle geometry (fixtures/README.md): towers of circumradius 20 (apothem 18.48,
/// side 15.31) centred at (0, 0), (200, 0), (200, 150), (0, 150); walls 8 thick, 50
/// high; wall merlons 5 × 8 × 5, 12 on front/back (gap 7.93) and 9 on the sides (gap
/// 6.80); tower merlons 6 × 3 × 5 on z = 70..75; gate 20 wide at x = 90..110.
const TOWERS: [(f64, f64, f64); 4] = [
    (0.0, 0.0, 0.0),
    (200.0, 0.0, 90.0),
    (200.0, 150.0, 180.0),
    (0.0, 150.0, 270.0),
];
const APOTHEM: f64 = 18.477_590_650_225_736;

/// Turn a point about a vertical axis through `centre` by `degrees`.
fn turn(p: DVec3, centre: DVec3, degrees: f64) -> DVec3 {
    DMat3::from_rotation_z(degrees.to_radians()) * (p - centre) + centre
}

fn castle_label(p: DVec3) -> String {
    // Near a tower: express the corner in the frame of the tower at the origin. The
    // 90° turns of the octagon map each tower's neighbourhood (two walls leaving the
    // axis-aligned sides) onto the first tower's; the walls' merlon gaps differ, but
    // only the wall-top junctions are close enough to see that.
    for (x, y, degrees) in TOWERS {
        let centre = DVec3::new(x, y, 0.0);
        let q = turn(p, centre, -degrees) - centre;
        if q.truncate().length() > 20.0 + 1e-3 {
            continue;
        }
        if p.z > 69.0 {
            if near(p.z, 70.0) && near(q.truncate().length(), 20.0) {
                return "tower top vertex".into();
            }
            // Tower merlon: turn onto the merlon of side 0 (−y): 8 corners, all
            // different (a merlon is mirror symmetric, no proper turn maps it onto
            // itself), each alike on all 32 merlons.
            let side = (q.x.atan2(-q.y) / std::f64::consts::FRAC_PI_4).round();
            let m = turn(q, DVec3::ZERO, -45.0 * side);
            return format!("tower merlon {:.2} {:.2} {:.0}", m.x, m.y, m.z);
        }
        let along_x_wall =
            near(p.y, 4.0) || near(p.y, -4.0) || near(p.y, 146.0) || near(p.y, 154.0);
        if near(q.truncate().length(), 20.0) {
            assert!(near(p.z, 0.0));
            // Bottom vertices: v2..v5 of the first tower have a wall face 3.65 along
            // their side; (18.48, ±7.65) and (∓7.65, 18.48) are mirror pairs.
            let side = if near(q.x, APOTHEM) && near(q.y.abs(), 7.653_668_647_301_796) {
                -sign(q.y)
            } else if near(q.y, APOTHEM) && near(q.x.abs(), 7.653_668_647_301_796) {
                sign(q.x)
            } else {
                return "free bottom vertex".into();
            };
            return format!("wall bottom vertex {side}");
        }
        // Wall–tower junctions at (18.48, ±4) and (±4, 18.48), chirality as above.
        let chirality = if near(q.x, APOTHEM) {
            sign(q.y)
        } else {
            assert!(near(q.y, APOTHEM), "unexpected castle corner {p}");
            -sign(q.x)
        };
        if near(p.z, 0.0) {
            return format!("ground junction {chirality}");
        }
        assert!(near(p.z, 50.0));
        return format!("top junction {chirality} x-wall {along_x_wall}");
    }
    // The gate: its proper symmetry is the half turn about the vertical axis
    // x = 100, y = 0; the ground corners see a convex quarter slab (mirror
    // symmetric), so all four are alike.
    if (p.x - 100.0).abs() < 10.5 && p.z < 31.0 && p.y.abs() < 4.5 {
        if near(p.z, 0.0) {
            return "gate ground".into();
        }
        let dx = p.x - 100.0;
        return format!("gate {:.2} {:.2} {}", dx.abs(), p.z, sign(dx) * sign(p.y));
    }
    // Wall merlons: s along the wall, t across it (−4 or 4), u = 0 or 5 within the
    // merlon. Front/back walls: a corner sees its own merlon and the neighbour on its
    // side (gap 7.93; the next face is 12.93 > 2r = 12.44 away), so the end faces of
    // the first and last merlon (seeing a tower face instead) differ; the half turn
    // about the merlon's axis pairs (u, t) with (5 − u, −t). Side walls: gap 6.80, so
    // a corner sees both neighbours (11.80 < 12.44) and the whole end merlons differ.
    assert!(
        near(p.z, 50.0) || near(p.z, 55.0),
        "unexpected castle corner {p}"
    );
    let (along_x, s, t, gap, count) = if near(p.y.abs(), 4.0) || near((p.y - 150.0).abs(), 4.0) {
        let wall_y = if p.y < 75.0 { 0.0 } else { 150.0 };
        (
            true,
            p.x,
            p.y - wall_y,
            (163.044_818_699_548_5 - 60.0) / 13.0,
            12,
        )
    } else {
        let wall_x = if p.x < 100.0 { 0.0 } else { 200.0 };
        (
            false,
            p.y,
            p.x - wall_x,
            (113.044_818_699_548_5 - 45.0) / 10.0,
            9,
        )
    };
    let offset = s - APOTHEM - gap;
    let index = ((offset + 1.0) / (5.0 + gap)).floor() as i64;
    let u = offset - index as f64 * (5.0 + gap);
    assert!(near(u, 0.0) || near(u, 5.0), "u = {u} at {p}");
    let left = near(u, 0.0);
    let parity = (left as i32) * 2 - 1;
    if along_x {
        let end = (index == 0 && left) || (index == count - 1 && !left);
        if end {
            // Normalise the right end onto the left one by the half turn.
            let t = if index == 0 { t } else { -t };
            format!("x-wall end merlon z {:.0} t {}", p.z, sign(t))
        } else {
            format!("x-wall merlon z {:.0} {}", p.z, parity * sign(t))
        }
    } else if index == 0 || index == count - 1 {
        let (u, t) = if index == 0 { (u, t) } else { (5.0 - u, -t) };
        format!(
            "y-wall end merlon z {:.0} u {} t {}",
            p.z,
            u.round() as i64,
            sign(t)
        )
    } else {
        format!("y-wall merlon z {:.0} {}", p.z, parity * sign(t))
    }
}

#[test]
fn castle_classes_follow_its_towers_walls_and_gate() {
    // 236.96 × 186.96 × 75: diagonal 311.01, r = 6.22, 2r = 12.44.
    let a = fixture("castle");
    // Towers (see castle_label): 8 merlon-corner classes × 32 + top vertices 32;
    // bottom vertices: 16 free + 2 × 8 next to a wall; junctions: ground 2 × 8, wall
    // tops 2 × 4 on front/back walls and 2 × 4 on side walls (their merlon gaps
    // differ). Wall merlons: front/back 4 × 44 (2 walls × 12 merlons × 8 corners − 16
    // end faces) + 4 × 4 end-face classes; side 4 × 28 (7 middle merlons × 2 walls ×
    // 8 / 4) + 8 × 4 end-merlon classes. Gate: 4 ground corners alike, the other 18
    // paired by the half turn: 9 × 2.
    let mut expected = vec![44; 4];
    expected.extend([32; 9]);
    expected.extend([28; 4]);
    expected.push(16);
    expected.extend([8; 4]);
    expected.extend([4; 2 + 2 + 4 + 8 + 1]);
    expected.extend([2; 9]);
    assert_eq!(expected.iter().sum::<usize>(), 710);
    assert_eq!(a.symmetry.class_sizes(), expected);
    assert_eq!(a.symmetry.classes.len(), 48);
    assert_partition("castle", &a, castle_label);

    // Corresponding corners of the four towers (the first tower's corners turned by
    // the tower's angle) are in common classes.
    let first = DVec3::ZERO;
    for c in 0..a.features.corners.len() {
        let p = a.position(c);
        let is_tower_corner = p.truncate().length() <= 20.0 + 1e-3
            && (p.z > 69.0 || near(p.truncate().length(), 20.0));
        if !is_tower_corner {
            continue;
        }
        for (x, y, degrees) in TOWERS {
            let q = turn(p, first, degrees) + DVec3::new(x, y, 0.0);
            assert_eq!(a.class_at(q), a.symmetry.class_of_corner[c], "{p} vs {q}");
        }
    }
    // The gate's classes hold gate corners only; front and back wall merlons share.
    for (k, class) in a.symmetry.classes.iter().enumerate() {
        let gate = |m: &u32| castle_label(a.position(*m as usize)).starts_with("gate");
        assert!(
            class.members.iter().all(gate) || !class.members.iter().any(gate),
            "class {k} mixes gate and other corners"
        );
    }
    let gap = (163.044_818_699_548_5 - 60.0) / 13.0;
    let front = a.class_at(DVec3::new(
        APOTHEM + gap + 5.0 * (5.0 + gap) + 5.0,
        -4.0,
        50.0,
    ));
    assert!(
        a.symmetry.classes[front as usize]
            .members
            .iter()
            .any(|&m| a.position(m as usize).y > 140.0)
    );
}

// ---- 2. self-symmetries --------------------------------------------------------------

fn assert_identity_first(name: &str, a: &Analysed) {
    for (k, class) in a.symmetry.classes.iter().enumerate() {
        let rep = a.position(class.representative as usize);
        assert!(!class.self_symmetries.is_empty(), "{name}: class {k}");
        let first = &class.self_symmetries[0];
        assert!(
            first.same_rotation(&RigidMotion::IDENTITY, 1e-9)
                && first.translation.length() < 1e-9 * rep.length().max(1.0),
            "{name}: class {k}: first self-symmetry {first:?} is not the identity"
        );
        for s in &class.self_symmetries {
            assert!(
                (s.rotation.determinant() - 1.0).abs() < 1e-9,
                "{name}: improper"
            );
            assert!(s.apply(rep).distance(rep) < 1e-9 * rep.length().max(1.0));
        }
    }
}

#[test]
fn a_free_box_corner_has_three_self_symmetries_about_its_diagonal() {
    // A 10 mm cube: diagonal 17.3, 2r = 0.69 ≪ 10, so each corner sees a bare
    // trihedral corner: identity and ±120° about the cube diagonal.
    let a = analyse(&cube(10.0));
    assert_eq!(a.symmetry.class_sizes(), vec![8]);
    assert_identity_first("cube", &a);
    let class = &a.symmetry.classes[0];
    let rep = a.position(class.representative as usize);
    let into_cube = (DVec3::splat(5.0) - rep).normalize();
    assert_eq!(class.self_symmetries.len(), 3);
    for s in &class.self_symmetries[1..] {
        assert!((s.angle_deg() - 120.0).abs() < 1e-6, "{}", s.angle_deg());
        assert!(s.apply_vector(into_cube).distance(into_cube) < 1e-9);
    }
    assert!(
        !class.self_symmetries[1].same_rotation(&class.self_symmetries[2], 1e-6),
        "+120° and −120° must both be there"
    );
}

#[test]
fn a_square_pyramid_apex_has_four_self_symmetries() {
    // Base 10 × 10, height 5: the apex sees 4 faces (4-fold turns: 0°, ±90°, 180°);
    // the 4 base corners are alike but only mirror symmetric (1).
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(10.0, 10.0, 0.0),
        DVec3::new(0.0, 10.0, 0.0),
        DVec3::new(5.0, 5.0, 5.0),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [0, 1, 4],
        [1, 2, 4],
        [2, 3, 4],
        [3, 0, 4],
    ];
    let a = analyse(&Mesh::new(positions, triangles));
    assert_eq!(a.symmetry.class_sizes(), vec![4, 1]);
    assert_identity_first("pyramid", &a);
    let apex = a.class_at(DVec3::new(5.0, 5.0, 5.0)) as usize;
    let mut angles: Vec<i64> = a.symmetry.classes[apex]
        .self_symmetries
        .iter()
        .map(|s| s.angle_deg().round() as i64)
        .collect();
    angles.sort_unstable();
    assert_eq!(angles, vec![0, 90, 90, 180]);
    assert_eq!(a.symmetry.classes[1 - apex].self_symmetries.len(), 1);
}

#[test]
fn only_bare_trihedral_corners_have_more_than_the_identity_in_the_fixtures() {
    // Free trihedral corners (3 self-symmetries): the fence's post corners, the
    // house's box corners, the bridge's box corners at z = 0, the tower's merlon tops. Every other context in
    // the fixtures reaches some asymmetric feature within 2r or is only mirror
    // symmetric: exactly the identity.
    for name in fixtures::NAMES {
        let a = fixture(name);
        assert_identity_first(name, &a);
        for class in &a.symmetry.classes {
            let p = a.position(class.representative as usize);
            let trihedral = match *name {
                "fence" => near(p.y.abs(), 5.0),
                "house" => class.members.len() == 8,
                "bridge" => near(p.z, 0.0),
                // The merlons' top corners (z = 65): with r from the tower's size
                // (87.1 mm, the smallest enclosing ball), 2r = 3.5 mm no longer
                // reaches the corner across the 4 mm wall.
                "tower" => near(p.z, 65.0),
                _ => false,
            };
            let expected = if trihedral { 3 } else { 1 };
            assert_eq!(
                class.self_symmetries.len(),
                expected,
                "{name}: corner at {p}"
            );
        }
    }
    // The fence's post corners with r = 6: 2r = 12 > 10 reaches the two neighbouring
    // corners of the post's square end but not the one 60 along the post: 1.
    let wide = analyse_with(
        &fixtures::fence(&FenceParams::default()).unwrap(),
        Some(6.0),
    );
    let post = wide.class_at(DVec3::new(5.0, 5.0, 60.0)) as usize;
    assert_eq!(wide.symmetry.classes[post].self_symmetries.len(), 1);
}

// ---- 3. poses ------------------------------------------------------------------------

/// Largest distance from a mapped sample to the surface (area samples to triangles
/// whose region normal agrees), capped at `reach`.
fn max_distance(
    g: &ContextGeometry,
    samples: &[symmetry::Sample],
    motion: &RigidMotion,
    reach: f64,
    normal_cos: f64,
) -> f64 {
    samples
        .iter()
        .map(|s| {
            let q = motion.apply(s.point);
            let normal = s.normal.map(|n| motion.apply_vector(n));
            g.bvh
                .triangles_within(g.mesh, q, reach)
                .into_iter()
                .filter(|&(t, _)| {
                    normal.is_none_or(|n| g.triangle_normals[t as usize].dot(n) >= normal_cos)
                })
                .map(|(_, closest)| closest.distance(q))
                .fold(reach, f64::min)
        })
        .fold(0.0, f64::max)
}

/// Everything wrong with the poses of `a`: each must be a proper rigid motion taking
/// the class representative onto the corner, mapping the representative's context
/// samples onto the surface within ε and the corner's samples back.
fn pose_errors(name: &str, a: &Analysed) -> Vec<String> {
    let g = ContextGeometry::new(&a.model.mesh, &a.features);
    let tol = &a.model.tolerances;
    let (context, spacing) = (2.0 * a.symmetry.radius, a.symmetry.radius / 8.0);
    let rep_samples: Vec<Vec<symmetry::Sample>> = a
        .symmetry
        .classes
        .iter()
        .map(|c| g.samples(a.position(c.representative as usize), context, spacing))
        .collect();
    let mut errors = Vec::new();
    for c in 0..a.features.corners.len() {
        let k = a.symmetry.class_of_corner[c] as usize;
        let class = &a.symmetry.classes[k];
        let pose = &a.symmetry.pose_of_corner[c];
        let rep = a.position(class.representative as usize);
        let p = a.position(c);
        let mut fail = |what: String| errors.push(format!("{name}: corner {c} at {p}: {what}"));
        if !class.members.contains(&(c as u32)) {
            fail(format!("not a member of its class {k}"));
        }
        let rtr = pose.rotation.transpose() * pose.rotation;
        if (pose.rotation.determinant() - 1.0).abs() > 1e-9
            || !rtr.abs_diff_eq(DMat3::IDENTITY, 1e-9)
        {
            fail("pose is not a proper rotation".into());
        }
        if pose.apply(rep).distance(p) > tol.epsilon {
            fail(format!(
                "pose takes the representative to {}",
                pose.apply(rep)
            ));
        }
        if class.representative as usize == c && !pose.same_rotation(&RigidMotion::IDENTITY, 1e-12)
        {
            fail("the representative's pose is not the identity".into());
        }
        // Representative's context onto this corner's, and back.
        let forward = max_distance(&g, &rep_samples[k], pose, 2.0 * tol.epsilon, tol.normal_cos);
        if forward > tol.epsilon {
            fail(format!(
                "representative's samples land {forward} off the surface"
            ));
        }
        let own = g.samples(p, context, spacing);
        let back = max_distance(&g, &own, &pose.inverse(), 2.0 * tol.epsilon, tol.normal_cos);
        if back > tol.epsilon {
            fail(format!(
                "its samples land {back} off the representative's surface"
            ));
        }
    }
    errors
}

fn assert_poses(name: &str, a: &Analysed) {
    let errors = pose_errors(name, a);
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn poses_map_the_representatives_context_onto_every_member() {
    for name in fixtures::NAMES {
        assert_poses(name, &fixture(name));
    }
}

#[test]
fn a_wrong_pose_is_caught_by_the_pose_check() {
    // The check above must be able to fail: turn one post corner's correct pose by
    // 90° about z in the representative's frame (not one of its self-symmetries).
    let mut a = fixture("fence");
    let post = a
        .symmetry
        .classes
        .iter()
        .position(|c| c.members.len() == 40)
        .unwrap();
    let victim = a.symmetry.classes[post].members[5] as usize;
    let pose = a.symmetry.pose_of_corner[victim];
    let quarter = RigidMotion::mapping_point(
        pose.rotation * DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2),
        a.position(a.symmetry.classes[post].representative as usize),
        a.position(victim),
    );
    a.symmetry.pose_of_corner[victim] = quarter;
    let errors = pose_errors("fence, tampered", &a);
    let mark = format!("corner {victim} ");
    assert!(!errors.is_empty(), "the tampered pose passed");
    assert!(
        errors
            .iter()
            .all(|e| e.contains(&mark) && e.contains("off the")),
        "{errors:?}"
    );
}

// ---- 4. invariance -----------------------------------------------------------------

/// Same class count, sizes and partition of corners (matched by `map`ped position).
fn assert_same_classes(
    name: &str,
    what: &str,
    base: &Analysed,
    other: &Analysed,
    map: impl Fn(DVec3) -> DVec3,
) {
    assert_eq!(
        base.symmetry.classes.len(),
        other.symmetry.classes.len(),
        "{name}: number of classes changed after {what}"
    );
    assert_eq!(
        base.symmetry.class_sizes(),
        other.symmetry.class_sizes(),
        "{name}: class sizes changed after {what}"
    );
    // The same corners are grouped together: matching corners by position, the map
    // from base classes to the other's classes is a bijection.
    let tol = other.model.tolerances.epsilon;
    let mut image: HashMap<u32, u32> = HashMap::new();
    let mut preimage: HashMap<u32, u32> = HashMap::new();
    for (c, corner) in base.features.corners.iter().enumerate() {
        let q = map(corner.position);
        let d = other
            .features
            .corners
            .iter()
            .position(|o| o.position.distance(q) <= tol)
            .unwrap_or_else(|| panic!("{name}: corner at {} lost after {what}", corner.position));
        let (k, l) = (
            base.symmetry.class_of_corner[c],
            other.symmetry.class_of_corner[d],
        );
        assert_eq!(
            *image.entry(k).or_insert(l),
            l,
            "{name}: class {k} split after {what}"
        );
        assert_eq!(
            *preimage.entry(l).or_insert(k),
            k,
            "{name}: classes merged after {what}"
        );
    }
}

fn check_symmetry_invariance(name: &str, seed: u64, all: bool) {
    let mut rng = StdRng::seed_from_u64(seed);
    let welded = model_from_mesh(fixtures::build(name).unwrap(), &LoadOptions::default())
        .unwrap()
        .mesh;
    let base = analyse(&welded);
    let same = |p: DVec3| p;

    // The default r derives from the axis-aligned bounding box, which a rotation
    // changes (the turned fence's box diagonal grows enough for 2r to pass the post
    // width): the moved model is the same object, so it gets the same r.
    let (rotation, offset) = random_motion(&mut rng);
    let moved = analyse_with(
        &welded.transformed(rotation, offset),
        Some(base.symmetry.radius),
    );
    assert_same_classes(name, "a random rigid motion", &base, &moved, |p| {
        rotation * p + offset
    });

    // The radius is the model's own 2 % of its (scaled) diagonal.
    let scaled = analyse(&welded.scaled(3.7));
    assert!(
        (scaled.symmetry.radius - 3.7 * base.symmetry.radius).abs() < 1e-9 * scaled.symmetry.radius
    );
    assert_same_classes(name, "scaling by 3.7", &base, &scaled, |p| p * 3.7);

    let shuffled = analyse(&remesh::shuffle(&welded, &mut rng));
    assert_same_classes(name, "shuffling vertices and faces", &base, &shuffled, same);

    let split = analyse(&remesh::split_at_centroids(&welded));
    assert_same_classes(name, "splitting at centroids", &base, &split, same);

    if all {
        let refined = analyse(&remesh::split_at_midpoints(&welded));
        assert_same_classes(name, "splitting at edge midpoints", &base, &refined, same);
        let flipped = analyse(&remesh::flip_planar_diagonals(
            &welded,
            0.5f64.to_radians().cos(),
        ));
        assert_same_classes(name, "flipping planar diagonals", &base, &flipped, same);
    }
}

#[test]
fn fence_classes_are_invariant() {
    check_symmetry_invariance("fence", 11, true);
}

#[test]
fn tower_classes_are_invariant() {
    check_symmetry_invariance("tower", 12, true);
}

#[test]
fn bridge_classes_are_invariant() {
    check_symmetry_invariance("bridge", 13, true);
}

#[test]
fn house_classes_are_invariant() {
    check_symmetry_invariance("house", 14, true);
}

#[test]
fn castle_classes_are_invariant() {
    check_symmetry_invariance("castle", 15, true);
}

#[test]
fn window_wall_classes_are_invariant() {
    check_symmetry_invariance("window-wall", 16, true);
    check_symmetry_invariance("window-wall-flawed", 17, true);
}

// ---- 5. sensitivity ----------------------------------------------------------------

#[test]
fn moving_a_window_corner_by_a_tenth_of_epsilon_keeps_the_classes() {
    let mesh = fixtures::build("house").unwrap();
    let model = model_from_mesh(mesh, &LoadOptions::default()).unwrap();
    let base = analyse_model(model.clone(), None);
    // The top-right corner of the second window of the second floor on the front face
    // (window lower-left at (50, 55), 10 × 15), moved along +x in the wall plane.
    let corner = DVec3::new(60.0, 0.0, 70.0);
    let shift = 0.1 * model.tolerances.epsilon;
    let mut moved = model;
    let v = moved
        .mesh
        .positions
        .iter()
        .position(|p| p.distance(corner) < 1e-6)
        .expect("window corner vertex");
    moved.mesh.positions[v].x += shift;
    let nudged = analyse_model(moved, None);
    assert_eq!(nudged.features.corners.len(), base.features.corners.len());
    assert_same_classes(
        "house",
        "moving a window corner by 0.1 ε",
        &base,
        &nudged,
        |p| {
            if p.distance(corner) < 1e-6 {
                p + DVec3::X * shift
            } else {
                p
            }
        },
    );
    assert_poses("house, nudged", &nudged);

    // The same through the fixture: a window wall whose flaw is 0.1 ε.
    let plain = fixture("window-wall");
    let params = WindowWallParams {
        flaw_fraction: 0.1 * plain.model.tolerances.epsilon / 10.0,
        ..Default::default()
    };
    let tiny = analyse(&fixtures::window_wall_flawed(&params).unwrap());
    assert_eq!(tiny.symmetry.class_sizes(), vec![48, 48, 8]);
    assert_partition("window wall, flaw 0.1 ε", &tiny, window_wall_label);
}

#[test]
fn the_flawed_window_splits_off_exactly_the_corners_next_to_its_tilted_jamb() {
    // The flaw moves the top-right corner of the window at (50, 55) from (60, 70) to
    // (60.1, 70): the right jamb tilts by atan(0.1 / 15) = 0.38° (under the 0.5°
    // normal tolerance, but 7.5 mm up the jamb it is 0.05 mm ≈ 2.7 ε off), the top
    // edge stays horizontal. The contexts (2r = 7.51) of the bottom-right and
    // top-right corners contain the jamb, on the face and at the recess bottom: 4
    // corners, each now alone (the jamb meets the sill at 90.38° and the lintel at
    // 89.62°, no other corner has such angles). The left corners are 10 (10.1) from
    // the right ones and see only the unchanged left jamb and horizontal edges: they
    // stay in the classes of every other window, 44 + 2 = 46 each.
    let clean = fixture("window-wall");
    let flawed = fixture("window-wall-flawed");
    assert_eq!(flawed.symmetry.class_sizes(), vec![46, 46, 8, 1, 1, 1, 1]);
    let affected =
        |p: DVec3| (near(p.x, 60.0) && near(p.z, 55.0)) || (near(p.x, 60.1) && near(p.z, 70.0));
    assert_partition("flawed window wall", &flawed, |p| {
        if affected(p) {
            format!("flawed {p:.2}")
        } else {
            window_wall_label(p)
        }
    });
    // Every unaffected corner keeps its class from the clean wall.
    let mut image: HashMap<u32, u32> = HashMap::new();
    for c in 0..flawed.features.corners.len() {
        let p = flawed.position(c);
        if affected(p) {
            assert_eq!(
                flawed.symmetry.classes[flawed.symmetry.class_of_corner[c] as usize]
                    .members
                    .len(),
                1
            );
            continue;
        }
        let k = flawed.symmetry.class_of_corner[c];
        let l = clean.class_at(p);
        assert_eq!(
            *image.entry(l).or_insert(k),
            k,
            "corner at {p} changed class"
        );
    }
    assert_eq!(image.len(), 3);
}

// ---- 6. determinism and work ---------------------------------------------------------

#[test]
fn the_analysis_is_deterministic() {
    for name in ["tower", "castle"] {
        let mesh = fixtures::build(name).unwrap();
        let mut first = analyse(&mesh).symmetry;
        let mut second = analyse(&mesh).symmetry;
        first.stats.seconds = 0.0;
        second.stats.seconds = 0.0;
        assert_eq!(first, second, "{name}");
    }
}

/// Corners grouped by what any sound signature must agree on: numbers of lines and
/// regions at the corner and of other corners within 2r (a range, given ε).
fn compatible_classes(a: &Analysed) -> usize {
    let g = ContextGeometry::new(&a.model.mesh, &a.features);
    let context = 2.0 * a.symmetry.radius;
    let eps = a.model.tolerances.epsilon;
    let n = a.features.corners.len();
    let describe = |c: usize| {
        let ctx = g.corner_context(c);
        let p = a.position(c);
        let (mut sure, mut maybe) = (0, 0);
        for d in 0..n {
            let dist = a.position(d).distance(p);
            if d != c && dist < context - eps {
                sure += 1;
            } else if d != c && dist <= context + eps {
                maybe += 1;
            }
        }
        (
            ctx.line_directions.len(),
            ctx.region_normals.len(),
            sure,
            sure + maybe,
        )
    };
    // A class is filed under the keys of all its members, so take all of them.
    let described: Vec<_> = (0..n).map(describe).collect();
    (0..n)
        .map(|c| {
            let (l, r, lo, hi) = described[c];
            a.symmetry
                .classes
                .iter()
                .filter(|class| {
                    class.members.iter().any(|&m| {
                        let (l2, r2, lo2, hi2) = described[m as usize];
                        l == l2 && r == r2 && lo <= hi2 && lo2 <= hi
                    })
                })
                .count()
        })
        .sum()
}

#[test]
fn comparisons_stay_within_the_classes_a_signature_cannot_tell_apart() {
    // Each corner is compared only with representatives of classes in its buckets.
    // Corners that differ in their numbers of lines, regions or nearby corners must
    // never meet, so the comparisons are at most the sum over corners of the classes
    // agreeing in those numbers (much less than corners × classes).
    for name in fixtures::NAMES {
        let a = fixture(name);
        let stats = &a.symmetry.stats;
        let bound = compatible_classes(&a);
        println!(
            "{name}: {} corners, {} classes, {} buckets, {} comparisons (bound {bound}, corners × classes {}), {} samples, {:.3} s",
            stats.corners,
            a.symmetry.classes.len(),
            stats.buckets,
            stats.comparisons,
            stats.corners * a.symmetry.classes.len(),
            stats.samples,
            stats.seconds
        );
        assert_eq!(stats.corners, a.features.corners.len());
        assert!(
            stats.comparisons <= bound,
            "{name}: {} > {bound}",
            stats.comparisons
        );
    }
}

/// A slab with `holes` blind triangular holes in a row, hole k with apex angle
/// 40° + 5°·k, so the number of classes grows with the number of corners.
fn slab_with_triangle_holes(holes: usize) -> Mesh {
    let slab = Solid::box_between(
        DVec3::new(-10.0, -10.0, -5.0),
        DVec3::new(30.0 * holes as f64, 20.0, 0.0),
    );
    let cutters = Solid::union_all((0..holes).map(|k| {
        let half = (20.0 + 2.5 * k as f64).to_radians();
        let triangle = vec![
            glam::DVec2::new(0.0, 0.0),
            glam::DVec2::new(12.0 * half.sin(), 12.0 * half.cos()),
            glam::DVec2::new(-12.0 * half.sin(), 12.0 * half.cos()),
        ];
        Solid::extrude(&[triangle], 4.0).translate(DVec3::new(30.0 * k as f64, 0.0, -2.0))
    }));
    slab.difference(&cutters).to_mesh()
}

#[test]
fn comparisons_grow_linearly_when_classes_grow_with_the_model() {
    // With r = 0.8 fixed (2r = 1.6 < the 2 mm hole depth and far less than the
    // sides, ≥ 8 mm), each corner sees only its own wedge: classes are the distinct
    // apex (40° + 5°k) and base (70° − 2.5°k) angles, at the top and the bottom. Comparing every corner
    // with every class would grow with holes²; with working signatures each corner
    // meets a bounded number of representatives.
    let mut per_corner = Vec::new();
    for holes in [4, 16] {
        let a = analyse_with(&slab_with_triangle_holes(holes), Some(0.8));
        let s = &a.symmetry.stats;
        println!(
            "{holes} holes: {} corners, {} classes, {} comparisons",
            s.corners,
            a.symmetry.classes.len(),
            s.comparisons
        );
        assert!(a.symmetry.classes.len() >= 3 * holes);
        per_corner.push(s.comparisons as f64 / s.corners as f64);
    }
    assert!(
        per_corner[1] <= 1.5 * per_corner[0] + 1.0,
        "comparisons per corner {per_corner:?}"
    );
}

/// The fence with half its edges split 0.01 mm from one end (the slivers a boolean
/// seam leaves: each triangle becomes a fan over its split edges), as the issue's
/// noisy fence had.
fn with_slivers(mesh: &Mesh, rng: &mut StdRng) -> Mesh {
    use rand::RngExt;
    let mut positions = mesh.positions.clone();
    let mut split: std::collections::HashMap<(u32, u32), Option<u32>> = Default::default();
    let mut triangles = Vec::new();
    for t in &mesh.triangles {
        let mut polygon = Vec::new();
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            polygon.push(a);
            let key = (a.min(b), a.max(b));
            let inserted = *split.entry(key).or_insert_with(|| {
                rng.random_bool(0.5).then(|| {
                    let (p, q) = (positions[key.0 as usize], positions[key.1 as usize]);
                    let along = (0.01 / p.distance(q)).min(0.5);
                    positions.push(p.lerp(q, along));
                    (positions.len() - 1) as u32
                })
            });
            polygon.extend(inserted);
        }
        for k in 1..polygon.len() - 1 {
            triangles.push([polygon[0], polygon[k], polygon[k + 1]]);
        }
    }
    Mesh {
        positions,
        triangles,
    }
}

/// Issue 15: noise below ε must not split corner classes. Every vertex of the fence
/// is moved by up to 4 µm per coordinate (ε is 22 µm here), and on odd seeds half
/// its edges are split into slivers first. Two things had split the classes:
/// - the motions between corners come from local frames whose short edges the
///   jitter tilts, which at the context's 2r moved samples by more than ε (4 to 6
///   rigid types instead of 3): nearly right motions are now turned about the corner
///   to fit the samples before they are verified at ε;
/// - a thin triangle whose normal the jitter tilted past the normal tolerance
///   started a region of its own (seed 2): normals are now compared within the tilt
///   that ε can give a triangle of that height, its vertices still within ε.
///
/// Every seed must keep the clean fence's features and its classes.
#[test]
fn sub_epsilon_jitter_keeps_the_fences_corner_classes() {
    use rand::RngExt;
    let clean = fixture("fence");
    let epsilon = clean.model.tolerances.epsilon;
    // ±ε/10 per coordinate, the ratio (4 µm at its ε of 40 µm): every vertex
    // moves by at most 0.17ε. Two noisy copies of a plate can differ in thickness by
    // four times the noise (each face of each copy moves), and no motion can take
    // that out: at ±ε/8 one corner of 104 stays apart on seed 5 (1.01ε after the
    // fit), docs/reliability.md.
    let jitter = epsilon / 10.0;
    let feature_counts = |a: &Analysed| {
        (
            a.features.regions.len(),
            a.features.lines.len(),
            a.features.corners.len(),
        )
    };
    for seed in 1..=8 {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut mesh = fixtures::build("fence").unwrap();
        if seed % 2 == 1 {
            mesh = with_slivers(&mesh, &mut rng);
        }
        for p in &mut mesh.positions {
            *p += DVec3::new(
                rng.random_range(-jitter..jitter),
                rng.random_range(-jitter..jitter),
                rng.random_range(-jitter..jitter),
            );
        }
        let jittered = analyse(&mesh);
        assert_eq!(
            feature_counts(&jittered),
            feature_counts(&clean),
            "seed {seed}: regions, lines, corners"
        );
        assert_eq!(
            jittered.symmetry.class_sizes(),
            clean.symmetry.class_sizes(),
            "seed {seed}"
        );
    }
}
