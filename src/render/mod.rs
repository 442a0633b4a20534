//! Software renderer writing PNG: models with every tile coloured by type, kit
//! pieces, assembly steps and plate top views for the instruction sheets
//! (DESIGN.md, "Instructions").
//!
//! Colouring follows the paper's Fig. 3: each rigid tile type gets its own colour
//! ([`palette::type_colour`], stable across pictures) and slippable areas are drawn
//! in neutral greys ([`palette::neutral_grey`]). Plain data in, image out: a
//! [`Scene`] of meshes and a [`Camera`] go to [`render`], which z-buffers flat-shaded
//! triangles at a supersampled resolution, draws silhouette, crease and tile-boundary
//! lines where the z-buffer shows them, and averages down to an RGB8 [`Image`].

pub mod camera;
pub mod font;
pub mod image;
mod outline;
pub mod palette;
mod raster;
pub mod scene;
pub mod toolpath;

pub use camera::{Camera, Framing, Projection, View};
pub use font::{draw_text, text_size};
pub use image::{Image, RenderError};
pub use scene::{Colours, Light, Lighting, RenderOptions, Scene, SceneMesh};

/// Most samples a frame may hold (about 800 MB of buffers); larger requests first
/// lose supersampling, then fail.
const MAX_SAMPLES: u64 = 1 << 26;

/// Draw `scene` as seen by `camera` into a `width`×`height` image.
pub fn render(
    scene: &Scene,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<Image, RenderError> {
    if width == 0 || height == 0 {
        return Err(RenderError::EmptyImage { width, height });
    }
    render_view(scene, &camera.resolve(scene, width, height))
}

/// Draw `scene` with a camera already fixed for an image size, e.g. to share one
/// framing between several pictures or to place labels with [`View::project`].
pub fn render_view(scene: &Scene, view: &View) -> Result<Image, RenderError> {
    let (width, height) = (view.width, view.height);
    if width == 0 || height == 0 {
        return Err(RenderError::EmptyImage { width, height });
    }
    let requested = scene.options.supersample.clamp(1, 4);
    let pixels = u64::from(width) * u64::from(height);
    let ss = (1..=requested)
        .rev()
        .find(|&s| pixels * u64::from(s * s) <= MAX_SAMPLES)
        .ok_or(RenderError::TooLarge {
            width,
            height,
            supersample: requested,
        })?;
    let mut frame = raster::Frame::new(
        width as usize * ss as usize,
        height as usize * ss as usize,
        ss,
        scene.background,
    );
    // All surfaces first, then all lines, so a line is tested against the final
    // z-buffer and hidden by meshes drawn after its own.
    let prepared: Vec<_> = scene
        .meshes
        .iter()
        .map(|m| raster::prepare(m, view))
        .collect();
    for (mesh, prep) in scene
        .meshes
        .iter()
        .zip(&prepared)
        .filter(|(m, _)| m.surface)
    {
        raster::fill_mesh(
            &mut frame,
            mesh,
            prep,
            view,
            &scene.options.lighting,
            scene.background,
        );
    }
    for (mesh, prep) in scene.meshes.iter().zip(&prepared) {
        outline::outline_mesh(&mut frame, mesh, prep, view, &scene.options);
    }
    Ok(Image::from_pixels(width, height, frame.downsample()))
}

#[cfg(test)]
mod tests;
