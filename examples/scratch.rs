use glam::DVec3;
use tilekit::csg::Solid;
fn main() {
    let path = std::env::args().nth(1);
    let mesh = match path {
        Some(p) => {
            let m = tilekit::mesh::io::read_file(std::path::Path::new(&p)).unwrap();
            tilekit::mesh::weld::weld(&m, 1e-7).0
        }
        None => {
            let s = Solid::sphere(2.0, 16)
                .intersection(&Solid::box_between(DVec3::splat(-0.3), DVec3::splat(5.0)))
                .difference(
                    &Solid::cylinder(0.7, 0.7, 9.0, 16).translate(DVec3::new(0.4, 0.5, -2.0)),
                );
            s.to_mesh()
        }
    };
    let c = tilekit::check::solid_check(&mesh, 0.001);
    println!(
        "{} tris, pairs {}, first {:?}, defects {:?}",
        mesh.triangles.len(),
        c.self_intersecting_pairs,
        c.first_self_intersection,
        c.defects.iter().map(|d| d.to_string()).collect::<Vec<_>>()
    );
    if let Some(p) = c.first_self_intersection {
        // print the triangles near p
        for t in 0..mesh.triangles.len() {
            let [a, b, cc] = mesh.corners(t);
            let q = tilekit::mesh::bvh::closest_point_on_triangle(p, a, b, cc);
            if q.distance(p) < 1e-4 {
                println!(
                    "  tri {t}: {a:?} {b:?} {cc:?} h={}",
                    tilekit::mesh::validate::smallest_height(&mesh, t)
                );
            }
        }
    }
}
