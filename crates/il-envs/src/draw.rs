//! A small RGB canvas with filled polygons, discs and lines, on which the envs draw their
//! `render` frames (no anti-aliasing: a handful of exact colours per frame).

use il_core::Frame;

/// An RGB colour.
pub(crate) type Rgb = [u8; 3];

/// A canvas in pixel coordinates, `y` from the top.
pub(crate) struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `background`.
    pub(crate) fn new(width: usize, height: usize, background: Rgb) -> Canvas {
        Canvas {
            width,
            height,
            rgb: background.repeat(width * height),
        }
    }

    /// Sets one pixel; outside the canvas does nothing.
    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fills the polygon with corners `points` (any simple polygon), by pixel centres.
    pub(crate) fn polygon(&mut self, points: &[(f64, f64)], c: Rgb) {
        if points.len() < 3 {
            return;
        }
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
        let (y0, y1) = (
            (lo - 0.5).ceil().max(0.0) as i64,
            (hi - 0.5).floor().min(self.height as f64 - 1.0) as i64,
        );
        let mut xs = Vec::new();
        for y in y0..=y1 {
            let cy = y as f64 + 0.5;
            xs.clear();
            for (i, &(ax, ay)) in points.iter().enumerate() {
                let (bx, by) = points[(i + 1) % points.len()];
                if (ay <= cy) != (by <= cy) {
                    xs.push(ax + (cy - ay) / (by - ay) * (bx - ax));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let (from, to) = ((pair[0] - 0.5).ceil() as i64, (pair[1] - 0.5).floor() as i64);
                for x in from.max(0)..=to.min(self.width as i64 - 1) {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// Fills the axis-aligned rectangle between two corners.
    pub(crate) fn rect(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: Rgb) {
        self.polygon(&[(x0, y0), (x1, y0), (x1, y1), (x0, y1)], c);
    }

    /// Fills the disc of radius `r` around `centre`.
    pub(crate) fn disc(&mut self, (cx, cy): (f64, f64), r: f64, c: Rgb) {
        for y in (cy - r).floor() as i64..=(cy + r).ceil() as i64 {
            for x in (cx - r).floor() as i64..=(cx + r).ceil() as i64 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A line `width` pixels wide from `a` to `b`.
    pub(crate) fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, c: Rgb) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt().max(1e-9);
        let (nx, ny) = (-dy / len * width / 2.0, dx / len * width / 2.0);
        self.polygon(
            &[
                (a.0 + nx, a.1 + ny),
                (b.0 + nx, b.1 + ny),
                (b.0 - nx, b.1 - ny),
                (a.0 - nx, a.1 - ny),
            ],
            c,
        );
    }

    /// The finished frame.
    pub(crate) fn into_frame(self) -> Frame {
        Frame::new(self.width, self.height, self.rgb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: Rgb = [255, 255, 255];
    const K: Rgb = [0, 0, 0];

    #[test]
    fn shapes_cover_the_pixels_whose_centres_they_contain() {
        let mut c = Canvas::new(10, 10, K);
        c.rect((2.0, 3.0), (5.0, 4.0), W);
        c.polygon(&[(6.0, 6.0), (10.0, 6.0), (6.0, 10.0)], W);
        c.disc((1.5, 8.5), 1.0, W);
        let f = c.into_frame();
        let lit: Vec<(usize, usize)> = (0..10)
            .flat_map(|y| (0..10).map(move |x| (x, y)))
            .filter(|&(x, y)| f.pixel(x, y) == W)
            .collect();
        // The rectangle: x 2..5 on row 3.
        for x in 2..5 {
            assert!(lit.contains(&(x, 3)), "({x}, 3)");
        }
        assert!(!lit.contains(&(5, 3)) && !lit.contains(&(2, 4)));
        // The triangle's right angle, and not the far corner of its square.
        assert!(lit.contains(&(6, 6)) && !lit.contains(&(9, 9)));
        // The disc: its centre pixel and its four neighbours.
        for p in [(1, 8), (0, 8), (2, 8), (1, 7), (1, 9)] {
            assert!(lit.contains(&p), "{p:?}");
        }
        assert_eq!(lit.len(), 3 + (4 + 3 + 2 + 1) + 5);
    }

    #[test]
    fn drawing_outside_the_canvas_is_clipped() {
        let mut c = Canvas::new(4, 3, K);
        c.rect((-10.0, -10.0), (20.0, 20.0), W);
        c.line((-5.0, 1.5), (50.0, 1.5), 1.0, K);
        let f = c.into_frame();
        assert_eq!(f.pixel(0, 0), W);
        assert_eq!(f.pixel(3, 1), K);
        assert_eq!(f.pixel(3, 2), W);
    }
}
