//! RGBA8 images: comparison for reference-image tests and PNG I/O (native).

use crate::{Error, Result};

/// An RGBA8 image, rows top to bottom, 4 bytes per pixel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbaImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<u8>,
}

impl RgbaImage {
    pub fn new(width: u32, height: u32, pixels: Vec<u8>) -> Result<Self> {
        if pixels.len() != (width as usize) * (height as usize) * 4 {
            return Err(Error::invalid(format!(
                "{} bytes is not a {width}×{height} RGBA8 image",
                pixels.len()
            )));
        }
        Ok(Self { width, height, pixels })
    }

    /// The pixel at (x, y), or `None` outside the image.
    pub fn pixel(&self, x: i64, y: i64) -> Option<[u8; 4]> {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return None;
        }
        let i = ((y as usize) * self.width as usize + x as usize) * 4;
        Some([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2], self.pixels[i + 3]])
    }
}

/// How two images differ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageDiff {
    /// The two images have different sizes (then every other field describes "all different").
    pub size_mismatch: bool,
    /// Pixels compared.
    pub pixels: usize,
    /// Pixels with some channel differing by more than the tolerance.
    pub differing_pixels: usize,
    /// Largest per-channel difference seen.
    pub max_channel_diff: u8,
    /// Mean absolute per-channel difference (0–255).
    pub mean_abs_diff: f64,
}

impl ImageDiff {
    /// Fraction of pixels beyond the tolerance (1 on size mismatch).
    pub fn differing_fraction(&self) -> f64 {
        if self.size_mismatch || self.pixels == 0 {
            1.0
        } else {
            self.differing_pixels as f64 / self.pixels as f64
        }
    }

    /// Whether at most `max_fraction` of the pixels differ beyond the tolerance.
    pub fn within(&self, max_fraction: f64) -> bool {
        !self.size_mismatch && self.differing_fraction() <= max_fraction
    }
}

/// Compares two RGBA8 images channel by channel; a pixel differs when any channel differs by
/// more than `tol` (software rasterisers and GPUs disagree by a few levels at edges).
pub fn compare_images(a: &RgbaImage, b: &RgbaImage, tol: u8) -> ImageDiff {
    if a.width != b.width || a.height != b.height || a.pixels.len() != b.pixels.len() {
        let pixels =
            (a.width as usize * a.height as usize).max(b.width as usize * b.height as usize);
        return ImageDiff {
            size_mismatch: true,
            pixels,
            differing_pixels: pixels,
            max_channel_diff: 255,
            mean_abs_diff: 255.0,
        };
    }
    let mut differing = 0usize;
    let mut max_diff = 0u8;
    let mut sum = 0u64;
    for (pa, pb) in a.pixels.chunks_exact(4).zip(b.pixels.chunks_exact(4)) {
        let mut differs = false;
        for k in 0..4 {
            let d = pa[k].abs_diff(pb[k]);
            sum += d as u64;
            max_diff = max_diff.max(d);
            differs |= d > tol;
        }
        differing += differs as usize;
    }
    let pixels = a.pixels.len() / 4;
    ImageDiff {
        size_mismatch: false,
        pixels,
        differing_pixels: differing,
        max_channel_diff: max_diff,
        mean_abs_diff: if pixels == 0 { 0.0 } else { sum as f64 / (pixels * 4) as f64 },
    }
}

/// Encodes RGBA8 as PNG.
#[cfg(not(target_arch = "wasm32"))]
pub fn encode_png(image: &RgbaImage) -> Result<Vec<u8>> {
    // Renders are opaque: dropping the alpha channel and letting the encoder pick a filter per
    // row makes contact sheets a fraction of the size, with the same pixels.
    let opaque = image.pixels.chunks_exact(4).all(|p| p[3] == 255);
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, image.width, image.height);
        encoder.set_color(if opaque { png::ColorType::Rgb } else { png::ColorType::Rgba });
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer =
            encoder.write_header().map_err(|e| Error::Render(format!("PNG header: {e}")))?;
        let data = if opaque {
            std::borrow::Cow::Owned(
                image.pixels.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
            )
        } else {
            std::borrow::Cow::Borrowed(&image.pixels[..])
        };
        writer.write_image_data(&data).map_err(|e| Error::Render(format!("PNG data: {e}")))?;
    }
    Ok(out)
}

/// Writes RGBA8 as a PNG file (creating parent folders).
#[cfg(not(target_arch = "wasm32"))]
pub fn write_png(path: impl AsRef<std::path::Path>, image: &RgbaImage) -> Result<()> {
    crate::error::write_file(path, &encode_png(image)?)
}

/// Reads a PNG file as RGBA8 (RGB and grey images are expanded; 16-bit is reduced to 8).
#[cfg(not(target_arch = "wasm32"))]
pub fn read_png(path: impl AsRef<std::path::Path>) -> Result<RgbaImage> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = crate::error::read_file(path)?;
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| Error::asset(&name, format!("PNG: {e}")))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| Error::asset(&name, format!("PNG: {e}")))?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width, info.height);
    let pixels = match info.color_type {
        png::ColorType::Rgba => buf,
        png::ColorType::Rgb => buf.chunks_exact(3).flat_map(|c| [c[0], c[1], c[2], 255]).collect(),
        png::ColorType::GrayscaleAlpha => {
            buf.chunks_exact(2).flat_map(|c| [c[0], c[0], c[0], c[1]]).collect()
        }
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => return Err(Error::asset(&name, "indexed PNG was not expanded")),
    };
    RgbaImage::new(w, h, pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_do_not_differ() {
        let a = RgbaImage::new(2, 1, vec![1, 2, 3, 255, 4, 5, 6, 255]).unwrap();
        let d = compare_images(&a, &a, 0);
        assert_eq!(d.differing_pixels, 0);
        assert!(d.within(0.0));
    }

    #[test]
    fn tolerance_and_size_mismatch() {
        let a = RgbaImage::new(2, 1, vec![10, 10, 10, 255, 10, 10, 10, 255]).unwrap();
        let b = RgbaImage::new(2, 1, vec![12, 10, 10, 255, 40, 10, 10, 255]).unwrap();
        let d = compare_images(&a, &b, 3);
        assert_eq!(d.differing_pixels, 1);
        assert_eq!(d.max_channel_diff, 30);
        let c = RgbaImage::new(1, 1, vec![0; 4]).unwrap();
        assert!(compare_images(&a, &c, 255).size_mismatch);
        assert!(RgbaImage::new(3, 3, vec![0; 4]).is_err());
    }

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn png_round_trip() {
        let a = RgbaImage::new(2, 2, (0..16).map(|i| i * 15).collect()).unwrap();
        let dir = std::env::temp_dir().join(format!("giraf-png-{}", std::process::id()));
        let path = dir.join("a.png");
        write_png(&path, &a).unwrap();
        assert_eq!(read_png(&path).unwrap(), a);
        let _ = std::fs::remove_dir_all(dir);
    }

    /// An opaque image is written as RGB, a translucent one keeps its alpha, and both read back
    /// pixel for pixel; the committed contact sheet re-encodes losslessly and no larger.
    #[test]
    fn png_round_trips_opaque_and_translucent() {
        let dir = std::env::temp_dir().join(format!("giraf-png-{}", std::process::id()));
        let opaque = RgbaImage::new(
            3,
            2,
            (0..24).map(|i| if i % 4 == 3 { 255 } else { (i * 10) as u8 }).collect(),
        )
        .unwrap();
        let mut translucent = opaque.clone();
        translucent.pixels[7] = 128;
        for (name, img, colour_type) in
            [("opaque.png", &opaque, 2u8), ("translucent.png", &translucent, 6)]
        {
            let bytes = encode_png(img).unwrap();
            assert_eq!(bytes[25], colour_type, "{name}: IHDR colour type");
            write_png(dir.join(name), img).unwrap();
            assert_eq!(read_png(dir.join(name)).unwrap().pixels, img.pixels, "{name}");
        }
        let sheet_path =
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/results/heights-ours.png");
        let sheet = read_png(sheet_path).unwrap();
        let again = encode_png(&sheet).unwrap();
        write_png(dir.join("sheet.png"), &sheet).unwrap();
        assert_eq!(read_png(dir.join("sheet.png")).unwrap().pixels, sheet.pixels);
        let before = std::fs::metadata(sheet_path).unwrap().len() as usize;
        assert!(again.len() <= before, "re-encoded {} bytes > committed {before}", again.len());
        eprintln!("contact sheet: {before} → {} bytes", again.len());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
