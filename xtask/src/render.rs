//! `cargo xtask render`: an animated GIF or a PNG contact sheet of the built-in expert playing
//! Invaders, from the native 210 × 160 frames, so a person can see that the game is right.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::{Context, bail};
use il_core::{Env, Expert, Query};
use il_envs::{Invaders, ObsKind};

const WIDTH: usize = Invaders::NATIVE_WIDTH;
const HEIGHT: usize = Invaders::NATIVE_HEIGHT;

/// Environments this command can draw.
const RENDERABLE: &[&str] = &["invaders", "invaders-state"];

/// Arguments of `render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment name (`invaders` or `invaders-state`: the same game).
    #[arg(long, default_value = "invaders")]
    pub env: String,
    /// Seed of the episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file: `.gif` for an animation, `.png` for a contact sheet of 16 frames.
    #[arg(long)]
    pub out: PathBuf,
    /// Agent steps to play at most (the episode may end first).
    #[arg(long, default_value_t = 1000)]
    pub frames: usize,
    /// Keep one image every this many agent steps.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Upscaling factor of the native frames (1 to 4).
    #[arg(long, default_value_t = 2)]
    pub scale: usize,
}

/// Runs `render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !RENDERABLE.contains(&args.env.as_str()) {
        // An unknown name gets the registry's message; a known one without a renderer says so.
        il_envs::task(&args.env)?;
        bail!(
            "environment `{}` has no renderer; renderable environments: {}",
            args.env,
            RENDERABLE.join(", ")
        );
    }
    if args.frames == 0 {
        bail!("--frames must be at least 1, got 0");
    }
    if args.every == 0 {
        bail!("--every must be at least 1, got 0");
    }
    if !(1..=4).contains(&args.scale) {
        bail!("--scale must be 1 to 4, got {}", args.scale);
    }
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_lowercase);
    let gif = match ext.as_deref() {
        Some("gif") => true,
        Some("png") => false,
        _ => bail!("--out `{}` must end in .gif or .png", args.out.display()),
    };
    // The state variant draws nothing while it plays, so it is the faster of the two.
    let mut env = Invaders::new(ObsKind::State);
    let mut expert = il_envs::task(&args.env)?.expert();
    let reset = env
        .reset(args.seed)
        .with_context(|| format!("reset with seed {}", args.seed))?;
    let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
    let mut images = vec![env.native_frame()];
    let mut steps = 0;
    while steps < args.frames {
        let action = expert.label(Query {
            obs: &obs,
            expert_obs: &expert_obs,
        })?;
        let step = env
            .step(&action)
            .with_context(|| format!("step {steps} of seed {}", args.seed))?;
        steps += 1;
        if steps % args.every == 0 || step.done() {
            images.push(env.native_frame());
        }
        if step.done() {
            break;
        }
        (obs, expert_obs) = (step.obs, step.expert_obs);
    }
    let file = File::create(&args.out).with_context(|| format!("cannot write `{}`", args.out.display()))?;
    let out = BufWriter::new(file);
    let written = if gif {
        write_gif(out, &images, args.scale, args.every)
    } else {
        write_png(out, &images, args.scale)
    }
    .with_context(|| format!("cannot write `{}`", args.out.display()))?;
    let s = env.state();
    println!(
        "wrote {written} frames of {} (seed {}, {steps} steps, score {}, wave {}, lives {}) to {}",
        args.env,
        args.seed,
        s.score,
        s.wave,
        s.lives,
        args.out.display()
    );
    Ok(())
}

/// A native frame of gray levels, upscaled `scale` times.
fn upscale(frame: &[u8], scale: usize) -> Vec<u8> {
    let w = WIDTH * scale;
    let mut out = vec![0; w * HEIGHT * scale];
    for (y, row) in out.chunks_exact_mut(w).enumerate() {
        for (x, p) in row.iter_mut().enumerate() {
            *p = frame[(y / scale) * WIDTH + x / scale];
        }
    }
    out
}

/// The display colours of all 256 gray levels, as a flat RGB palette.
fn palette() -> Vec<u8> {
    (0..=255u8).flat_map(Invaders::colour).collect()
}

/// One GIF frame per image; the frame's gray levels are the palette indices.
fn write_gif(out: impl std::io::Write, images: &[Vec<u8>], scale: usize, every: usize) -> anyhow::Result<usize> {
    let (w, h) = ((WIDTH * scale) as u16, (HEIGHT * scale) as u16);
    let mut encoder = gif::Encoder::new(out, w, h, &palette())?;
    encoder.set_repeat(gif::Repeat::Infinite)?;
    // One agent step is 4 frames at 60 Hz: 1/15 s, in hundredths.
    let delay = (every * 100 / 15).clamp(2, u16::MAX as usize) as u16;
    for image in images {
        let mut frame = gif::Frame::from_indexed_pixels(w, h, upscale(image, scale), None);
        frame.delay = delay;
        encoder.write_frame(&frame)?;
    }
    Ok(images.len())
}

/// A contact sheet of up to 16 images spread evenly over the episode, 4 per row.
fn write_png(out: impl std::io::Write, images: &[Vec<u8>], scale: usize) -> anyhow::Result<usize> {
    let n = images.len().min(16);
    let picks: Vec<&Vec<u8>> = (0..n)
        .map(|i| &images[i * (images.len() - 1) / (n - 1).max(1)])
        .collect();
    let (cols, gap) = (n.min(4), 4);
    let rows = n.div_ceil(cols);
    let (fw, fh) = (WIDTH * scale, HEIGHT * scale);
    let (w, h) = (cols * fw + (cols - 1) * gap, rows * fh + (rows - 1) * gap);
    let mut rgb = vec![40u8; w * h * 3];
    for (k, image) in picks.iter().enumerate() {
        let (x0, y0) = ((k % cols) * (fw + gap), (k / cols) * (fh + gap));
        let big = upscale(image, scale);
        for y in 0..fh {
            for x in 0..fw {
                let c = Invaders::colour(big[y * fw + x]);
                let i = ((y0 + y) * w + x0 + x) * 3;
                rgb[i..i + 3].copy_from_slice(&c);
            }
        }
    }
    let mut encoder = png::Encoder::new(out, w as u32, h as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(&rgb)?;
    Ok(n)
}
