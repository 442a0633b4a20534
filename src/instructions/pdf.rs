//! The booklet's PDF writer: pages of a fixed paper size, laid out in millimetres
//! from the top-left corner, with text in one embedded TrueType font (krilla
//! subsets it and writes its Unicode map, so the text can be selected and
//! searched), the renderer's pictures and a few lines and arrows.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::DVec2;
use krilla::Document;
use krilla::color::rgb;
use krilla::geom::{PathBuilder, Point, Rect, Size, Transform};
use krilla::image::{BitsPerComponent, CustomImage, ImageColorspace};
use krilla::page::PageSettings;
use krilla::paint::{Fill, LineCap, Stroke};
use krilla::text::{Font, TextDirection};

use super::InstructionsError;
use crate::render::Image;

const PT_PER_MM: f32 = 72.0 / 25.4;

/// Where the booklet's font is looked for, in order: Debian's `fonts-dejavu-core`
/// (what `.ci/run` installs), then its `fonts-dejavu-extra` layout.
pub const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];
/// The environment variable that names another TrueType font.
pub const FONT_VARIABLE: &str = "TILEKIT_FONT";

/// The booklet's font file: `$TILEKIT_FONT`, else the first of [`FONT_PATHS`].
pub fn find_font() -> Result<PathBuf, InstructionsError> {
    if let Some(path) = std::env::var_os(FONT_VARIABLE) {
        return Ok(PathBuf::from(path));
    }
    FONT_PATHS
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
        .ok_or_else(|| InstructionsError::NoFont {
            tried: FONT_PATHS.join(", "),
        })
}

/// Paper sizes, mm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Paper {
    /// 210 × 297 mm.
    A4,
    /// 8.5 × 11 in.
    Letter,
}

impl Paper {
    pub fn size_mm(self) -> DVec2 {
        match self {
            Paper::A4 => DVec2::new(210.0, 297.0),
            Paper::Letter => DVec2::new(215.9, 279.4),
        }
    }
}

/// An RGB picture as krilla embeds it.
#[derive(Clone, Hash)]
struct Rgb {
    width: u32,
    height: u32,
    pixels: Arc<Vec<u8>>,
}

impl CustomImage for Rgb {
    fn color_channel(&self) -> &[u8] {
        &self.pixels
    }
    fn alpha_channel(&self) -> Option<&[u8]> {
        None
    }
    fn bits_per_component(&self) -> BitsPerComponent {
        BitsPerComponent::Eight
    }
    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
    fn icc_profile(&self) -> Option<&[u8]> {
        None
    }
    fn color_space(&self) -> ImageColorspace {
        ImageColorspace::Rgb
    }
}

/// A document being written.
pub struct Writer {
    document: Document,
    font: Font,
    pub paper: Paper,
    pages: usize,
}

impl Writer {
    pub fn new(paper: Paper, font_path: &Path) -> Result<Writer, InstructionsError> {
        let bytes = std::fs::read(font_path).map_err(|source| InstructionsError::FontFile {
            path: font_path.to_path_buf(),
            problem: source.to_string(),
        })?;
        let font = Font::new(bytes.into(), 0).ok_or_else(|| InstructionsError::FontFile {
            path: font_path.to_path_buf(),
            problem: "not a TrueType or OpenType font".to_owned(),
        })?;
        Ok(Writer {
            document: Document::new(),
            font,
            paper,
            pages: 0,
        })
    }

    /// Draw one page with `draw`, which gets a [`Sheet`] in millimetres.
    pub fn page(&mut self, draw: impl FnOnce(&mut Sheet)) -> Result<(), InstructionsError> {
        let size = self.paper.size_mm();
        let settings = PageSettings::from_wh(size.x as f32 * PT_PER_MM, size.y as f32 * PT_PER_MM)
            .ok_or_else(|| InstructionsError::Pdf("a page of no size".to_owned()))?;
        let mut page = self.document.start_page_with(settings);
        let mut surface = page.surface();
        let mut sheet = Sheet {
            surface: &mut surface,
            font: &self.font,
            size,
            problem: None,
        };
        draw(&mut sheet);
        let problem = sheet.problem.take();
        surface.finish();
        page.finish();
        self.pages += 1;
        match problem {
            Some(p) => Err(InstructionsError::Pdf(p)),
            None => Ok(()),
        }
    }

    pub fn pages(&self) -> usize {
        self.pages
    }

    /// The finished document's bytes.
    pub fn finish(self) -> Result<Vec<u8>, InstructionsError> {
        self.document
            .finish()
            .map_err(|e| InstructionsError::Pdf(format!("{e:?}")))
    }
}

/// One page being drawn, in millimetres from its top-left corner.
pub struct Sheet<'s, 'p> {
    surface: &'s mut krilla::surface::Surface<'p>,
    font: &'s Font,
    pub size: DVec2,
    /// The first thing that could not be drawn.
    problem: Option<String>,
}

fn pt(mm: f64) -> f32 {
    mm as f32 * PT_PER_MM
}

fn paint(colour: [u8; 3]) -> krilla::paint::Paint {
    rgb::Color::new(colour[0], colour[1], colour[2]).into()
}

impl Sheet<'_, '_> {
    /// Text with its baseline's left end at (x, y), `size` in points.
    pub fn text(&mut self, x: f64, y: f64, size: f32, colour: [u8; 3], text: &str) {
        self.surface.set_stroke(None);
        self.surface.set_fill(Some(Fill {
            paint: paint(colour),
            ..Default::default()
        }));
        self.surface.draw_text(
            Point::from_xy(pt(x), pt(y)),
            self.font.clone(),
            size,
            text,
            false,
            TextDirection::Auto,
        );
    }

    /// A picture filling the box (x, y, width, height) at its own aspect ratio,
    /// centred in it. Returns where it went: (x, y, width, height).
    pub fn image(&mut self, image: &Image, x: f64, y: f64, width: f64, height: f64) -> [f64; 4] {
        let (w, h) = (f64::from(image.width()), f64::from(image.height()));
        let scale = (width / w).min(height / h);
        let (dw, dh) = (w * scale, h * scale);
        let (dx, dy) = (x + (width - dw) / 2.0, y + (height - dh) / 2.0);
        let pixels: Vec<u8> = image.pixels().iter().flatten().copied().collect();
        let embedded = krilla::image::Image::from_custom(
            Rgb {
                width: image.width(),
                height: image.height(),
                pixels: Arc::new(pixels),
            },
            true,
        );
        match (embedded, Size::from_wh(pt(dw), pt(dh))) {
            (Ok(embedded), Some(size)) => {
                self.surface
                    .push_transform(&Transform::from_translate(pt(dx), pt(dy)));
                self.surface.draw_image(embedded, size);
                self.surface.pop();
            }
            (Err(e), _) => {
                self.problem.get_or_insert(format!("a picture: {e}"));
            }
            (_, None) => {
                self.problem
                    .get_or_insert("a picture of no size".to_owned());
            }
        }
        [dx, dy, dw, dh]
    }

    /// A filled rectangle.
    pub fn fill_rect(&mut self, x: f64, y: f64, width: f64, height: f64, colour: [u8; 3]) {
        let mut path = PathBuilder::new();
        if let Some(rect) = Rect::from_xywh(pt(x), pt(y), pt(width), pt(height)) {
            path.push_rect(rect);
        }
        self.fill(path, colour);
    }

    /// A rectangle's outline, `width_mm` wide.
    pub fn stroke_rect(
        &mut self,
        x: f64,
        y: f64,
        width: f64,
        height: f64,
        colour: [u8; 3],
        line: f64,
    ) {
        let mut path = PathBuilder::new();
        if let Some(rect) = Rect::from_xywh(pt(x), pt(y), pt(width), pt(height)) {
            path.push_rect(rect);
        }
        self.stroke(path, colour, line);
    }

    /// A straight line.
    pub fn line(&mut self, from: DVec2, to: DVec2, colour: [u8; 3], line: f64) {
        let mut path = PathBuilder::new();
        path.move_to(pt(from.x), pt(from.y));
        path.line_to(pt(to.x), pt(to.y));
        self.stroke(path, colour, line);
    }

    /// An arrow from `from` to `to` with a filled head at `to`.
    pub fn arrow(&mut self, from: DVec2, to: DVec2, colour: [u8; 3], line: f64) {
        let along = (to - from).normalize_or_zero();
        if along == DVec2::ZERO {
            return;
        }
        let head = (4.0 * line).max(2.5);
        let base = to - along * head;
        self.line(from, base, colour, line);
        let side = DVec2::new(-along.y, along.x) * head * 0.45;
        let mut path = PathBuilder::new();
        path.move_to(pt(to.x), pt(to.y));
        path.line_to(pt(base.x + side.x), pt(base.y + side.y));
        path.line_to(pt(base.x - side.x), pt(base.y - side.y));
        path.close();
        self.fill(path, colour);
    }

    fn fill(&mut self, path: PathBuilder, colour: [u8; 3]) {
        if let Some(path) = path.finish() {
            self.surface.set_stroke(None);
            self.surface.set_fill(Some(Fill {
                paint: paint(colour),
                ..Default::default()
            }));
            self.surface.draw_path(&path);
        }
    }

    fn stroke(&mut self, path: PathBuilder, colour: [u8; 3], line: f64) {
        if let Some(path) = path.finish() {
            self.surface.set_fill(None);
            self.surface.set_stroke(Some(Stroke {
                paint: paint(colour),
                width: pt(line),
                line_cap: LineCap::Round,
                ..Default::default()
            }));
            self.surface.draw_path(&path);
        }
    }
}
