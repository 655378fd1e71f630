//! The DeepMind preprocessing of a native frame: max over two frames, then an area-average
//! resize from 210 × 160 to 84 × 84.
//!
//! Area averaging (OpenCV's `INTER_AREA`) gives each output pixel the mean of the input area it
//! covers, with fractional weights at the edges, so thin objects (1-pixel shots) fade instead of
//! vanishing between samples as they would with nearest-neighbour sampling.

use super::game::{HEIGHT, WIDTH};

/// Side of a processed frame.
pub(crate) const SIZE: usize = 84;

/// Precomputed area-average taps of one axis: for each output index, the input range it covers
/// and one weight per input in it.
#[derive(Clone, Debug)]
struct Taps {
    start: Vec<usize>,
    offset: Vec<usize>,
    weights: Vec<f32>,
}

impl Taps {
    fn new(n_in: usize, n_out: usize) -> Self {
        let scale = n_in as f64 / n_out as f64;
        let (mut start, mut offset, mut weights) = (vec![], vec![0], vec![]);
        for o in 0..n_out {
            let (lo, hi) = (o as f64 * scale, (o + 1) as f64 * scale);
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(n_in);
            start.push(first);
            for i in first..last {
                let overlap = (hi.min((i + 1) as f64) - lo.max(i as f64)).max(0.0);
                weights.push((overlap / scale) as f32);
            }
            offset.push(weights.len());
        }
        Taps { start, offset, weights }
    }

    fn of(&self, o: usize) -> (usize, &[f32]) {
        (self.start[o], &self.weights[self.offset[o]..self.offset[o + 1]])
    }
}

/// The resize from a native frame to an 84 × 84 one, with its scratch buffers (so the step loop
/// does not allocate).
#[derive(Clone, Debug)]
pub(crate) struct Preprocess {
    cols: Taps,
    rows: Taps,
    /// The horizontally resized rows, `HEIGHT * SIZE`.
    tmp: Vec<f32>,
    /// The max of two native frames.
    max: Vec<u8>,
}

impl Default for Preprocess {
    fn default() -> Self {
        Preprocess {
            cols: Taps::new(WIDTH, SIZE),
            rows: Taps::new(HEIGHT, SIZE),
            tmp: vec![0.0; HEIGHT * SIZE],
            max: vec![0; HEIGHT * WIDTH],
        }
    }
}

impl Preprocess {
    /// Resizes a native frame into `out` (`SIZE * SIZE` bytes).
    pub(crate) fn resize(&mut self, src: &[u8], out: &mut [u8]) {
        assert_eq!(src.len(), WIDTH * HEIGHT, "Preprocess::resize needs a native frame");
        assert_eq!(out.len(), SIZE * SIZE, "Preprocess::resize writes an 84 x 84 frame");
        for (row, tmp) in src.chunks_exact(WIDTH).zip(self.tmp.chunks_exact_mut(SIZE)) {
            for (o, t) in tmp.iter_mut().enumerate() {
                let (first, w) = self.cols.of(o);
                *t = w.iter().zip(&row[first..]).map(|(&w, &p)| w * f32::from(p)).sum();
            }
        }
        let mut acc = [0.0f32; SIZE];
        for (o, out_row) in out.chunks_exact_mut(SIZE).enumerate() {
            acc.fill(0.0);
            let (first, w) = self.rows.of(o);
            for (k, &wk) in w.iter().enumerate() {
                let tmp = &self.tmp[(first + k) * SIZE..(first + k + 1) * SIZE];
                for (a, &t) in acc.iter_mut().zip(tmp) {
                    *a += wk * t;
                }
            }
            for (o, &a) in out_row.iter_mut().zip(&acc) {
                *o = (a + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// The pixel-wise max of two native frames, resized into `out`.
    pub(crate) fn max_resize(&mut self, a: &[u8], b: &[u8], out: &mut [u8]) {
        let mut max = std::mem::take(&mut self.max);
        for ((m, &x), &y) in max.iter_mut().zip(a).zip(b) {
            *m = x.max(y);
        }
        self.resize(&max, out);
        self.max = max;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_weights_sum_to_one_and_a_flat_frame_stays_flat() {
        for (n, m) in [(WIDTH, SIZE), (HEIGHT, SIZE)] {
            let taps = Taps::new(n, m);
            for o in 0..m {
                let sum: f32 = taps.of(o).1.iter().sum();
                assert!(
                    (sum - 1.0).abs() < 1e-5,
                    "output {o} of {n} -> {m}: weights sum to {sum}"
                );
            }
        }
        let mut p = Preprocess::default();
        let mut out = vec![0u8; SIZE * SIZE];
        p.resize(&vec![77u8; WIDTH * HEIGHT], &mut out);
        assert!(out.iter().all(|&v| v == 77));
    }

    #[test]
    fn a_block_is_averaged_over_the_area_it_covers() {
        // Input rows 0..5 (2 output rows of 2.5 each) and columns 0..40 (21 output columns of
        // 1.905 each) at 255: output row 0 and 1 are full, row 2 empty.
        let mut src = vec![0u8; WIDTH * HEIGHT];
        for y in 0..5 {
            for x in 0..40 {
                src[y * WIDTH + x] = 255;
            }
        }
        let mut p = Preprocess::default();
        let mut out = vec![0u8; SIZE * SIZE];
        p.resize(&src, &mut out);
        assert_eq!(out[0], 255);
        assert_eq!(out[SIZE + 20], 255);
        assert_eq!(out[2 * SIZE], 0);
        // Column 21 covers input 40.0..41.9: nothing lit.
        assert_eq!(out[21], 0);
    }
}
