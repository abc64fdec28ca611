//! Colormaps for scalar fields (BPS distances, contact probabilities). Polynomial fits, output
//! sRGB RGBA (alpha 1), input clamped to [0, 1].

/// Matplotlib's viridis (perceptually uniform; dark purple → yellow). Polynomial fit by
/// Matt Zucker (CC0).
pub fn viridis(t: f32) -> [f32; 4] {
    const C: [[f32; 3]; 7] = [
        [0.277_727_33, 0.005_407_344_5, 0.334_099_8],
        [0.105_093_04, 1.404_613_5, 1.384_590_1],
        [-0.330_861_84, 0.214_847_56, 0.095_095_16],
        [-4.634_230_6, -5.799_101, -19.332_441],
        [6.228_27, 14.179_933, 56.690_55],
        [4.776_385, -13.745_145, -65.353_03],
        [-5.435_456, 4.645_852_6, 26.312_435],
    ];
    let t = sanitize(t);
    let mut rgb = [0f32; 3];
    for (k, out) in rgb.iter_mut().enumerate() {
        let mut acc = C[6][k];
        for c in C[..6].iter().rev() {
            acc = c[k] + t * acc;
        }
        *out = acc.clamp(0.0, 1.0);
    }
    [rgb[0], rgb[1], rgb[2], 1.0]
}

/// Google's turbo (rainbow-like, high contrast). Polynomial fit by Ruofei Du (Apache-2.0).
pub fn turbo(t: f32) -> [f32; 4] {
    let x = sanitize(t);
    let v4 = [1.0, x, x * x, x * x * x];
    let v2 = [v4[2] * v4[2], v4[3] * v4[2]];
    let dot4 = |k: [f32; 4]| k[0] * v4[0] + k[1] * v4[1] + k[2] * v4[2] + k[3] * v4[3];
    let dot2 = |k: [f32; 2]| k[0] * v2[0] + k[1] * v2[1];
    let r =
        dot4([0.135_721_38, 4.615_392_6, -42.660_324, 132.131_08]) + dot2([-152.942_4, 59.286_38]);
    let g = dot4([0.091_402_61, 2.194_188_4, 4.842_966_6, -14.185_033])
        + dot2([4.277_298_6, 2.829_566]);
    let b = dot4([0.106_673_3, 12.641_946, -60.582_05, 110.362_77]) + dot2([-89.903_11, 27.348_25]);
    [r.clamp(0.0, 1.0), g.clamp(0.0, 1.0), b.clamp(0.0, 1.0), 1.0]
}

/// Which colormap to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Colormap {
    #[default]
    Viridis,
    Turbo,
}

impl Colormap {
    pub fn sample(self, t: f32) -> [f32; 4] {
        match self {
            Colormap::Viridis => viridis(t),
            Colormap::Turbo => turbo(t),
        }
    }

    /// A CSS `linear-gradient(...)` of the map (left = 0), for legends on the web page.
    pub fn css_gradient(self, stops: usize) -> String {
        self.css(stops, false)
    }

    /// Same, running from 1 (left) to 0 (right): the legend of [`distance_color`], near → far.
    pub fn css_gradient_reversed(self, stops: usize) -> String {
        self.css(stops, true)
    }

    fn css(self, stops: usize, reversed: bool) -> String {
        let stops = stops.max(2);
        let parts: Vec<String> = (0..stops)
            .map(|i| {
                let t = i as f32 / (stops - 1) as f32;
                let c = self.sample(if reversed { 1.0 - t } else { t });
                let to8 = |x: f32| (x * 255.0).round() as u8;
                format!("rgb({},{},{}) {:.1}%", to8(c[0]), to8(c[1]), to8(c[2]), t * 100.0)
            })
            .collect();
        format!("linear-gradient(to right, {})", parts.join(", "))
    }
}

/// Maps a distance to a colour: 0 m (touching) → the bright end, `max_distance` and beyond → the
/// dark end.
pub fn distance_color(map: Colormap, distance: f32, max_distance: f32) -> [f32; 4] {
    let t = if max_distance > 0.0 { distance / max_distance } else { 0.0 };
    map.sample(1.0 - t)
}

fn sanitize(t: f32) -> f32 {
    if t.is_nan() {
        0.0
    } else {
        t.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 4], b: [f32; 3], tol: f32) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < tol)
    }

    #[test]
    fn viridis_endpoints_match_matplotlib() {
        assert!(close(viridis(0.0), [0.267, 0.005, 0.329], 0.02), "{:?}", viridis(0.0));
        assert!(close(viridis(1.0), [0.993, 0.906, 0.144], 0.02), "{:?}", viridis(1.0));
        assert!(close(viridis(0.5), [0.128, 0.567, 0.551], 0.02), "{:?}", viridis(0.5));
    }

    #[test]
    fn turbo_runs_dark_blue_green_red() {
        let (lo, mid, hi) = (turbo(0.0), turbo(0.5), turbo(1.0));
        assert!(lo[..3].iter().all(|&c| c < 0.25), "{lo:?}");
        assert!(mid[1] > mid[0] && mid[1] > mid[2], "{mid:?}");
        assert!(hi[0] > 0.4 && hi[0] > 4.0 * hi[1], "{hi:?}");
    }

    #[test]
    fn nan_and_out_of_range_are_clamped() {
        assert_eq!(viridis(f32::NAN), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(distance_color(Colormap::Viridis, 0.0, 0.5), viridis(1.0));
    }

    #[test]
    fn css_gradient_is_well_formed() {
        let css = Colormap::Viridis.css_gradient(5);
        assert!(css.starts_with("linear-gradient(to right, rgb("));
        assert_eq!(css.matches("rgb(").count(), 5);
        let rev = Colormap::Viridis.css_gradient_reversed(5);
        let first =
            |s: &str| s.split("rgb(").nth(1).unwrap().split(')').next().unwrap().to_string();
        let last =
            |s: &str| s.rsplit("rgb(").next().unwrap().split(')').next().unwrap().to_string();
        assert_eq!(first(&rev), last(&css));
    }
}
