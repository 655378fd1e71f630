//! `Frame`: an RGB picture of an env's current state, what `Env::render` returns, for people to look at.

/// An RGB image, 8 bits per channel, rows from the top.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Frame {
    /// A frame of `width` x `height` pixels from `rgb` (3 bytes per pixel, rows from the top).
    ///
    /// # Panics
    /// If `rgb` does not hold exactly `3 * width * height` bytes, or a side is 0.
    pub fn new(width: usize, height: usize, rgb: Vec<u8>) -> Frame {
        assert!(width > 0 && height > 0, "a frame has pixels");
        assert_eq!(rgb.len(), 3 * width * height, "3 bytes per pixel");
        Frame { width, height, rgb }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels, 3 bytes each, row by row from the top.
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// The colour at (`x`, `y`), `y` from the top.
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}
