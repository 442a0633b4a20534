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
        candidates.push(((azimuth, elevation), visible));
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
        for (k, (_, visible)) in candidates.iter().enumerate() {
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
    let panel_height = if chosen.len() == 1 {
        height
    } else {
        height / 2
    };
    let mut panels = Vec::with_capacity(chosen.len());
    for &c in &chosen {
        let (azimuth, elevation) = candidates[c].0;
        let view = Camera::orthographic(azimuth, elevation).resolve(&scene, width, panel_height);
        let visible_pixels = visible_pixels(&scene, &view, placed.len(), new.len())?;
        let image = render::render_view(&scene, &view)?;
        panels.push(Panel {
            image,
            view,
            camera: (azimuth, elevation),
            visible_pixels,
            needed: needed(width, panel_height),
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
