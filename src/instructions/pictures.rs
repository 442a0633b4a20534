//! The booklet's pictures, drawn with the project's renderer (`src/render`): the
//! assembled model by type, each type alone, and each step's model so far with
//! the new parts in their type colour and the placed ones in light grey. A step's
//! camera is turned until every new part shows (counted in an id pass: each part
//! flat in a colour of its own, no lines).

use crate::mesh::Mesh;
use crate::render::{
    self, Camera, Image, Lighting, RenderError, RenderOptions, Scene, SceneMesh, View,
};

/// The pictures' background: the page's white.
const PAPER: [u8; 3] = [255, 255, 255];

/// Light grey for the parts placed in earlier steps.
pub const PLACED_GREY: [u8; 3] = [214, 214, 214];

/// The cameras a step tries, in order: the usual three-quarter view, then turned
/// round the model, then from higher up.
const STEP_VIEWS: [(f64, f64); 8] = [
    (-35.0, 30.0),
    (55.0, 30.0),
    (145.0, 30.0),
    (235.0, 30.0),
    (-35.0, 60.0),
    (55.0, 60.0),
    (145.0, 60.0),
    (235.0, 60.0),
];

/// Pixels of its own a new part needs in the id pass to count as shown, per
/// million pixels of the picture.
pub const MIN_VISIBLE_PER_MILLION: f64 = 300.0;

/// One view of a step's model.
pub struct Panel {
    pub image: Image,
    /// The view it was drawn with (to project arrows).
    pub view: View,
    /// Azimuth and elevation of the camera, degrees.
    pub camera: (f64, f64),
    /// Per new part, its visible pixels in this view's id pass.
    pub visible_pixels: Vec<usize>,
    /// What a part needs here to count as shown.
    pub needed: usize,
    /// What the panel is, said under the one above it (none for the first).
    pub caption: Option<&'static str>,
}

impl Panel {
    pub fn shows(&self, part: usize) -> bool {
        self.visible_pixels[part] >= self.needed
    }
}

/// A step's picture: one view, or two when no view shows every new part (the
/// house's windows on its front and its back); the second view is drawn for the
/// parts the first hides, as LEGO books turn the model round.
pub struct StepPicture {
    pub panels: Vec<Panel>,
}

impl StepPicture {
    /// Per new part, whether some panel shows it.
    pub fn shown(&self) -> Vec<bool> {
        let parts = self.panels[0].visible_pixels.len();
        (0..parts)
            .map(|k| self.panels.iter().any(|p| p.shows(k)))
            .collect()
    }
}

/// The assembled model, each part in its type's colour.
pub fn model_picture(
    parts: &[(&Mesh, [u8; 3])],
    width: u32,
    height: u32,
) -> Result<Image, RenderError> {
    let mut scene = Scene::new().background(PAPER);
    for (mesh, colour) in parts {
        scene.add(SceneMesh::new(mesh).colour(*colour));
    }
    render::render(&scene, &Camera::three_quarter(), width, height)
}

/// One type's solid alone, from the side of the three-quarter views that shows
/// most of it (the largest silhouette).
pub fn type_picture(
    solid: &Mesh,
    colour: [u8; 3],
    width: u32,
    height: u32,
) -> Result<Image, RenderError> {
    let scene = Scene::new()
        .background(PAPER)
        .with(SceneMesh::new(solid).colour(colour));
    let mut best: Option<(usize, Camera)> = None;
    for &(azimuth, elevation) in &STEP_VIEWS {
        let camera = Camera::orthographic(azimuth, elevation);
        let covered = silhouette_pixels(&scene, &camera, 160, 120)?;
        if best.as_ref().is_none_or(|(b, _)| covered > *b) {
            best = Some((covered, camera));
        }
    }
    let camera = best.map_or_else(Camera::three_quarter, |(_, c)| c);
    render::render(&scene, &camera, width, height)
}

/// Pixels not of the background in a small flat drawing.
fn silhouette_pixels(
    scene: &Scene,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<usize, RenderError> {
    let flat = id_scene(scene.meshes.iter().map(|m| (m, [0, 0, 0])));
    let image = render::render(&flat, camera, width, height)?;
    Ok(image
        .pixels()
        .iter()
        .filter(|&&p| p != flat.background)
        .count())
}

/// The same meshes, each flat in one colour, unlit, without lines, one sample per
/// pixel: a picture whose colours say which mesh each pixel shows.
fn id_scene<'a, 'b: 'a>(meshes: impl Iterator<Item = (&'a SceneMesh<'b>, [u8; 3])>) -> Scene<'a> {
    let mut scene = Scene::new();
    scene.background = [255, 255, 255];
    scene.options = RenderOptions {
        supersample: 1,
        lighting: Lighting {
            ambient: 1.0,
            lights: Vec::new(),
        },
        outline_width: 0.0,
        colour_edge_width: 0.0,
        ..RenderOptions::default()
    };
    for (m, colour) in meshes {
        let mut flat = SceneMesh::new(&m.mesh).colour(colour).outline(false);
        flat.transform = m.transform;
        scene.add(flat);
    }
    scene
}

/// A colour no other id uses for part `k` (never white, the background).
fn id_colour(k: usize) -> [u8; 3] {
    let k = k + 1;
    [(k & 0xff) as u8, ((k >> 8) & 0xff) as u8, 0x80]
}

/// A step whose new parts together span less than this share of the model's
/// size gets a close-up of them (the castle's 5 mm merlons on a 200 mm castle).
pub const CLOSE_UP_BELOW: f64 = 0.35;

/// Pixels a part needs to count as shown in a picture of this size.
fn needed(width: u32, height: u32) -> usize {
    (MIN_VISIBLE_PER_MILLION * f64::from(width) * f64::from(height) / 1e6).ceil() as usize
}

/// The model so far: `placed` in light grey, `new` in their colours. The first
/// panel is the step view that shows the most new parts (then the most of their
/// pixels); when it hides some, a second panel, of the same width and half the
/// height each, is the view that shows the most of those.
pub fn step_picture(
    placed: &[&Mesh],
    new: &[(&Mesh, [u8; 3])],
    width: u32,
    height: u32,
) -> Result<StepPicture, RenderError> {
    let mut scene = Scene::new().background(PAPER);
    for mesh in placed {
        scene.add(SceneMesh::new(mesh).colour(PLACED_GREY));
    }
    for (mesh, colour) in new {
        scene.add(SceneMesh::new(mesh).colour(*colour));
    }
    let need = needed(width, height);
    let mut candidates = Vec::with_capacity(STEP_VIEWS.len());
    for &(azimuth, elevation) in &STEP_VIEWS {
        let camera = Camera::orthographic(azimuth, elevation);
        let view = camera.resolve(&scene, width, height);
        let visible = visible_pixels(&scene, &view, placed.len(), new.len())?;
        candidates.push(((azimuth, elevation), visible, view));
    }
    // The best view for the parts in `wanted`: most shown, then most pixels; ties
    // to the earlier view.
    let best_for = |wanted: &[bool]| -> usize {
        let score = |visible: &[usize]| {
            let shown = (0..new.len())
                .filter(|&k| wanted[k] && visible[k] >= need)
                .count();
            let pixels: usize = (0..new.len())
                .filter(|&k| wanted[k])
                .map(|k| visible[k])
                .sum();
            (shown, pixels)
        };
        let mut best = 0;
        for (k, (_, visible, _)) in candidates.iter().enumerate() {
            if score(visible) > score(&candidates[best].1) {
                best = k;
            }
        }
        best
    };
    let first = best_for(&vec![true; new.len()]);
    let hidden: Vec<bool> = candidates[first].1.iter().map(|&v| v < need).collect();
    let mut chosen = vec![first];
    if hidden.iter().any(|&h| h) {
        let second = best_for(&hidden);
        let helps = (0..new.len()).any(|k| hidden[k] && candidates[second].1[k] >= need);
        if second != first && helps {
            chosen.push(second);
        }
    }
    // A close-up when the new parts are small against the model, framed on them
    // (grown by half their size) from the first view's side.
    let boxes = |meshes: &mut dyn Iterator<Item = &Mesh>| {
        crate::mesh::BoundingBox::around(meshes.flat_map(|m| m.positions.iter().copied()))
    };
    let close_up = match (
        boxes(&mut new.iter().map(|(m, _)| *m)),
        boxes(&mut placed.iter().copied().chain(new.iter().map(|(m, _)| *m))),
    ) {
        (Some(parts), Some(all)) if parts.diagonal() < CLOSE_UP_BELOW * all.diagonal() => {
            let grow = glam::DVec3::splat(0.5 * parts.diagonal().max(1.0));
            Some(crate::mesh::BoundingBox {
                min: parts.min - grow,
                max: parts.max + grow,
            })
        }
        _ => None,
    };
    let mut cameras: Vec<(Camera, (f64, f64), Option<&'static str>)> = chosen
        .iter()
        .enumerate()
        .map(|(n, &c)| {
            let (azimuth, elevation) = candidates[c].0;
            let caption = (n > 0).then_some("The same step, with the model turned round:");
            (
                Camera::orthographic(azimuth, elevation),
                (azimuth, elevation),
                caption,
            )
        })
        .collect();
    if let Some(bounds) = close_up {
        let (azimuth, elevation) = candidates[first].0;
        cameras.push((
            Camera::orthographic(azimuth, elevation).with_bounds(bounds),
            (azimuth, elevation),
            Some("Close-up of the new parts:"),
        ));
    }
    let panel_height = height / cameras.len() as u32;
    let mut panels = Vec::with_capacity(cameras.len());
    for (camera, angles, caption) in cameras {
        // A lone panel is the first candidate as it was judged: its view and id
        // pass are already made.
        let (view, visible_pixels) = if panel_height == height {
            let (_, visible, view) = &candidates[first];
            (*view, visible.clone())
        } else {
            let view = camera.resolve(&scene, width, panel_height);
            let visible = visible_pixels(&scene, &view, placed.len(), new.len())?;
            (view, visible)
        };
        let image = render::render_view(&scene, &view)?;
        panels.push(Panel {
            image,
            view,
            camera: angles,
            visible_pixels,
            needed: needed(width, panel_height),
            caption,
        });
    }
    Ok(StepPicture { panels })
}

/// Per new part (the last `new` meshes of `scene`), its pixels in an id pass.
fn visible_pixels(
    scene: &Scene,
    view: &View,
    placed: usize,
    new: usize,
) -> Result<Vec<usize>, RenderError> {
    let ids = id_scene(scene.meshes.iter().enumerate().map(|(k, m)| {
        let colour = if k < placed {
            [0, 0, 0]
        } else {
            id_colour(k - placed)
        };
        (m, colour)
    }));
    let image = render::render_view(&ids, view)?;
    let mut counts = vec![0usize; new];
    for p in image.pixels() {
        if p[2] == 0x80 {
            let k = usize::from(p[0]) | (usize::from(p[1]) << 8);
            if (1..=new).contains(&k) {
                counts[k - 1] += 1;
            }
        }
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;
    use glam::DVec3;

    fn block(min: [f64; 3], max: [f64; 3]) -> Mesh {
        Solid::box_between(DVec3::from(min), DVec3::from(max)).to_mesh()
    }

    /// A 5 mm cube on a 200 mm slab: the step gets a close-up, in which the cube
    /// has many times the pixels it has in the whole view.
    #[test]
    fn a_small_new_part_gets_a_close_up() {
        let slab = block([0.0, 0.0, 0.0], [200.0, 100.0, 20.0]);
        let cube = block([100.0, 50.0, 20.0], [105.0, 55.0, 25.0]);
        let picture = step_picture(&[&slab], &[(&cube, [200, 40, 40])], 400, 400).unwrap();
        assert_eq!(picture.panels.len(), 2);
        let (whole, close) = (&picture.panels[0], &picture.panels[1]);
        assert!(whole.caption.is_none());
        assert_eq!(close.caption, Some("Close-up of the new parts:"));
        assert!(
            close.visible_pixels[0] > 20 * whole.visible_pixels[0].max(1),
            "{} against {}",
            close.visible_pixels[0],
            whole.visible_pixels[0]
        );
        assert!(picture.shown()[0]);
    }

    /// New parts across the whole model: no close-up.
    #[test]
    fn parts_spread_over_the_model_get_no_close_up() {
        let slab = block([0.0, 0.0, 0.0], [200.0, 100.0, 20.0]);
        let a = block([0.0, 0.0, 20.0], [10.0, 10.0, 30.0]);
        let b = block([190.0, 90.0, 20.0], [200.0, 100.0, 30.0]);
        let picture = step_picture(
            &[&slab],
            &[(&a, [200, 40, 40]), (&b, [40, 200, 40])],
            400,
            400,
        )
        .unwrap();
        assert_eq!(picture.panels.len(), 1);
        assert!(picture.shown().iter().all(|&s| s));
    }
}
