//! The loss curve as a PNG: training loss (thin, smoothed) and validation loss (dots) on a log
//! scale against the optimiser step, with tick labels drawn from a 3×5 pixel font so the file
//! needs no font or plotting library.
use crate::error::Result;

const W: usize = 900;
const H: usize = 420;
const LEFT: usize = 70;
const RIGHT: usize = 20;
const TOP: usize = 20;
const BOTTOM: usize = 40;

struct Canvas {
    px: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let i = (y as usize * W + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: [u8; 3]) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        loop {
            self.set(x, y, c);
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    fn text(&mut self, s: &str, x: i64, y: i64, c: [u8; 3]) {
        for (k, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (4 >> col) != 0 {
                        for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            self.set(x + (k as i64) * 8 + col * 2 + ox, y + row as i64 * 2 + oy, c);
                        }
                    }
                }
            }
        }
    }
}

fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        'e' => [7, 5, 7, 4, 7],
        'k' => [4, 5, 6, 5, 5],
        _ => [0, 0, 0, 0, 0],
    }
}

/// Renders `(step, loss)` series to PNG bytes.
pub fn loss_curve_png(train: &[(usize, f64)], val: &[(usize, f64)]) -> Result<Vec<u8>> {
    let mut cv = Canvas { px: vec![255; W * H * 3] };
    let all = train.iter().chain(val).map(|p| p.1).filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = all.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo > hi { (0.1, 1.0) } else { (lo, hi) };
    let (ylo, yhi) = (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0));
    let xmax = train.iter().chain(val).map(|p| p.0).max().unwrap_or(1).max(1) as f64;
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let map = |s: usize, v: f64| -> (i64, i64) {
        let x = LEFT as f64 + s as f64 / xmax * pw;
        let y = TOP as f64 + (yhi - v.max(1e-12).log10()) / (yhi - ylo) * ph;
        (x.round() as i64, y.round() as i64)
    };
    let grey = [200, 200, 200];
    let black = [0, 0, 0];
    // Decade grid lines and labels.
    let mut d = ylo;
    while d <= yhi + 1e-9 {
        let (_, y) = map(0, 10f64.powf(d));
        cv.line((LEFT as i64, y), ((W - RIGHT) as i64, y), grey);
        cv.text(&format!("1e{}", d as i64), 8, y - 5, black);
        d += 1.0;
    }
    for k in 0..=5 {
        let s = (xmax * k as f64 / 5.0).round() as usize;
        let (x, _) = map(s, 10f64.powf(ylo));
        cv.line((x, TOP as i64), (x, (H - BOTTOM) as i64), grey);
        let label = if s >= 10_000 { format!("{}k", s / 1000) } else { s.to_string() };
        cv.text(&label, x - 8, (H - BOTTOM + 10) as i64, black);
    }
    cv.line((LEFT as i64, TOP as i64), (LEFT as i64, (H - BOTTOM) as i64), black);
    cv.line((LEFT as i64, (H - BOTTOM) as i64), ((W - RIGHT) as i64, (H - BOTTOM) as i64), black);
    // Training loss: exponential moving average so the trend is readable.
    let mut ema: Option<f64> = None;
    let mut prev: Option<(i64, i64)> = None;
    for &(s, v) in train.iter().filter(|p| p.1.is_finite()) {
        let e = match ema {
            Some(e) => 0.9 * e + 0.1 * v,
            None => v,
        };
        ema = Some(e);
        let p = map(s, e);
        if let Some(q) = prev {
            cv.line(q, p, [40, 90, 200]);
        }
        prev = Some(p);
    }
    for &(s, v) in val.iter().filter(|p| p.1.is_finite()) {
        let (x, y) = map(s, v);
        for dx in -2..=2 {
            for dy in -2..=2 {
                cv.set(x + dx, y + dy, [220, 60, 30]);
            }
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, W as u32, H as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| crate::error::Error::invalid(format!("loss curve PNG: {e}")))?;
        w.write_image_data(&cv.px)
            .map_err(|e| crate::error::Error::invalid(format!("loss curve PNG: {e}")))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn plot_decodes_as_png_with_curve_pixels() {
        let train: Vec<(usize, f64)> =
            (0..200).map(|s| (s, 2.0 * (-(s as f64) / 50.0).exp() + 0.05)).collect();
        let val = vec![(50, 0.8), (100, 0.3), (199, 0.1)];
        let bytes = super::loss_curve_png(&train, &val).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (900, 420));
        let blue = buf.chunks(3).filter(|p| p == &[40, 90, 200]).count();
        let red = buf.chunks(3).filter(|p| p == &[220, 60, 30]).count();
        assert!(blue > 300 && red >= 3 * 25, "{blue} {red}");
    }
}
