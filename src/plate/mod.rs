//! Print preparation, first part (DESIGN.md "Print side"): a print orientation per
//! piece type ([`orient`]) and the pieces' footprints packed onto as few build
//! plates as possible ([`pack`]), with the lower bound ⌈Σ footprint areas / plate
//! area⌉ beside the count. Writing the plates (3MF, pictures) and slicing come next.

pub mod orient;
pub mod pack;

use glam::{DAffine3, DMat3, DVec2, DVec3};
use serde::Serialize;

use crate::mesh::footprint::{smallest_rectangle, turn_to_fit};
use crate::mesh::{self, Mesh};
pub use orient::{Orientation, orient};
pub use pack::{Item, Packing, Placement, pack};

/// A piece type to print: its solid (any pose) and how many copies.
#[derive(Debug, Clone)]
pub struct PieceType {
    pub name: String,
    pub mesh: Mesh,
    pub count: usize,
}

/// Every type of a kit to print, as many copies as it has instances.
pub fn kit_pieces(kit: &crate::blocks::Kit) -> Vec<PieceType> {
    kit.types
        .iter()
        .map(|t| PieceType {
            name: t.name.clone(),
            mesh: t.solid.clone(),
            count: t.instances.len(),
        })
        .collect()
}

/// One type as it will be printed.
#[derive(Debug, Clone)]
pub struct TypePlan {
    pub name: String,
    pub count: usize,
    pub orientation: Orientation,
    /// The solid turned to its orientation and set on the bed (z ≥ 0).
    pub oriented: Mesh,
}

/// Every copy of every type, oriented and packed.
#[derive(Debug, Clone)]
pub struct PlatePlan {
    pub types: Vec<TypePlan>,
    /// The type of each packed item (items are the copies, type by type).
    pub item_types: Vec<usize>,
    pub packing: Packing,
    pub plate_size: DVec2,
    pub spacing: f64,
}

/// A type's line in a report.
#[derive(Debug, Clone, Serialize)]
pub struct TypeSummary {
    pub name: String,
    pub count: usize,
    pub overhang_area_mm2: f64,
    pub height_mm: f64,
    pub footprint_area_mm2: f64,
    pub volume_mm3: f64,
}

impl PlatePlan {
    /// The items on `plate`, in item order.
    pub fn on_plate(&self, plate: usize) -> Vec<&Placement> {
        self.packing
            .placements
            .iter()
            .filter(|p| p.plate == plate)
            .collect()
    }

    pub fn summaries(&self) -> Vec<TypeSummary> {
        self.types
            .iter()
            .map(|t| TypeSummary {
                name: t.name.clone(),
                count: t.count,
                overhang_area_mm2: t.orientation.overhang_area,
                height_mm: t.orientation.height,
                footprint_area_mm2: t.orientation.footprint_area(),
                volume_mm3: t.oriented.signed_volume(),
            })
            .collect()
    }

    /// Plate `plate` as a 3MF package: one object per type on it (named by the
    /// type, in its print orientation) and one build item per copy, placed, so that
    /// a slicer opens it arranged.
    pub fn plate_3mf(&self, plate: usize) -> Result<Vec<u8>, mesh::WriteError> {
        let placed = self.on_plate(plate);
        let mut used: Vec<usize> = placed.iter().map(|p| self.item_types[p.item]).collect();
        used.sort_unstable();
        used.dedup();
        let objects: Vec<mesh::io::threemf::PackageObject> = used
            .iter()
            .map(|&t| {
                let mut o = mesh::io::threemf::PackageObject::new(
                    &self.types[t].name,
                    &self.types[t].oriented,
                );
                o.colour = Some(crate::render::palette::type_colour(t));
                o
            })
            .collect();
        let items: Vec<mesh::io::threemf::BuildItem> = placed
            .iter()
            .map(|p| mesh::io::threemf::BuildItem {
                object: used
                    .iter()
                    .position(|&t| t == self.item_types[p.item])
                    .expect("its type is among the objects"),
                transform: Some(DAffine3::from_mat3_translation(
                    DMat3::from_rotation_z(p.angle),
                    DVec3::new(p.offset.x, p.offset.y, 0.0),
                )),
            })
            .collect();
        mesh::io::threemf::write_package(&objects, &items)
    }
}

/// Orient every type, make `count` copies of each and pack them onto plates of
/// the build volume's x × y, `spacing` apart.
pub fn plan(
    types: &[PieceType],
    build_volume: [f64; 3],
    spacing: f64,
) -> Result<PlatePlan, PlateError> {
    let mut plans = Vec::with_capacity(types.len());
    let mut items = Vec::new();
    let mut item_types = Vec::new();
    let plate = DVec2::new(build_volume[0], build_volume[1]);
    let fits_plate = |o: &Orientation| turn_to_fit(&o.footprint, plate).is_some();
    for (k, t) in types.iter().enumerate() {
        // The best orientation that fits the printer: a long bar too wide for the
        // plate lying down may print standing up.
        let candidates = orient::orientations(&t.name, &t.mesh)?;
        let Some(orientation) = candidates
            .iter()
            .find(|o| o.height <= build_volume[2] + 1e-9 && fits_plate(o))
            .cloned()
        else {
            let best = candidates.first().ok_or(PlateError::NotASolid {
                name: t.name.clone(),
            })?;
            if fits_plate(best) {
                return Err(PlateError::TooTall {
                    name: t.name.clone(),
                    height: best.height,
                    limit: build_volume[2],
                });
            }
            let (_, lo, hi) = smallest_rectangle(&best.footprint);
            return Err(PlateError::TooLarge {
                name: t.name.clone(),
                footprint: [hi.x - lo.x, hi.y - lo.y],
                plate: [build_volume[0], build_volume[1]],
            });
        };
        let oriented = t
            .mesh
            .transformed(orientation.rotation, DVec3::new(0.0, 0.0, orientation.lift));
        for _ in 0..t.count {
            items.push(Item {
                name: t.name.clone(),
                footprint: orientation.footprint.clone(),
            });
            item_types.push(k);
        }
        plans.push(TypePlan {
            name: t.name.clone(),
            count: t.count,
            orientation,
            oriented,
        });
    }
    let plate_size = DVec2::new(build_volume[0], build_volume[1]);
    // Pack inside a margin along the edges; a piece too wide for that goes
    // without it (the slicer then clips its skirt to the bed).
    let inner = plate_size - DVec2::splat(2.0 * EDGE_MARGIN);
    let mut packing = match pack(&items, inner, spacing) {
        Ok(mut packing) => {
            for p in &mut packing.placements {
                p.offset += DVec2::splat(EDGE_MARGIN);
            }
            packing
        }
        Err(PlateError::TooLarge { .. }) => pack(&items, plate_size, spacing)?,
        Err(e) => return Err(e),
    };
    // The bound and the utilization are against the whole plate.
    (packing.lower_bound, packing.utilization) =
        pack::area_figures(&items, plate_size, packing.plates);
    Ok(PlatePlan {
        types: plans,
        item_types,
        packing,
        plate_size,
        spacing,
    })
}

/// Millimetres kept free along the plate's edges, so that a slicer's skirt (3 mm
/// out, one bead wide) stays on the bed.
pub const EDGE_MARGIN: f64 = 4.0;

#[derive(Debug, thiserror::Error)]
pub enum PlateError {
    #[error("piece {name} is not a closed solid of positive volume")]
    NotASolid { name: String },
    #[error(
        "piece {name} fits no plate in any orientation: lying best its footprint is {:.1} × {:.1} mm, the plate {:.1} × {:.1} mm",
        footprint[0], footprint[1], plate[0], plate[1]
    )]
    TooLarge {
        name: String,
        footprint: [f64; 2],
        plate: [f64; 2],
    },
    #[error(
        "piece {name} fits the printer in no orientation: {height:.1} mm tall lying best, the printer takes {limit:.1} mm"
    )]
    TooTall {
        name: String,
        height: f64,
        limit: f64,
    },
}

/// Plate `plate` seen from above: the bed, every piece coloured by its type and
/// labelled with it, `width` pixels wide.
pub fn plate_picture(
    plan: &PlatePlan,
    plate: usize,
    width: u32,
) -> Result<crate::render::Image, crate::render::RenderError> {
    let (mut image, labels) = plate_picture_unlabelled(plan, plate, width)?;
    for (at, t) in labels {
        let name = &plan.types[t].name;
        let (w, h) = crate::render::font::text_size(name, 1);
        image.draw_text(
            at.x as i64 - w as i64 / 2,
            at.y as i64 - h as i64 / 2,
            name,
            [20, 20, 20],
            1,
        );
    }
    Ok(image)
}

/// [`plate_picture`] without the labels drawn, and where each piece's label goes:
/// its pixel (the top of its footprint's centre) and its type, for a caller that
/// draws them itself (the booklet's print sheets, as text).
pub fn plate_picture_unlabelled(
    plan: &PlatePlan,
    plate: usize,
    width: u32,
) -> Result<(crate::render::Image, Vec<(DVec2, usize)>), crate::render::RenderError> {
    use crate::render::{Camera, Scene, SceneMesh, palette, render_view};
    let size = plan.plate_size;
    let bed =
        crate::csg::Solid::box_between(DVec3::new(0.0, 0.0, -1.0), DVec3::new(size.x, size.y, 0.0))
            .to_mesh();
    let mut scene = Scene::new();
    scene.add(SceneMesh::owned(bed).colour([228, 228, 228]));
    let placed = plan.on_plate(plate);
    let place = |p: &Placement| {
        DAffine3::from_mat3_translation(
            DMat3::from_rotation_z(p.angle),
            DVec3::new(p.offset.x, p.offset.y, 0.0),
        )
    };
    for p in &placed {
        let t = plan.item_types[p.item];
        scene.add(
            SceneMesh::new(&plan.types[t].oriented)
                .transform(place(p))
                .colour(palette::type_colour(t)),
        );
    }
    let height = ((width as f64) * size.y / size.x.max(1e-9))
        .round()
        .max(1.0) as u32;
    let view = Camera::top().resolve(&scene, width, height);
    let image = render_view(&scene, &view)?;
    let mut labels = Vec::with_capacity(placed.len());
    for p in &placed {
        let t = &plan.types[plan.item_types[p.item]];
        let points: Vec<DVec2> = t
            .orientation
            .footprint
            .iter()
            .map(|&q| p.place(q))
            .collect();
        let centre = points.iter().copied().sum::<DVec2>() / points.len().max(1) as f64;
        let Some(at) = view.project(DVec3::new(centre.x, centre.y, t.orientation.height)) else {
            continue;
        };
        labels.push((DVec2::new(at.x, at.y), plan.item_types[p.item]));
    }
    Ok((image, labels))
}
