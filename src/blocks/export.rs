//! Exports of a kit for the tools people print and inspect with (DESIGN.md
//! "Blocks"): written into the kit folder beside `kit.json` and the piece STLs.
//!
//! - `kit.3mf`: every printed type once, as an object named `"<type> ×<count>"` with
//!   its print count also as object metadata (`tilekit:count`), laid out side by side
//!   on the bed so that a slicer opens it with no overlapping objects;
//! - `assembly.3mf`: one object per type and one build item per instance, placed by
//!   its pose (the 3MF `transform`) and coloured by type (core `basematerials`):
//!   the assembled model, as printed pieces;
//! - `kit.scad`: an OpenSCAD script that rebuilds every piece from `model.stl` with
//!   the same CSG expression Manifold evaluated ([`Shape`]), so that a user can edit
//!   and re-render pieces, and so that a second, independent CSG engine can check
//!   ours (tests/suite/export.rs);
//! - `assembly.png` and `pieces/<type>.png`: pictures coloured as in every other
//!   tilekit picture (rigid types from the palette, slippable types in greys).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::{DAffine3, DMat3, DVec3};
use thiserror::Error;

use super::shape::{Resolution, Shape, cylinder_frame, rotation_onto};
use super::{BlockKind, Kit};
use crate::csg::Solid;
use crate::mesh::io::threemf::{self, BuildItem, PackageObject};
use crate::mesh::{self, BoundingBox, Mesh};
use crate::render::{self, Camera, Scene, SceneMesh, palette};
use crate::symmetry::RigidMotion;

/// Picture sizes: small, so that writing a kit with a hundred types stays fast.
pub const ASSEMBLY_PICTURE: (u32, u32) = (800, 600);
pub const PIECE_PICTURE: (u32, u32) = (320, 240);
/// Gap between pieces laid out on the bed, mm.
const BED_GAP: f64 = 5.0;

#[derive(Debug, Error)]
pub enum ExportError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Mesh {
        path: PathBuf,
        #[source]
        source: mesh::WriteError,
    },
    #[error("{path}: {source}")]
    Render {
        path: PathBuf,
        #[source]
        source: render::RenderError,
    },
}

/// Write `kit.3mf`, `assembly.3mf`, `kit.scad`, `assembly.png` and
/// `pieces/<type>.png` into `dir`, which already holds `model.stl` and `pieces/`
/// ([`super::folder::write_kit_files`]). `model` is the mesh `model.stl` holds.
pub fn write_exports(dir: &Path, kit: &Kit, model: &Mesh) -> Result<(), ExportError> {
    let colours = type_colours(kit);
    let write = |path: PathBuf, bytes: &[u8]| {
        crate::files::write_atomically(&path, bytes).map_err(|source| ExportError::Io {
            path: path.clone(),
            source,
        })
    };
    let path = dir.join("kit.3mf");
    let bytes = kit_3mf(kit).map_err(|source| ExportError::Mesh {
        path: path.clone(),
        source,
    })?;
    write(path, &bytes)?;
    let path = dir.join("assembly.3mf");
    let bytes = assembly_3mf(kit, &colours).map_err(|source| ExportError::Mesh {
        path: path.clone(),
        source,
    })?;
    write(path, &bytes)?;
    write(dir.join("kit.scad"), kit_scad(kit, model).as_bytes())?;

    let picture = |path: PathBuf, image: Result<render::Image, render::RenderError>| {
        image
            .and_then(|i| i.save_png(&path))
            .map_err(|source| ExportError::Render { path, source })
    };
    let (w, h) = ASSEMBLY_PICTURE;
    picture(
        dir.join("assembly.png"),
        assembly_picture(kit, &colours, w, h),
    )?;
    let pieces = dir.join("pieces");
    std::fs::create_dir_all(&pieces).map_err(|source| ExportError::Io {
        path: pieces.clone(),
        source,
    })?;
    let (w, h) = PIECE_PICTURE;
    for (t, ty) in kit.types.iter().enumerate() {
        picture(
            pieces.join(format!("{}.png", ty.name)),
            piece_picture(kit, t, &colours, w, h),
        )?;
    }
    Ok(())
}

/// A colour per type, as tilekit's other pictures colour tiles: rigid types (and
/// cells) from the palette by their number among them, each bar and plate type a
/// neutral grey (slippable pieces are the filler between the rigid ones).
pub fn type_colours(kit: &Kit) -> Vec<[u8; 3]> {
    let (mut coloured, mut grey) = (0, 0);
    kit.types
        .iter()
        .map(|t| match t.kind {
            BlockKind::Rigid | BlockKind::Cell => {
                coloured += 1;
                palette::type_colour(coloured - 1)
            }
            BlockKind::Bar | BlockKind::Plate => {
                grey += 1;
                palette::neutral_grey(grey - 1)
            }
        })
        .collect()
}

fn affine(m: &RigidMotion) -> DAffine3 {
    DAffine3::from_mat3_translation(m.rotation, m.translation)
}

/// Where each type goes on the print bed: a translation from its frame that puts it
/// on z = 0, side by side in rows (shelf packing of the footprints, tallest rows
/// first), so no two pieces overlap. Types with no solid get a zero translation.
pub fn bed_layout(kit: &Kit) -> Vec<DVec3> {
    let boxes: Vec<Option<BoundingBox>> =
        kit.types.iter().map(|t| t.solid.bounding_box()).collect();
    let footprint = |b: &BoundingBox| b.size().truncate();
    // Rows about as wide as deep: the square root of the total footprint area.
    let area: f64 = boxes
        .iter()
        .flatten()
        .map(|b| (footprint(b).x + BED_GAP) * (footprint(b).y + BED_GAP))
        .sum();
    let widest = boxes
        .iter()
        .flatten()
        .map(|b| footprint(b).x)
        .fold(0.0, f64::max);
    let row_width = area.sqrt().max(widest);
    let mut order: Vec<usize> = (0..boxes.len()).filter(|&t| boxes[t].is_some()).collect();
    order.sort_by(|&a, &b| {
        let (fa, fb) = (footprint(&boxes[a].unwrap()), footprint(&boxes[b].unwrap()));
        fb.y.total_cmp(&fa.y).then(a.cmp(&b))
    });
    let mut out = vec![DVec3::ZERO; boxes.len()];
    let (mut x, mut y, mut row_depth) = (0.0f64, 0.0f64, 0.0f64);
    for t in order {
        let b = boxes[t].expect("filtered");
        let f = footprint(&b);
        if x > 0.0 && x + f.x > row_width {
            y += row_depth + BED_GAP;
            x = 0.0;
            row_depth = 0.0;
        }
        out[t] = DVec3::new(x - b.min.x, y - b.min.y, -b.min.z);
        x += f.x + BED_GAP;
        row_depth = row_depth.max(f.y);
    }
    out
}

/// The name a slicer shows for a type: its name and how many to print.
pub fn object_name(kit: &Kit, t: usize) -> String {
    let ty = &kit.types[t];
    format!("{} ×{}", ty.name, ty.instances.len())
}

/// `kit.3mf`: one object and one build item per type, laid out by [`bed_layout`].
pub fn kit_3mf(kit: &Kit) -> Result<Vec<u8>, mesh::WriteError> {
    let names: Vec<String> = (0..kit.types.len()).map(|t| object_name(kit, t)).collect();
    let objects: Vec<PackageObject> = kit
        .types
        .iter()
        .zip(&names)
        .map(|(ty, name)| PackageObject {
            metadata: vec![
                ("type".to_owned(), ty.name.clone()),
                ("count".to_owned(), ty.instances.len().to_string()),
            ],
            ..PackageObject::new(name, &ty.solid)
        })
        .collect();
    let items: Vec<BuildItem> = bed_layout(kit)
        .into_iter()
        .enumerate()
        .map(|(object, at)| BuildItem {
            object,
            transform: Some(DAffine3::from_translation(at)),
        })
        .collect();
    threemf::write_package(&objects, &items)
}

/// `assembly.3mf`: one object per type (its printed solid in its frame), one build
/// item per instance placed by its pose, each type in its colour.
pub fn assembly_3mf(kit: &Kit, colours: &[[u8; 3]]) -> Result<Vec<u8>, mesh::WriteError> {
    let objects: Vec<PackageObject> = kit
        .types
        .iter()
        .zip(colours)
        .map(|(ty, &colour)| PackageObject {
            metadata: vec![("count".to_owned(), ty.instances.len().to_string())],
            colour: Some(colour),
            ..PackageObject::new(&ty.name, &ty.solid)
        })
        .collect();
    let items: Vec<BuildItem> = kit
        .instances
        .iter()
        .map(|i| BuildItem {
            object: i.block_type,
            transform: Some(affine(&i.pose)),
        })
        .collect();
    threemf::write_package(&objects, &items)
}

/// The assembled model: every instance's printed solid at its pose.
pub fn assembly_picture(
    kit: &Kit,
    colours: &[[u8; 3]],
    width: u32,
    height: u32,
) -> Result<render::Image, render::RenderError> {
    let mut scene = Scene::new();
    for inst in &kit.instances {
        let ty = &kit.types[inst.block_type];
        scene.add(
            SceneMesh::new(&ty.solid)
                .transform(affine(&inst.pose))
                .colour(colours[inst.block_type]),
        );
    }
    render::render(&scene, &Camera::three_quarter(), width, height)
}

/// One type's printed solid alone, in its frame.
pub fn piece_picture(
    kit: &Kit,
    t: usize,
    colours: &[[u8; 3]],
    width: u32,
    height: u32,
) -> Result<render::Image, render::RenderError> {
    let scene = Scene::new().with(SceneMesh::new(&kit.types[t].solid).colour(colours[t]));
    render::render(&scene, &Camera::three_quarter(), width, height)
}

// ---------------------------------------------------------------- kit.scad

/// A number as OpenSCAD reads it: Rust's shortest decimal that reads back to the
/// same f64 (never an exponent, which OpenSCAD would read too, but this is plainer).
fn num(x: f64) -> String {
    // + 0.0 turns -0 (which OpenSCAD reads, but which reads oddly) into 0.
    format!("{}", x + 0.0)
}

fn vec3(v: DVec3) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

/// OpenSCAD's `multmatrix` argument for p ↦ R·p + t: four rows.
fn matrix(rotation: DMat3, translation: DVec3) -> String {
    let row = |i: usize| {
        format!(
            "[{}, {}, {}, {}]",
            num(rotation.x_axis[i]),
            num(rotation.y_axis[i]),
            num(rotation.z_axis[i]),
            num(translation[i])
        )
    };
    format!("[{}, {}, {}, [0, 0, 0, 1]]", row(0), row(1), row(2))
}

/// Writes a [`Shape`] as OpenSCAD statements. Balls are emitted as the polyhedron
/// Manifold builds (one module per radius) because OpenSCAD's `sphere` is a
/// different tessellation (rings of latitude, not a subdivided octahedron): the
/// same primitives, tessellated identically, so that both engines evaluate the same
/// solid. Cylinders need nothing of the kind: both put a regular `$fn`-gon's first
/// vertex on the frame's x axis.
struct ScadWriter {
    out: String,
    resolution: Resolution,
    /// Centre and diagonal of the model's box: where half-spaces must cover.
    world: (DVec3, f64),
    /// Radii (as bits) of the ball modules emitted so far, in order.
    balls: Vec<u64>,
    /// Shared sub-expressions: `part_<k>` is `parts[k]`.
    parts: Vec<String>,
    part_ids: std::collections::HashMap<String, usize>,
}

impl ScadWriter {
    fn ball_module(&mut self, radius: f64) -> usize {
        if let Some(k) = self.balls.iter().position(|&b| b == radius.to_bits()) {
            return k;
        }
        self.balls.push(radius.to_bits());
        self.balls.len() - 1
    }

    fn ball_modules(&self) -> String {
        let mut s = String::new();
        for (k, &bits) in self.balls.iter().enumerate() {
            let radius = f64::from_bits(bits);
            let mesh = Solid::sphere(radius, self.resolution.segments).to_mesh();
            let points: Vec<String> = mesh.positions.iter().map(|&p| vec3(p)).collect();
            // OpenSCAD wants faces clockwise seen from outside; Manifold's are
            // counter-clockwise.
            let faces: Vec<String> = mesh
                .triangles
                .iter()
                .map(|[a, b, c]| format!("[{a}, {c}, {b}]"))
                .collect();
            let _ = writeln!(
                s,
                "// Ball of radius {radius} mm as Manifold tessellates it for $fn = kit_segments.\n\
                 module ball_{k}() {{\n  if ($fn == kit_segments)\n    polyhedron(points = [{}],\n      faces = [{}]);\n  else\n    sphere(r = {});\n}}\n",
                points.join(", "),
                faces.join(", "),
                num(radius)
            );
        }
        s
    }

    /// `op() { children }`, the children indented; a block longer than a line or
    /// two becomes a module of its own, shared by every place the same expression
    /// occurs (a region is cut exactly in its piece and grown in each neighbour), so
    /// that the script stays a fraction of the size of the expressions written out.
    fn block(&mut self, op: &str, children: &[&Shape]) -> String {
        let mut body = format!("{op}() {{\n");
        for c in children {
            let child = self.statement(c);
            for line in child.lines() {
                body.push_str("  ");
                body.push_str(line);
                body.push('\n');
            }
        }
        body.push('}');
        self.shared(body)
    }

    fn shared(&mut self, body: String) -> String {
        if body.len() < SHARE_ABOVE {
            return body;
        }
        let next = self.parts.len();
        let k = *self.part_ids.entry(body.clone()).or_insert(next);
        if k == next {
            self.parts.push(body);
        }
        format!("part_{k}();")
    }

    /// A cube of the model's size and more on the side normal · x ≥ offset: every
    /// point of the model within the half-space is inside it.
    fn half_space(&self, normal: DVec3, offset: f64) -> String {
        let (centre, diagonal) = self.world;
        let n2 = normal.length_squared();
        // The plane point nearest the model's centre.
        let along = (offset - normal.dot(centre)) / n2;
        let on_plane = centre + normal * along;
        let side = 2.0 * (diagonal + along.abs() * n2.sqrt()) + 2.0;
        let frame = rotation_onto(normal / n2.sqrt());
        format!("half_space({}, {});", matrix(frame, on_plane), num(side))
    }

    /// One OpenSCAD statement (possibly several lines, not indented) for `shape`.
    fn statement(&mut self, shape: &Shape) -> String {
        match shape {
            Shape::Model => "model();".to_owned(),
            Shape::Ball {
                center,
                radius,
                frame,
                sweep,
            } => {
                if *radius <= 0.0 {
                    return "union() {} // empty ball".to_owned();
                }
                let k = self.ball_module(*radius);
                let rotation = frame.unwrap_or(DMat3::IDENTITY);
                let at = |c: DVec3| format!("multmatrix({}) ball_{k}();", matrix(rotation, c));
                if *sweep == DVec3::ZERO {
                    at(*center)
                } else {
                    format!(
                        "hull() {{\n  {}\n  {}\n}}",
                        at(*center),
                        at(*center + *sweep)
                    )
                }
            }
            Shape::Cylinder {
                from,
                to,
                radius,
                frame,
                sweep,
            } => {
                let length = from.distance(*to);
                if length <= 0.0 || *radius <= 0.0 {
                    return "union() {} // empty cylinder".to_owned();
                }
                let rotation = cylinder_frame(*from, *to, *frame);
                let at = |start: DVec3| {
                    format!(
                        "multmatrix({}) cylinder(h = {}, r = {});",
                        matrix(rotation, start),
                        num(length),
                        num(*radius)
                    )
                };
                if *sweep == DVec3::ZERO {
                    at(*from)
                } else {
                    format!("hull() {{\n  {}\n  {}\n}}", at(*from), at(*from + *sweep))
                }
            }
            Shape::Prism {
                triangles,
                normal,
                depth,
            } => {
                let (triangles, depth) = super::shape::lifted(triangles, *normal, *depth);
                let down = vec3(-normal.normalize() * depth);
                let prisms: Vec<String> = triangles
                    .iter()
                    .map(|t| {
                        format!(
                            "prism([{}, {}, {}], {down});",
                            vec3(t[0]),
                            vec3(t[1]),
                            vec3(t[2])
                        )
                    })
                    .collect();
                if prisms.len() == 1 {
                    return prisms.into_iter().next().expect("one");
                }
                let mut body = "union() {\n".to_owned();
                for p in prisms {
                    body.push_str("  ");
                    body.push_str(&p);
                    body.push('\n');
                }
                body.push('}');
                self.shared(body)
            }
            Shape::HalfSpace { normal, offset } => self.half_space(*normal, *offset),
            Shape::Union { of } => {
                let of: Vec<&Shape> = of.iter().collect();
                self.block("union", &of)
            }
            Shape::Hull { of } => {
                let of: Vec<&Shape> = of.iter().collect();
                self.block("hull", &of)
            }
            Shape::Intersection { of } => {
                if of.is_empty() {
                    // Manifold's empty intersection is the world box.
                    let (centre, diagonal) = self.world;
                    let corner = centre - DVec3::splat(diagonal);
                    return format!("translate({}) cube({});", vec3(corner), num(2.0 * diagonal));
                }
                let of: Vec<&Shape> = of.iter().collect();
                self.block("intersection", &of)
            }
            Shape::Difference { base, minus } => {
                let mut all: Vec<&Shape> = vec![base];
                all.extend(minus.iter());
                self.block("difference", &all)
            }
        }
    }

    /// `module name() { shape }`.
    fn module(&mut self, name: &str, shape: &Shape) -> String {
        let body = self.statement(shape);
        let mut out = format!("module {name}() {{\n");
        for line in body.lines() {
            out.push_str("  ");
            out.push_str(line);
            out.push('\n');
        }
        out.push_str("}\n");
        out
    }
}

/// Blocks of at least this many characters become shared modules.
const SHARE_ABOVE: usize = 160;

/// `kit.scad`: the kit as an OpenSCAD script that cuts `model.stl` (same folder).
///
/// Parameters at the top: `$fn` (the kit's segments), `piece` (`"all"` or a type
/// name), `exact` (drop the clearance: the representative's exact cut). Every
/// instance's expression is a module in world coordinates; a type's module brings
/// each into the type's frame (`multmatrix` of the inverse pose) and intersects
/// them, as the blocks stage does; the chosen piece is drawn in its frame (the frame
/// of `pieces/<type>.stl`), or all pieces on the bed as in `kit.3mf`.
pub fn kit_scad(kit: &Kit, model: &Mesh) -> String {
    let world = model
        .bounding_box()
        .map(|b| (b.center(), b.diagonal()))
        .unwrap_or((DVec3::ZERO, 1.0));
    let mut w = ScadWriter {
        out: String::new(),
        resolution: kit.config.resolution,
        world,
        balls: Vec::new(),
        parts: Vec::new(),
        part_ids: Default::default(),
    };
    let segments = kit.config.resolution.segments;
    let names: Vec<&str> = kit.types.iter().map(|t| t.name.as_str()).collect();
    let mut head = String::new();
    let _ = write!(
        head,
        "// kit.scad: written by tilekit. Rebuilds the kit's pieces from model.stl with the\n\
         // same CSG expressions tilekit cut them with (Manifold), for inspection and edits.\n\
         // Render one piece:  openscad -o R1.stl -D 'piece=\"R1\"' kit.scad\n\
         // Types: {}\n\
         \n\
         // Segments around balls and cylinders (the kit was cut with {segments}).\n\
         $fn = {segments};\n\
         // \"all\" (every type on the bed, as in kit.3mf) or a type name.\n\
         piece = \"all\";\n\
         // true: without clearance (the representative instance's exact cut).\n\
         exact = false;\n\
         \n\
         kit_segments = {segments};\n\
         \n\
         module model() import(\"model.stl\", convexity = 10);\n\
         // The half-space normal . x >= offset, as a cube of side s on its plane: m maps z\n\
         // to the normal and the origin to a point of the plane.\n\
         module half_space(m, s) multmatrix(m) translate([-s / 2, -s / 2, 0]) cube([s, s, s]);\n\
         // A triangle t (counter-clockwise seen from outside) extruded by the vector d.\n\
         module prism(t, d)\n\
         \x20 polyhedron(points = [t[0], t[1], t[2], t[0] + d, t[1] + d, t[2] + d],\n\
         \x20   faces = [[0, 2, 1], [3, 4, 5], [0, 4, 3], [0, 1, 4], [1, 5, 4], [1, 2, 5], [2, 3, 5], [2, 0, 3]]);\n\
         \n",
        names.join(" ")
    );

    // Which instances' exact shapes are needed: the representatives'.
    for (t, ty) in kit.types.iter().enumerate() {
        let _ = writeln!(
            w.out,
            "// {}: {:?}, {} instances.",
            ty.name,
            ty.kind,
            ty.instances.len()
        );
        // The printed solid is the representative's cut (src/blocks: "Which solid is
        // printed"), moved into the type's frame.
        let _ = writeln!(w.out, "module piece_{}() {{", ty.name);
        if let Some(&rep) = ty.instances.first() {
            let inverse = kit.instances[rep].pose.inverse();
            let m = matrix(inverse.rotation, inverse.translation);
            let _ = writeln!(w.out, "  if (exact) multmatrix({m}) exact_{rep}();");
            let _ = writeln!(w.out, "  else multmatrix({m}) instance_{rep}();");
        }
        w.out.push_str("}\n");
        let _ = t;
    }
    w.out.push('\n');
    for (i, inst) in kit.instances.iter().enumerate() {
        if kit.types[inst.block_type].instances.first() != Some(&i) {
            continue;
        }
        let _ = writeln!(
            w.out,
            "// Instance {i} of {}, world coordinates, with clearance.",
            kit.types[inst.block_type].name
        );
        let text = w.module(&format!("instance_{i}"), &inst.shape);
        w.out.push_str(&text);
        if kit.types[inst.block_type].instances.first() == Some(&i) {
            let text = w.module(&format!("exact_{i}"), &inst.exact_shape);
            w.out.push_str(&text);
        }
    }
    w.out.push('\n');
    let layout = bed_layout(kit);
    w.out.push_str("if (piece == \"all\") {\n");
    for (ty, at) in kit.types.iter().zip(&layout) {
        let _ = writeln!(w.out, "  translate({}) piece_{}();", vec3(*at), ty.name);
    }
    w.out.push_str("}\n");
    for ty in &kit.types {
        let _ = writeln!(w.out, "if (piece == \"{0}\") piece_{0}();", ty.name);
    }
    let known: Vec<String> = std::iter::once("\"all\"".to_owned())
        .chain(names.iter().map(|n| format!("\"{n}\"")))
        .collect();
    let _ = writeln!(
        w.out,
        "if (len([for (name = [{}]) if (name == piece) name]) == 0)\n  echo(str(\"kit.scad: there is no piece \", piece));",
        known.join(", ")
    );
    let mut parts = String::from("\n// Sub-expressions shared between pieces.\n");
    for (k, body) in w.parts.iter().enumerate() {
        let _ = writeln!(parts, "module part_{k}() {body}");
    }
    let balls = w.ball_modules();
    head + &balls + "\n" + &w.out + &parts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrices_are_rows_of_the_motion() {
        let r = DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z);
        let m = matrix(r, DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(
            m,
            "[[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]]"
        );
    }
}
