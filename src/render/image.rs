//! An RGB8 image with PNG output, plus the few drawing helpers instruction sheets
//! need (rectangles, pasting one picture into another).

use std::path::{Path, PathBuf};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum RenderError {
    #[error("image size {width}x{height} is empty")]
    EmptyImage { width: u32, height: u32 },
    #[error(
        "image size {width}x{height} with {supersample}x{supersample} supersampling is too large"
    )]
    TooLarge {
        width: u32,
        height: u32,
        supersample: u32,
    },
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot encode PNG {}: {source}", path.display())]
    Encode {
        path: PathBuf,
        #[source]
        source: png::EncodingError,
    },
}

/// Row-major RGB8 pixels, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    pixels: Vec<[u8; 3]>,
}

impl Image {
    /// A `width`×`height` image filled with `fill` (either side may be zero).
    pub fn new(width: u32, height: u32, fill: [u8; 3]) -> Image {
        Image {
            width,
            height,
            pixels: vec![fill; width as usize * height as usize],
        }
    }

    pub(crate) fn from_pixels(width: u32, height: u32, pixels: Vec<[u8; 3]>) -> Image {
        debug_assert_eq!(pixels.len(), width as usize * height as usize);
        Image {
            width,
            height,
            pixels,
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn pixels(&self) -> &[[u8; 3]] {
        &self.pixels
    }

    /// The pixel at column `x`, row `y`; `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height)
            .then(|| self.pixels[y as usize * self.width as usize + x as usize])
    }

    /// Set one pixel; coordinates outside the image are ignored so callers can draw
    /// shapes that cross the border without clipping them first.
    pub fn set(&mut self, x: i64, y: i64, colour: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u64) < self.width as u64 && (y as u64) < self.height as u64 {
            self.pixels[y as usize * self.width as usize + x as usize] = colour;
        }
    }

    /// Fill the rectangle with top-left corner (x, y), clipped to the image.
    pub fn fill_rect(&mut self, x: i64, y: i64, width: u32, height: u32, colour: [u8; 3]) {
        let x0 = x.clamp(0, self.width as i64) as usize;
        let y0 = y.clamp(0, self.height as i64) as usize;
        let x1 = (x + width as i64).clamp(0, self.width as i64) as usize;
        let y1 = (y + height as i64).clamp(0, self.height as i64) as usize;
        for row in y0..y1 {
            let start = row * self.width as usize;
            self.pixels[start + x0..start + x1].fill(colour);
        }
    }

    /// Copy `other` with its top-left corner at (x, y), clipped to this image.
    pub fn blit(&mut self, other: &Image, x: i64, y: i64) {
        for oy in 0..other.height {
            for ox in 0..other.width {
                let c = other.pixels[oy as usize * other.width as usize + ox as usize];
                self.set(x + ox as i64, y + oy as i64, c);
            }
        }
    }

    /// Draw `text` in the built-in 5×7 font; see [`super::font::draw_text`].
    pub fn draw_text(&mut self, x: i64, y: i64, text: &str, colour: [u8; 3], scale: u32) -> u32 {
        super::font::draw_text(self, x, y, text, colour, scale)
    }

    /// The image as PNG bytes. `path` only names the file in errors.
    pub fn encode_png(&self, path: &Path) -> Result<Vec<u8>, RenderError> {
        if self.width == 0 || self.height == 0 {
            return Err(RenderError::EmptyImage {
                width: self.width,
                height: self.height,
            });
        }
        let mut bytes = Vec::new();
        let encode_err = |source| RenderError::Encode {
            path: path.to_path_buf(),
            source,
        };
        {
            let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().map_err(encode_err)?;
            writer
                .write_image_data(self.pixels.as_flattened())
                .map_err(encode_err)?;
            writer.finish().map_err(encode_err)?;
        }
        Ok(bytes)
    }

    /// Write the image as PNG. The file is written next to its destination under a
    /// temporary name and then renamed, so readers never see a half-written picture.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        let path = path.as_ref();
        let bytes = self.encode_png(path)?;
        crate::files::write_atomically(path, &bytes).map_err(|source| RenderError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}
