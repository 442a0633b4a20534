//! Cameras: a view direction, a projection and how to frame the scene; resolved for
//! one image size into a [`View`] that maps world points to pixels.
//!
//! World coordinates are z up (build plates lie in the xy plane). "Front" looks along
//! +y, so the viewer stands at -y with +x to the right.

use glam::{DVec2, DVec3};

use super::scene::Scene;
use crate::mesh::BoundingBox;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    Orthographic,
    /// Vertical field of view in degrees (clamped to 1..=150).
    Perspective {
        fov_y_deg: f64,
    },
}

/// What the camera fits into the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Framing {
    /// Every vertex of the scene, with `margin` (a fraction of the image's smaller
    /// side) left free on each border.
    Auto { margin: f64 },
    /// The corners of a fixed box: use the whole model's box for every step of an
    /// assembly, or a plate's box for plate views, so pictures line up.
    Bounds { bounds: BoundingBox, margin: f64 },
}

pub const DEFAULT_MARGIN: f64 = 0.06;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Unit vector from the scene towards the eye.
    pub direction: DVec3,
    /// Roughly up in the image; replaced when parallel to `direction`.
    pub up: DVec3,
    pub projection: Projection,
    pub framing: Framing,
}

impl Default for Camera {
    fn default() -> Camera {
        Camera::three_quarter()
    }
}

impl Camera {
    /// Orthographic camera looking from azimuth/elevation (degrees). Azimuth 0 is the
    /// front (eye at -y), positive azimuth turns the eye counter-clockwise seen from
    /// above (towards +x, the viewer's right); elevation 90 looks straight down.
    pub fn orthographic(azimuth_deg: f64, elevation_deg: f64) -> Camera {
        Camera::looking_from(
            direction_from_angles(azimuth_deg, elevation_deg),
            DVec3::Z,
            Projection::Orthographic,
        )
    }

    /// Perspective camera; see [`Camera::orthographic`] for the angles.
    pub fn perspective(azimuth_deg: f64, elevation_deg: f64, fov_y_deg: f64) -> Camera {
        Camera::looking_from(
            direction_from_angles(azimuth_deg, elevation_deg),
            DVec3::Z,
            Projection::Perspective { fov_y_deg },
        )
    }

    /// Eye in direction `direction` from the scene (need not be unit length).
    pub fn looking_from(direction: DVec3, up: DVec3, projection: Projection) -> Camera {
        Camera {
            direction: direction.normalize_or(DVec3::NEG_Y),
            up,
            projection,
            framing: Framing::Auto {
                margin: DEFAULT_MARGIN,
            },
        }
    }

    /// The usual picture of a model: from front-left, above, orthographic.
    pub fn three_quarter() -> Camera {
        Camera::orthographic(-35.0, 30.0)
    }

    pub fn front() -> Camera {
        Camera::orthographic(0.0, 0.0)
    }

    /// Straight down with +x right and +y up in the image, for build plates.
    pub fn top() -> Camera {
        Camera::looking_from(DVec3::Z, DVec3::Y, Projection::Orthographic)
    }

    pub fn with_up(mut self, up: DVec3) -> Camera {
        self.up = up;
        self
    }

    pub fn with_margin(mut self, margin: f64) -> Camera {
        match &mut self.framing {
            Framing::Auto { margin: m } | Framing::Bounds { margin: m, .. } => *m = margin,
        }
        self
    }

    pub fn with_bounds(mut self, bounds: BoundingBox) -> Camera {
        let margin = match self.framing {
            Framing::Auto { margin } | Framing::Bounds { margin, .. } => margin,
        };
        self.framing = Framing::Bounds { bounds, margin };
        self
    }

    /// Right, up and back (towards the eye) unit vectors of the image plane.
    fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let back = self.direction.normalize_or(DVec3::NEG_Y);
        let forward = -back;
        // Fall back to other up vectors when the requested one is (nearly) parallel
        // to the view direction, e.g. a top view with up = z.
        let right = [self.up, DVec3::Y, DVec3::X]
            .into_iter()
            .map(|up| forward.cross(up))
            .find(|r| r.length_squared() > 1e-12)
            .unwrap_or(DVec3::X)
            .normalize();
        let up = right.cross(forward);
        (right, up, back)
    }

    /// Fix the camera for a `width`×`height` image of `scene`.
    pub fn resolve(&self, scene: &Scene, width: u32, height: u32) -> View {
        let points: Vec<DVec3> = match self.framing {
            Framing::Auto { .. } => scene
                .meshes
                .iter()
                .flat_map(|m| m.used_world_points())
                .collect(),
            Framing::Bounds { bounds, .. } => (0..8)
                .map(|k| {
                    DVec3::new(
                        if k & 1 == 0 {
                            bounds.min.x
                        } else {
                            bounds.max.x
                        },
                        if k & 2 == 0 {
                            bounds.min.y
                        } else {
                            bounds.max.y
                        },
                        if k & 4 == 0 {
                            bounds.min.z
                        } else {
                            bounds.max.z
                        },
                    )
                })
                .collect(),
        };
        self.resolve_points(&points, width, height)
    }

    /// Fix the camera so that `points` fit a `width`×`height` image.
    pub fn resolve_points(&self, points: &[DVec3], width: u32, height: u32) -> View {
        let margin = match self.framing {
            Framing::Auto { margin } | Framing::Bounds { margin, .. } => margin,
        };
        let (right, up, back) = self.basis();
        let finite: Vec<DVec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
        let bounds = BoundingBox::around(finite.iter().copied());
        let centre = bounds.map(|b| b.center()).unwrap_or(DVec3::ZERO);
        // A zero-size scene (empty, or one point) still gets a sensible scale.
        let radius = bounds
            .map(|b| 0.5 * b.diagonal())
            .filter(|&r| r > 1e-9)
            .unwrap_or(1.0);
        let focal = match self.projection {
            Projection::Orthographic => None,
            Projection::Perspective { fov_y_deg } => {
                Some(1.0 / (0.5 * fov_y_deg.clamp(1.0, 150.0).to_radians()).tan())
            }
        };
        // Perspective: far enough that the bounding sphere fills the field of view,
        // so every point is in front of the eye. Orthographic: the distance only
        // keeps depths positive.
        let distance = match focal {
            Some(f) => radius * (1.0 + f * f).sqrt(),
            None => 2.0 * radius + 1.0,
        };
        let mut view = View {
            eye: centre + back * distance,
            right,
            up,
            back,
            focal,
            screen_centre: DVec2::ZERO,
            scale: 1.0,
            width,
            height,
            near: 1e-4 * radius,
        };
        // Fit the projected points, not the sphere: the picture is as large as the
        // margin allows in whichever direction is tighter.
        let projected = finite.iter().filter_map(|&p| view.screen_plane(p));
        let (lo, hi) = projected.fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), s| (lo.min(s), hi.max(s)),
        );
        let (lo, hi) = if lo.x <= hi.x {
            (lo, hi)
        } else {
            let s = view.screen_plane(centre).unwrap_or(DVec2::ZERO);
            (s, s)
        };
        let margin_px = margin.clamp(0.0, 0.45) * width.min(height) as f64;
        let free = DVec2::new(
            width as f64 - 2.0 * margin_px,
            height as f64 - 2.0 * margin_px,
        )
        .max(DVec2::ONE);
        let extent = hi - lo;
        let default_extent = match focal {
            Some(f) => 2.0 * radius / distance * f,
            None => 2.0 * radius,
        };
        let sx = if extent.x > 1e-12 {
            free.x / extent.x
        } else {
            f64::INFINITY
        };
        let sy = if extent.y > 1e-12 {
            free.y / extent.y
        } else {
            f64::INFINITY
        };
        let mut scale = sx.min(sy);
        if !scale.is_finite() {
            scale = free.x.min(free.y) / default_extent;
        }
        view.screen_centre = 0.5 * (lo + hi);
        view.scale = scale;
        view
    }
}

fn direction_from_angles(azimuth_deg: f64, elevation_deg: f64) -> DVec3 {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    DVec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin())
}

/// A camera fixed for one image size: maps world points to pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub eye: DVec3,
    pub right: DVec3,
    pub up: DVec3,
    /// Towards the eye.
    pub back: DVec3,
    /// Perspective focal length (1 / tan(fov/2)); `None` for orthographic.
    pub focal: Option<f64>,
    /// Image-plane point shown at the image centre.
    pub screen_centre: DVec2,
    /// Pixels per image-plane unit.
    pub scale: f64,
    pub width: u32,
    pub height: u32,
    /// Perspective near clipping depth, a small fraction of the scene's size.
    pub near: f64,
}

impl View {
    /// Camera coordinates: x right, y up, z = depth in front of the eye.
    pub fn to_camera(&self, p: DVec3) -> DVec3 {
        let d = p - self.eye;
        DVec3::new(d.dot(self.right), d.dot(self.up), -d.dot(self.back))
    }

    /// Direction in camera coordinates (x right, y up, z towards the viewer).
    pub fn direction_to_camera(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.right), v.dot(self.up), v.dot(self.back))
    }

    /// Nearest depth drawn in perspective: triangles are clipped there.
    pub(crate) fn near(&self) -> f64 {
        self.near
    }

    fn screen_plane(&self, p: DVec3) -> Option<DVec2> {
        self.camera_to_plane(self.to_camera(p))
    }

    fn camera_to_plane(&self, c: DVec3) -> Option<DVec2> {
        match self.focal {
            None => Some(DVec2::new(c.x, c.y)),
            // Half the clip depth, so points on the clip plane project.
            Some(f) => (c.z > 0.5 * self.near).then(|| DVec2::new(c.x, c.y) * (f / c.z)),
        }
    }

    /// Camera coordinates to (pixel x, pixel y with y down, depth); `None` behind
    /// the eye.
    pub(crate) fn camera_to_pixel(&self, c: DVec3) -> Option<DVec3> {
        let s = self.camera_to_plane(c)?;
        let d = (s - self.screen_centre) * self.scale;
        Some(DVec3::new(
            0.5 * self.width as f64 + d.x,
            0.5 * self.height as f64 - d.y,
            c.z,
        ))
    }

    /// Pixel coordinates (x right, y down, pixel centres at +0.5) and depth of a
    /// world point; `None` when it is behind a perspective eye.
    pub fn project(&self, p: DVec3) -> Option<DVec3> {
        self.camera_to_pixel(self.to_camera(p))
    }

    /// World size of one pixel at depth `depth`.
    pub fn pixel_size(&self, depth: f64) -> f64 {
        match self.focal {
            None => 1.0 / self.scale,
            Some(f) => depth.max(0.0) / (f * self.scale),
        }
    }

    /// Whether the eye looks along parallel rays.
    pub fn is_orthographic(&self) -> bool {
        self.focal.is_none()
    }
}
