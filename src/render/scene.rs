//! What to draw: meshes with colours and styles, background, lights and quality.

use std::borrow::Cow;

use glam::{DAffine3, DVec3};

use super::palette;
use crate::mesh::{BoundingBox, Mesh};

/// Colours of a mesh's triangles.
#[derive(Debug, Clone, PartialEq)]
pub enum Colours {
    Uniform([u8; 3]),
    /// One colour per triangle, in triangle order. Missing entries draw in
    /// [`palette::DEFAULT_MESH`] rather than failing, so a stale colour list still
    /// produces a picture.
    PerTriangle(Vec<[u8; 3]>),
}

impl Colours {
    pub fn of(&self, triangle: usize) -> [u8; 3] {
        match self {
            Colours::Uniform(c) => *c,
            Colours::PerTriangle(list) => {
                list.get(triangle).copied().unwrap_or(palette::DEFAULT_MESH)
            }
        }
    }
}

/// One mesh in a scene, with how to draw it.
#[derive(Debug, Clone)]
pub struct SceneMesh<'a> {
    pub mesh: Cow<'a, Mesh>,
    pub colours: Colours,
    /// Placed in the world by this transform (identity when `None`).
    pub transform: Option<DAffine3>,
    /// Fill the surface. Off for a lines-only overlay: e.g. the outlines of a coarse
    /// mesh drawn over a finely split copy that carries the colours.
    pub surface: bool,
    /// Silhouette, boundary and crease lines.
    pub outline: bool,
    /// Thin lines between triangles of different colour (tile boundaries).
    pub colour_edges: bool,
    /// Draw back faces too (for open surfaces); closed solids cull them.
    pub two_sided: bool,
    /// Blend the shaded colour towards the background by this fraction (0 = opaque
    /// look, 1 = invisible), for pieces that are context rather than the subject,
    /// e.g. earlier steps of an assembly.
    pub fade: f64,
}

impl<'a> SceneMesh<'a> {
    /// A borrowed mesh drawn in the default colour with outlines.
    pub fn new(mesh: &'a Mesh) -> SceneMesh<'a> {
        SceneMesh::from_cow(Cow::Borrowed(mesh))
    }

    /// Like [`SceneMesh::new`] for a mesh made just for the picture.
    pub fn owned(mesh: Mesh) -> SceneMesh<'static> {
        SceneMesh::from_cow(Cow::Owned(mesh))
    }

    fn from_cow<'b>(mesh: Cow<'b, Mesh>) -> SceneMesh<'b> {
        SceneMesh {
            mesh,
            colours: Colours::Uniform(palette::DEFAULT_MESH),
            transform: None,
            surface: true,
            outline: true,
            colour_edges: false,
            two_sided: false,
            fade: 0.0,
        }
    }

    pub fn colour(mut self, colour: [u8; 3]) -> Self {
        self.colours = Colours::Uniform(colour);
        self
    }

    /// One colour per triangle; also turns on lines between colours.
    pub fn triangle_colours(mut self, colours: Vec<[u8; 3]>) -> Self {
        self.colours = Colours::PerTriangle(colours);
        self.colour_edges = true;
        self
    }

    pub fn transform(mut self, transform: DAffine3) -> Self {
        self.transform = Some(transform);
        self
    }

    pub fn surface(mut self, on: bool) -> Self {
        self.surface = on;
        self
    }

    pub fn outline(mut self, on: bool) -> Self {
        self.outline = on;
        self
    }

    pub fn colour_edges(mut self, on: bool) -> Self {
        self.colour_edges = on;
        self
    }

    pub fn two_sided(mut self, on: bool) -> Self {
        self.two_sided = on;
        self
    }

    pub fn fade(mut self, fraction: f64) -> Self {
        self.fade = fraction;
        self
    }

    /// World position of vertex `i`.
    pub(crate) fn world(&self, p: DVec3) -> DVec3 {
        match &self.transform {
            Some(t) => t.transform_point3(p),
            None => p,
        }
    }

    /// World positions of the vertices that triangles use (with repeats).
    pub(crate) fn used_world_points(&self) -> impl Iterator<Item = DVec3> + '_ {
        let n = self.mesh.positions.len();
        self.mesh
            .triangles
            .iter()
            .flatten()
            .filter(move |&&i| (i as usize) < n)
            .map(|&i| self.world(self.mesh.positions[i as usize]))
    }
}

/// A directional light. `direction` points from the surface towards the light, in
/// camera coordinates (x right, y up, z towards the viewer), so every view of a
/// model is lit the same way, as in a photo studio.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    pub direction: DVec3,
    pub intensity: f64,
}

/// Lambert lighting: shade = ambient + Σ intensity · max(0, n·l), at most 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    pub ambient: f64,
    pub lights: Vec<Light>,
}

impl Default for Lighting {
    /// A key light from above and slightly left, and a fill light from the right:
    /// in a three-quarter view top, left and front faces of a box get shades of about
    /// 98%, 58% and 78%, and faces turned to the camera (plate top views) about 96%,
    /// so tile colours stay recognisable.
    fn default() -> Lighting {
        Lighting {
            ambient: 0.5,
            lights: vec![
                Light {
                    direction: DVec3::new(-0.15, 0.6, 0.4),
                    intensity: 0.4,
                },
                Light {
                    direction: DVec3::new(0.6, -0.1, 0.8),
                    intensity: 0.3,
                },
            ],
        }
    }
}

impl Lighting {
    /// Brightness factor of a surface with unit normal `normal` (camera coordinates).
    pub fn shade(&self, normal: DVec3) -> f64 {
        let direct: f64 = self
            .lights
            .iter()
            .map(|l| l.intensity * normal.dot(l.direction.normalize_or_zero()).max(0.0))
            .sum();
        (self.ambient + direct).clamp(0.0, 1.0)
    }
}

/// How a scene is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each axis (1 = none, 2 = 2×2, ...), clamped to 1..=4.
    pub supersample: u32,
    pub lighting: Lighting,
    /// Edges whose faces meet at more than this angle get a crease line.
    pub crease_angle_deg: f64,
    /// Silhouette and crease line width in output pixels.
    pub outline_width: f64,
    pub outline_colour: [u8; 3],
    /// Width of lines between triangles of different colour, in output pixels.
    pub colour_edge_width: f64,
    pub colour_edge_colour: [u8; 3],
    /// Opacity of colour-edge lines: tile boundaries should read as seams, not as
    /// the model's shape.
    pub colour_edge_opacity: f64,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            supersample: 2,
            lighting: Lighting::default(),
            crease_angle_deg: 30.0,
            outline_width: 1.6,
            outline_colour: palette::OUTLINE,
            colour_edge_width: 0.9,
            colour_edge_colour: palette::OUTLINE,
            colour_edge_opacity: 0.55,
        }
    }
}

/// Everything to draw, in world coordinates (millimetres, z up).
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    pub meshes: Vec<SceneMesh<'a>>,
    pub background: [u8; 3],
    pub options: RenderOptions,
}

impl Default for Scene<'_> {
    fn default() -> Self {
        Scene::new()
    }
}

impl<'a> Scene<'a> {
    pub fn new() -> Scene<'a> {
        Scene {
            meshes: Vec::new(),
            background: palette::BACKGROUND,
            options: RenderOptions::default(),
        }
    }

    pub fn add(&mut self, mesh: SceneMesh<'a>) -> &mut Self {
        self.meshes.push(mesh);
        self
    }

    pub fn with(mut self, mesh: SceneMesh<'a>) -> Self {
        self.meshes.push(mesh);
        self
    }

    pub fn background(mut self, colour: [u8; 3]) -> Self {
        self.background = colour;
        self
    }

    /// Bounding box of everything drawn, in world coordinates; `None` when empty.
    pub fn bounding_box(&self) -> Option<BoundingBox> {
        BoundingBox::around(self.meshes.iter().flat_map(|m| m.used_world_points()))
    }
}
