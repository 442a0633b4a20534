use glam::{DAffine3, DQuat, DVec3};

use super::*;
use crate::mesh::{BoundingBox, Mesh};

const WHITE: [u8; 3] = [255, 255, 255];

/// Axis-aligned box with outward counter-clockwise triangles.
fn box_mesh(min: DVec3, max: DVec3) -> Mesh {
    let positions: Vec<DVec3> = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let centre = (min + max) * 0.5;
    let mut triangles = Vec::new();
    for q in quads {
        for mut t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let [a, b, c] = t.map(|i: u32| positions[i as usize]);
            if (b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) < 0.0 {
                t.swap(1, 2);
            }
            triangles.push(t);
        }
    }
    Mesh::new(positions, triangles)
}

fn unit_cube() -> Mesh {
    box_mesh(DVec3::ZERO, DVec3::ONE)
}

fn count_not(image: &Image, colour: [u8; 3]) -> usize {
    image.pixels().iter().filter(|&&p| p != colour).count()
}

fn is_dark(p: [u8; 3]) -> bool {
    p.iter().all(|&c| c < 90)
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn front_view_of_cube_is_the_expected_square() {
    let cube = unit_cube();
    let scene = Scene::new().with(SceneMesh::new(&cube).colour([200, 60, 60]).outline(false));
    let camera = Camera::front().with_margin(0.1);
    let image = render(&scene, &camera, 200, 160).unwrap();
    // Margin 16 px of the 160 px side: the square is 128 px, centred.
    let expected = 128.0 * 128.0;
    let covered = count_not(&image, WHITE) as f64;
    assert!(
        (covered - expected).abs() / expected < 0.03,
        "covered {covered}, expected {expected}"
    );
    for (x, y) in [
        (5, 5),
        (30, 80),
        (170, 80),
        (100, 10),
        (100, 150),
        (199, 159),
    ] {
        assert_eq!(
            image.get(x, y),
            Some(WHITE),
            "({x},{y}) should be background"
        );
    }
    // Only the front face is seen: one flat colour inside.
    let inside = image.get(100, 80).unwrap();
    assert_ne!(inside, WHITE);
    for (x, y) in [(40, 20), (159, 20), (40, 139), (159, 139), (70, 100)] {
        assert_eq!(image.get(x, y), Some(inside), "({x},{y})");
    }
}

#[test]
fn three_quarter_view_gives_three_shades_as_lit() {
    let cube = unit_cube();
    let base = [200, 180, 160];
    let mut scene = Scene::new().with(SceneMesh::new(&cube).colour(base).outline(false));
    scene.options.lighting = Lighting {
        ambient: 0.2,
        lights: vec![Light {
            direction: DVec3::new(-0.3, 0.8, 0.5),
            intensity: 0.8,
        }],
    };
    let camera = Camera::three_quarter();
    let (w, h) = (300, 300);
    let view = camera.resolve(&scene, w, h);
    let image = render_view(&scene, &view).unwrap();
    let faces = [
        (DVec3::new(0.5, 0.0, 0.5), DVec3::NEG_Y),
        (DVec3::new(0.0, 0.5, 0.5), DVec3::NEG_X),
        (DVec3::new(0.5, 0.5, 1.0), DVec3::Z),
    ];
    let mut seen = Vec::new();
    for (centre, normal) in faces {
        let p = view.project(centre).unwrap();
        let got = image.get(p.x as u32, p.y as u32).unwrap();
        let s = scene
            .options
            .lighting
            .shade(view.direction_to_camera(normal));
        let want = base.map(|c| (c as f64 * s).round() as u8);
        for k in 0..3 {
            assert!(
                got[k].abs_diff(want[k]) <= 2,
                "face {normal}: got {got:?}, want {want:?}"
            );
        }
        seen.push(got);
    }
    for i in 0..3 {
        for j in i + 1..3 {
            let diff: u32 = (0..3).map(|k| seen[i][k].abs_diff(seen[j][k]) as u32).sum();
            assert!(
                diff > 30,
                "faces {i} and {j} look alike: {:?} {:?}",
                seen[i],
                seen[j]
            );
        }
    }
}

#[test]
fn nearer_cube_wins_in_the_z_buffer() {
    let big = box_mesh(DVec3::splat(-1.0), DVec3::splat(1.0));
    let front = box_mesh(DVec3::new(-0.25, -1.6, -0.25), DVec3::new(0.25, -1.1, 0.25));
    let behind = box_mesh(DVec3::new(-0.25, 1.1, -0.25), DVec3::new(0.25, 1.6, 0.25));
    let (red, blue) = ([220, 0, 0], [0, 0, 220]);
    for camera in [Camera::front(), Camera::perspective(0.0, 0.0, 40.0)] {
        for small in [&front, &behind] {
            for red_first in [true, false] {
                let r = SceneMesh::new(small).colour(red).outline(false);
                let b = SceneMesh::new(&big).colour(blue).outline(false);
                let scene = if red_first {
                    Scene::new().with(r).with(b)
                } else {
                    Scene::new().with(b).with(r)
                };
                let image = render(&scene, &camera, 100, 100).unwrap();
                let centre = image.get(50, 50).unwrap();
                let in_front = std::ptr::eq(small, &front);
                // Lit colours: red has only a red channel, blue only blue.
                if in_front {
                    assert!(centre[0] > 100 && centre[2] == 0, "{centre:?}");
                } else {
                    assert!(centre[2] > 100 && centre[0] == 0, "{centre:?}");
                }
            }
        }
    }
}

#[test]
fn automatic_framing_keeps_vertices_inside_the_margin() {
    let cube = unit_cube();
    let mut seed = 7u64;
    for round in 0..30 {
        let axis = DVec3::new(
            lcg(&mut seed) - 0.5,
            lcg(&mut seed) - 0.5,
            lcg(&mut seed) - 0.5,
        );
        let rotation = DQuat::from_axis_angle(axis.normalize_or(DVec3::Z), lcg(&mut seed) * 6.3);
        let shift = DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) * 50.0;
        let transform = DAffine3::from_rotation_translation(rotation, shift)
            * DAffine3::from_scale(DVec3::splat(3.0));
        let scene = Scene::new().with(SceneMesh::new(&cube).transform(transform));
        let camera = match round % 3 {
            0 => Camera::three_quarter(),
            1 => Camera::perspective(lcg(&mut seed) * 360.0, lcg(&mut seed) * 90.0, 45.0),
            _ => Camera::top(),
        };
        let (w, h) = [(300, 200), (200, 300), (256, 256)][round % 3];
        let view = camera.resolve(&scene, w, h);
        let margin = DEFAULT_MARGIN_PX(w, h);
        let projected: Vec<_> = cube
            .positions
            .iter()
            .map(|&p| view.project(transform.transform_point3(p)).unwrap())
            .collect();
        let eps = 1e-6;
        for p in &projected {
            assert!(
                p.x >= margin - eps && p.x <= w as f64 - margin + eps,
                "round {round}: x {}",
                p.x
            );
            assert!(
                p.y >= margin - eps && p.y <= h as f64 - margin + eps,
                "round {round}: y {}",
                p.y
            );
        }
        // Tight in one direction: the picture is as large as the margin allows.
        let min_x = projected.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
        let min_y = projected.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
        assert!(
            (min_x - margin).abs() < 1e-6 || (min_y - margin).abs() < 1e-6,
            "round {round}: not tight"
        );
        // And the drawn picture, lines included, leaves the border free.
        let image = render_view(&scene, &view).unwrap();
        let border = (margin - 2.0) as u32;
        for y in 0..h {
            for x in 0..w {
                if x < border || y < border || x >= w - border || y >= h - border {
                    assert_eq!(image.get(x, y), Some(WHITE), "round {round}: ({x},{y})");
                }
            }
        }
    }
}

#[allow(non_snake_case)]
fn DEFAULT_MARGIN_PX(w: u32, h: u32) -> f64 {
    camera::DEFAULT_MARGIN * w.min(h) as f64
}

#[test]
fn outlines_follow_the_silhouette_and_hide_hidden_edges() {
    let cube = unit_cube();
    let scene = Scene::new().with(SceneMesh::new(&cube).colour([200, 200, 200]));
    let front = render(&scene, &Camera::front().with_margin(0.1), 200, 160).unwrap();
    // Square spans x 36..164, y 16..144.
    for (x, y) in [
        (36, 80),
        (163, 80),
        (100, 16),
        (100, 143),
        (36, 30),
        (120, 143),
    ] {
        assert!(
            is_dark(front.get(x, y).unwrap()),
            "({x},{y}) = {:?}",
            front.get(x, y)
        );
    }
    // The front face's diagonal is not a crease: no line inside.
    for (x, y) in [(100, 80), (60, 40), (140, 120)] {
        assert!(!is_dark(front.get(x, y).unwrap()), "({x},{y})");
    }

    let view = Camera::three_quarter().resolve(&scene, 300, 300);
    let image = render_view(&scene, &view).unwrap();
    // The nearest corner joins three visible creases.
    let near = view.project(DVec3::new(0.0, 0.0, 1.0)).unwrap();
    assert!(is_dark(image.get(near.x as u32, near.y as u32).unwrap()));
    // The farthest corner is hidden, and so are the three edges meeting there.
    let far = view.project(DVec3::new(1.0, 1.0, 0.0)).unwrap();
    for dy in -4..=4 {
        for dx in -4..=4 {
            let p = image
                .get((far.x as i64 + dx) as u32, (far.y as i64 + dy) as u32)
                .unwrap();
            assert!(
                !is_dark(p) && p != WHITE,
                "hidden edge shows at {dx},{dy}: {p:?}"
            );
        }
    }
}

#[test]
fn colour_edges_mark_tile_boundaries_only_when_asked() {
    let cube = unit_cube();
    // Triangles of each face alternate between two colours: the face diagonals
    // become tile boundaries.
    let colours: Vec<_> = (0..cube.triangles.len())
        .map(|t| palette::type_colour(t % 2))
        .collect();
    let camera = Camera::front().with_margin(0.1);
    let with = Scene::new().with(SceneMesh::new(&cube).triangle_colours(colours.clone()));
    let without = Scene::new().with(
        SceneMesh::new(&cube)
            .triangle_colours(colours)
            .colour_edges(false),
    );
    let a = render(&with, &camera, 200, 160).unwrap();
    let b = render(&without, &camera, 200, 160).unwrap();
    // Somewhere on the front diagonal the line darkens the picture.
    let darker = |p: [u8; 3], q: [u8; 3]| {
        p.iter()
            .zip(q)
            .map(|(&x, y)| y as i32 - x as i32)
            .sum::<i32>()
    };
    let diagonal_darkening: Vec<i32> = (40..160)
        .step_by(10)
        .map(|x| {
            let y = 16 + ((x - 36) as f64 * 128.0 / 128.0) as u32;
            let (x0, y0) = (x, y.min(143));
            // Either diagonal: take the darker of the two points.
            let y1 = 159 - y0;
            darker(a.get(x0, y0).unwrap(), b.get(x0, y0).unwrap())
                .max(darker(a.get(x0, y1).unwrap(), b.get(x0, y1).unwrap()))
        })
        .collect();
    assert!(
        diagonal_darkening.iter().all(|&d| d > 40),
        "{diagonal_darkening:?}"
    );
    // Away from the diagonal both pictures agree.
    assert_eq!(a.get(100, 30), b.get(100, 30));
}

#[test]
fn png_round_trip() {
    let cube = unit_cube();
    let scene = Scene::new().with(SceneMesh::new(&cube).colour(palette::type_colour(3)));
    let image = render(&scene, &Camera::three_quarter(), 64, 48).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.png");
    image.save_png(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (64, 48));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let decoded = &buf[..info.buffer_size()];
    assert_eq!(decoded, image.pixels().as_flattened());
    for (x, y) in [(0, 0), (32, 24), (63, 47), (20, 30)] {
        let i = (y * 64 + x) * 3;
        assert_eq!(&decoded[i..i + 3], &image.get(x as u32, y as u32).unwrap());
    }
    // No temporary file left beside it.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn save_errors_name_the_path() {
    let image = Image::new(4, 4, WHITE);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("x.png");
    match image.save_png(&path) {
        Err(RenderError::Io { path: p, .. }) => assert_eq!(p, path),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Image::new(0, 3, WHITE).save_png(dir.path().join("e.png")),
        Err(RenderError::EmptyImage { .. })
    ));
}

#[test]
fn degenerate_input_does_not_panic() {
    let camera = Camera::three_quarter();
    assert!(matches!(
        render(&Scene::new(), &camera, 0, 10),
        Err(RenderError::EmptyImage { .. })
    ));
    assert!(matches!(
        render(&Scene::new(), &camera, 10, 0),
        Err(RenderError::EmptyImage { .. })
    ));
    assert!(matches!(
        render(&Scene::new(), &camera, 1 << 20, 1 << 20),
        Err(RenderError::TooLarge { .. })
    ));
    let empty = render(&Scene::new(), &camera, 10, 10).unwrap();
    assert_eq!(count_not(&empty, WHITE), 0);

    // All vertices in one point, collinear triangles, an out-of-range index.
    let point = box_mesh(DVec3::ONE, DVec3::ONE);
    let mut odd = Mesh::new(
        vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0, DVec3::Y],
        vec![[0, 1, 2], [0, 0, 3], [0, 1, 9], [0, 1, 3]],
    );
    odd.positions.push(DVec3::splat(1e-300));
    for projection in [
        Projection::Orthographic,
        Projection::Perspective { fov_y_deg: 50.0 },
    ] {
        let cam = Camera::looking_from(DVec3::new(-1.0, -2.0, 1.0), DVec3::Z, projection);
        for mesh in [&point, &odd, &Mesh::default()] {
            let scene = Scene::new().with(SceneMesh::new(mesh).two_sided(true));
            render(&scene, &cam, 17, 9).unwrap();
            render(&scene, &Camera::top(), 1, 1).unwrap();
        }
    }
    // The one proper triangle of `odd` is drawn.
    let scene = Scene::new().with(SceneMesh::new(&odd).two_sided(true).colour([0, 0, 0]));
    let image = render(&scene, &Camera::top(), 40, 40).unwrap();
    assert!(count_not(&image, WHITE) > 100);
}

#[test]
fn eye_inside_a_box_sees_walls_everywhere_when_two_sided() {
    let room = box_mesh(DVec3::splat(-1.0), DVec3::splat(1.0));
    let tiny = BoundingBox {
        min: DVec3::new(0.29, -0.21, -0.96),
        max: DVec3::new(0.31, -0.19, -0.94),
    };
    // The eye sits just above the floor, so floor triangles cross the near plane.
    let camera = Camera::perspective(-30.0, 10.0, 90.0).with_bounds(tiny);
    let one_sided = Scene::new().with(SceneMesh::new(&room).colour([100, 150, 200]));
    let image = render(&one_sided, &camera, 60, 40).unwrap();
    assert_eq!(count_not(&image, WHITE), 0, "inside faces are back faces");
    let two_sided = Scene::new().with(
        SceneMesh::new(&room)
            .colour([100, 150, 200])
            .two_sided(true)
            .outline(false),
    );
    let image = render(&two_sided, &camera, 60, 40).unwrap();
    assert_eq!(
        count_not(&image, WHITE),
        60 * 40,
        "walls, floor and ceiling cover the view"
    );
}

#[test]
fn open_triangle_facing_away_needs_two_sided() {
    // Normal +y: faces away from a front camera (eye at -y).
    let tri = Mesh::new(vec![DVec3::ZERO, DVec3::Z, DVec3::X], vec![[0, 1, 2]]);
    assert!(tri.triangle_normal(0).y > 0.5);
    let one = Scene::new().with(SceneMesh::new(&tri).colour([0, 120, 0]));
    let two = Scene::new().with(SceneMesh::new(&tri).colour([0, 120, 0]).two_sided(true));
    assert_eq!(
        count_not(&render(&one, &Camera::front(), 50, 50).unwrap(), WHITE),
        0
    );
    assert!(count_not(&render(&two, &Camera::front(), 50, 50).unwrap(), WHITE) > 500);
}

#[test]
fn mirrored_transform_keeps_faces_visible() {
    let cube = unit_cube();
    let mirror = DAffine3::from_scale(DVec3::new(-1.0, 1.0, 1.0));
    let plain = Scene::new().with(SceneMesh::new(&cube).outline(false));
    let mirrored = Scene::new().with(SceneMesh::new(&cube).transform(mirror).outline(false));
    let camera = Camera::three_quarter();
    let a = count_not(&render(&plain, &camera, 100, 100).unwrap(), WHITE);
    let b = count_not(&render(&mirrored, &camera, 100, 100).unwrap(), WHITE);
    assert!(a > 2000 && a.abs_diff(b) < a / 50, "{a} vs {b}");
}

#[test]
fn supersampling_smooths_edges() {
    let cube = unit_cube();
    let colour = [0, 0, 0];
    let mut scene = Scene::new().with(SceneMesh::new(&cube).colour(colour).outline(false));
    let camera = Camera::orthographic(20.0, 0.0);
    let mixed = |image: &Image| {
        image
            .pixels()
            .iter()
            .filter(|&&p| p != WHITE && p[0] == p[1] && p[0] > 0)
            .count()
    };
    scene.options.supersample = 1;
    scene.options.lighting = Lighting {
        ambient: 0.0,
        lights: vec![],
    };
    let hard = render(&scene, &camera, 80, 80).unwrap();
    assert_eq!(mixed(&hard), 0);
    scene.options.supersample = 3;
    let soft = render(&scene, &camera, 80, 80).unwrap();
    assert!(mixed(&soft) > 20, "{}", mixed(&soft));
}

#[test]
fn text_labels_draw_on_rendered_images() {
    let mut image = Image::new(60, 20, WHITE);
    let w = image.draw_text(2, 2, "T12 x3", [0, 0, 0], 1);
    assert_eq!(w, text_size("T12 x3", 1).0);
    assert!(count_not(&image, WHITE) > 30);
}

/// Pictures to look at: `cargo test --lib render::tests::preview -- --ignored`
/// writes /tmp/render-*.png.
#[test]
#[ignore]
fn preview_images() {
    use crate::csg::Solid;
    let castle = Solid::union_all([
        Solid::box_between(DVec3::new(0.0, 0.0, 0.0), DVec3::new(60.0, 40.0, 20.0)),
        Solid::cylinder(8.0, 8.0, 34.0, 24).translate(DVec3::new(0.0, 0.0, 0.0)),
        Solid::cylinder(8.0, 8.0, 34.0, 24).translate(DVec3::new(60.0, 0.0, 0.0)),
        Solid::cylinder(8.0, 6.0, 30.0, 24).translate(DVec3::new(0.0, 40.0, 0.0)),
        Solid::cylinder(8.0, 6.0, 30.0, 24).translate(DVec3::new(60.0, 40.0, 0.0)),
        Solid::sphere(14.0, 48).translate(DVec3::new(30.0, 20.0, 20.0)),
    ])
    .difference(&Solid::box_between(
        DVec3::new(24.0, -5.0, 0.0),
        DVec3::new(36.0, 5.0, 12.0),
    ))
    .to_mesh();
    // Fake tiling: 10 mm cells, most rigid types, some slippable (grey).
    let colours: Vec<_> = (0..castle.triangles.len())
        .map(|t| {
            let c = castle.corners(t);
            let m = (c[0] + c[1] + c[2]) / 3.0;
            let cell = (m / 10.0).floor();
            let h = ((cell.x as i64 * 73856093)
                ^ (cell.y as i64 * 19349663)
                ^ (cell.z as i64 * 83492791))
                .rem_euclid(97) as usize;
            if h.is_multiple_of(6) {
                palette::neutral_grey(h)
            } else {
                palette::type_colour(h % 9)
            }
        })
        .collect();
    let scene = Scene::new().with(SceneMesh::new(&castle).triangle_colours(colours.clone()));
    render(&scene, &Camera::three_quarter(), 900, 700)
        .unwrap()
        .save_png("/tmp/render-castle.png")
        .unwrap();
    render(&scene, &Camera::perspective(-40.0, 25.0, 35.0), 900, 700)
        .unwrap()
        .save_png("/tmp/render-castle-perspective.png")
        .unwrap();
    let plain = Scene::new().with(SceneMesh::new(&castle).colour(palette::type_colour(4)));
    render(&plain, &Camera::orthographic(150.0, 35.0), 600, 450)
        .unwrap()
        .save_png("/tmp/render-castle-back.png")
        .unwrap();

    // Assembly step: earlier pieces faded, the new ones in their type colours.
    let pieces: Vec<Mesh> = (0..6)
        .map(|k| {
            let x = (k % 3) as f64 * 22.0;
            let z = (k / 3) as f64 * 12.0;
            box_mesh(DVec3::new(x, 0.0, z), DVec3::new(x + 20.0, 20.0, z + 10.0))
        })
        .collect();
    let mut step = Scene::new();
    for (k, p) in pieces.iter().enumerate() {
        let m = SceneMesh::new(p).colour(palette::type_colour(k % 2));
        step.add(if k < 4 { m.fade(0.65) } else { m });
    }
    render(&step, &Camera::three_quarter(), 600, 450)
        .unwrap()
        .save_png("/tmp/render-step.png")
        .unwrap();

    // Plate top view with labels at the pieces' centres.
    let plate = box_mesh(DVec3::new(0.0, 0.0, -1.0), DVec3::new(120.0, 80.0, 0.0));
    let layout: Vec<(Mesh, usize)> = (0..8)
        .map(|k| {
            let (x, y) = ((k % 4) as f64 * 28.0 + 6.0, (k / 4) as f64 * 36.0 + 8.0);
            (
                box_mesh(DVec3::new(x, y, 0.0), DVec3::new(x + 22.0, y + 28.0, 8.0)),
                k % 3,
            )
        })
        .collect();
    let mut top = Scene::new().with(SceneMesh::new(&plate).colour([235, 235, 238]));
    for (m, t) in &layout {
        top.add(SceneMesh::new(m).colour(palette::type_colour(*t)));
    }
    let view = Camera::top().with_margin(0.04).resolve(&top, 600, 420);
    let mut image = render_view(&top, &view).unwrap();
    for (m, t) in &layout {
        let c = view.project(m.bounding_box().unwrap().center()).unwrap();
        let label = format!("T{t}");
        let (w, h) = text_size(&label, 2);
        image.draw_text(
            c.x as i64 - w as i64 / 2,
            c.y as i64 - h as i64 / 2,
            &label,
            palette::OUTLINE,
            2,
        );
    }
    image.draw_text(8, 6, "Plate 1/1  8 pieces", palette::OUTLINE, 2);
    image.save_png("/tmp/render-plate.png").unwrap();

    // Palette and font.
    let mut swatches = Image::new(820, 170, WHITE);
    for i in 0..40 {
        let (x, y) = ((i % 20) as i64 * 40 + 10, (i / 20) as i64 * 60 + 10);
        swatches.fill_rect(x, y, 36, 36, palette::type_colour(i));
        swatches.draw_text(x + 6, y + 40, &i.to_string(), palette::OUTLINE, 1);
    }
    for k in 0..6 {
        swatches.fill_rect(10 + k as i64 * 40, 128, 36, 16, palette::neutral_grey(k));
    }
    swatches.draw_text(
        260,
        130,
        " !\"#$%&'()*+,-./0123456789:;<=>?@ABCDEFGHIJKLMNOPQRSTUVWXYZ",
        [0, 0, 0],
        1,
    );
    swatches.draw_text(
        260,
        150,
        "[\\]^_`abcdefghijklmnopqrstuvwxyz{|}~",
        [0, 0, 0],
        1,
    );
    swatches.save_png("/tmp/render-palette.png").unwrap();
}

/// Speed check: `cargo test --release --lib render::tests::speed -- --ignored --nocapture`.
#[test]
#[ignore]
fn speed_100k_triangles() {
    let sphere = crate::csg::Solid::sphere(50.0, 448).to_mesh();
    let colours: Vec<_> = (0..sphere.triangles.len())
        .map(|t| palette::type_colour(t / 500 % 12))
        .collect();
    let scene = Scene::new().with(SceneMesh::new(&sphere).triangle_colours(colours));
    let start = std::time::Instant::now();
    let image = render(&scene, &Camera::three_quarter(), 1200, 900).unwrap();
    let elapsed = start.elapsed();
    eprintln!(
        "{} triangles, 1200x900, 2x2 SSAA: {elapsed:?}",
        sphere.triangles.len()
    );
    image.save_png("/tmp/render-sphere.png").unwrap();
}

#[test]
fn lines_of_occluded_meshes_stay_hidden() {
    // A small cube fully behind a big one, seen three-quarter: its silhouette and
    // creases are front-facing edges, only the z-buffer can hide them.
    let big = box_mesh(DVec3::splat(-1.0), DVec3::splat(1.0));
    let small = box_mesh(DVec3::new(0.2, 1.5, -0.3), DVec3::new(0.6, 1.9, 0.1));
    let bounds = BoundingBox {
        min: DVec3::splat(-2.0),
        max: DVec3::splat(2.0),
    };
    for camera in [
        Camera::three_quarter(),
        Camera::perspective(-35.0, 30.0, 40.0),
    ] {
        let camera = camera.with_bounds(bounds);
        let alone = Scene::new().with(SceneMesh::new(&big));
        let both = Scene::new()
            .with(SceneMesh::new(&big))
            .with(SceneMesh::new(&small).colour([200, 0, 0]));
        let view = camera.resolve(&both, 200, 200);
        // The small cube's nearest corner projects inside the big cube's picture.
        let p = view.project(DVec3::new(0.2, 1.5, 0.1)).unwrap();
        let a = render_view(&alone, &view).unwrap();
        assert_ne!(a.get(p.x as u32, p.y as u32), Some(WHITE));
        assert_eq!(a, render_view(&both, &view).unwrap());
    }
}
