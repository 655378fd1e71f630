//! `cargo xtask render`: an animated GIF or a PNG contact sheet of one episode of any env that
//! draws itself (`Env::render`), played by its built-in expert, an external expert or a trained
//! learner, so a person can see what the numbers mean.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use il_core::{Action, Env, Expert, Frame, Learner, Query};
use il_envs::{BoxedEnv, ExternalEnv};
use il_experts::{ExternalExpert, ExternalExpertOptions};
use il_nets::NetLearner;

use crate::experiment::ENV_TIMEOUT_S;

/// Arguments of `render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment name (every built-in env draws itself).
    #[arg(long, default_value = "invaders", conflicts_with = "run")]
    pub env: String,
    /// External environment command (docs/EXTERNAL.md), in place of `--env`; it must draw
    /// itself (`"render": true` in its hello, `python/gym_env.py --render`), and a learner or an
    /// external expert plays it.
    #[arg(long, conflicts_with = "run")]
    pub env_cmd: Option<String>,
    /// A run folder: its env, played by its final learner (`learner.bin`).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// A saved learner plays (on `--env`, or on the `--run` folder's env).
    #[arg(long, conflicts_with = "expert_cmd")]
    pub learner: Option<PathBuf>,
    /// An external expert plays (a command speaking the expert protocol, docs/EXTERNAL.md).
    #[arg(long, conflicts_with = "run")]
    pub expert_cmd: Option<String>,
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
    /// Upscaling factor (1 to 4); default 2 for frames narrower than 300 pixels, else 1.
    #[arg(long)]
    pub scale: Option<usize>,
    /// Agent steps per second of the animation.
    #[arg(long, default_value_t = 15.0)]
    pub fps: f64,
}

/// Who plays.
enum Actor {
    Expert(Box<dyn Expert + Send>),
    Learner(NetLearner),
}

impl Actor {
    fn act(&mut self, query: Query<'_>) -> anyhow::Result<Action> {
        Ok(match self {
            Actor::Expert(e) => e.label(query)?,
            Actor::Learner(l) => l.act_eval(query.obs)?,
        })
    }
}

/// The env, who plays it, and their names.
fn parts(args: &Args) -> anyhow::Result<(BoxedEnv, Actor, String, String)> {
    if let Some(dir) = &args.run {
        let (run, learner, path) = crate::eval::run_learner(dir, args.learner.as_deref())?;
        let env_name = run.config().env.to_string();
        return Ok((
            run.task().env()?,
            Actor::Learner(learner),
            env_name,
            format!("learner {}", path.display()),
        ));
    }
    if let Some(cmd) = &args.env_cmd {
        let env = ExternalEnv::spawn(cmd, Duration::from_secs_f64(ENV_TIMEOUT_S))?;
        let (actor, name) = match (&args.learner, &args.expert_cmd) {
            (Some(path), _) => (
                Actor::Learner(NetLearner::load(path)?),
                format!("learner {}", path.display()),
            ),
            (None, Some(expert)) => (
                Actor::Expert(Box::new(ExternalExpert::spawn(
                    expert,
                    ExternalExpertOptions::default(),
                )?)),
                format!("expert `{expert}`"),
            ),
            (None, None) => bail!("--env-cmd has no built-in expert: give --learner FILE or --expert-cmd CMD"),
        };
        return Ok((Box::new(env), actor, format!("`{cmd}`"), name));
    }
    let task = il_envs::task(&args.env)?;
    let (actor, name) = match (&args.learner, &args.expert_cmd) {
        (Some(path), _) => (
            Actor::Learner(NetLearner::load(path)?),
            format!("learner {}", path.display()),
        ),
        (None, Some(cmd)) => {
            let options = ExternalExpertOptions::default();
            (
                Actor::Expert(Box::new(ExternalExpert::spawn(cmd, options)?)),
                format!("expert `{cmd}`"),
            )
        }
        (None, None) => (Actor::Expert(task.expert()), "its built-in expert".to_string()),
    };
    Ok((task.env(), actor, args.env.clone(), name))
}

/// Runs `render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.frames == 0 {
        bail!("--frames must be at least 1, got 0");
    }
    if args.every == 0 {
        bail!("--every must be at least 1, got 0");
    }
    if let Some(s) = args.scale
        && !(1..=4).contains(&s)
    {
        bail!("--scale must be 1 to 4, got {s}");
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        bail!("--fps must be a positive number, got {}", args.fps);
    }
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_lowercase);
    let gif = match ext.as_deref() {
        Some("gif") => true,
        Some("png") => false,
        _ => bail!("--out `{}` must end in .gif or .png", args.out.display()),
    };
    let (mut env, mut actor, env_name, actor_name) = parts(&args)?;
    let reset = env
        .reset(args.seed)
        .with_context(|| format!("reset with seed {}", args.seed))?;
    let Some(first) = env.render() else {
        bail!(
            "environment {env_name} does not draw itself (its `Env::render` gives nothing; an external env \
             must say `\"render\": true` in its hello and answer {{\"op\":\"render\"}}, as `python/gym_env.py --render` does)"
        );
    };
    let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
    let mut images = vec![first];
    let (mut steps, mut total) = (0, 0.0);
    while steps < args.frames {
        let action = actor
            .act(Query {
                obs: &obs,
                expert_obs: &expert_obs,
            })
            .with_context(|| format!("step {steps} of seed {}", args.seed))?;
        let step = env
            .step(&action)
            .with_context(|| format!("step {steps} of seed {}", args.seed))?;
        steps += 1;
        total += step.reward;
        if (steps % args.every == 0 || step.done())
            && let Some(frame) = env.render()
        {
            images.push(frame);
        }
        if step.done() {
            break;
        }
        (obs, expert_obs) = (step.obs, step.expert_obs);
    }
    let scale = args.scale.unwrap_or(if images[0].width() < 300 { 2 } else { 1 });
    let images: Vec<Frame> = images.iter().map(|f| upscale(f, scale)).collect();
    let file = File::create(&args.out).with_context(|| format!("cannot write `{}`", args.out.display()))?;
    let out = BufWriter::new(file);
    let written = if gif {
        let delay = (args.every as f64 * 100.0 / args.fps)
            .round()
            .clamp(2.0, f64::from(u16::MAX)) as u16;
        write_gif(out, &images, delay)
    } else {
        write_png(out, &images)
    }
    .with_context(|| format!("cannot write `{}`", args.out.display()))?;
    println!(
        "wrote {written} frames of {env_name} played by {actor_name} (seed {}, {steps} steps, return {total:.1}) to {}",
        args.seed,
        args.out.display()
    );
    Ok(())
}

/// `frame` with each pixel repeated `scale` times in both directions.
fn upscale(frame: &Frame, scale: usize) -> Frame {
    if scale == 1 {
        return frame.clone();
    }
    let (w, h) = (frame.width() * scale, frame.height() * scale);
    let mut rgb = Vec::with_capacity(3 * w * h);
    for y in 0..h {
        for x in 0..w {
            rgb.extend_from_slice(&frame.pixel(x / scale, y / scale));
        }
    }
    Frame::new(w, h, rgb)
}

/// The frames' colours as one palette, if there are at most 256 of them (our envs draw a few
/// exact colours), and each frame as indices into it.
fn indexed(images: &[Frame]) -> Option<(Vec<u8>, Vec<Vec<u8>>)> {
    let mut index: HashMap<[u8; 3], u8> = HashMap::new();
    let mut palette = Vec::new();
    let mut frames = Vec::with_capacity(images.len());
    for image in images {
        let mut pixels = Vec::with_capacity(image.width() * image.height());
        for p in image.rgb().chunks_exact(3) {
            let c = [p[0], p[1], p[2]];
            let i = match index.get(&c) {
                Some(&i) => i,
                None => {
                    let i = u8::try_from(index.len()).ok()?;
                    index.insert(c, i);
                    palette.extend_from_slice(&c);
                    i
                }
            };
            pixels.push(i);
        }
        frames.push(pixels);
    }
    Some((palette, frames))
}

/// One GIF frame per image, `delay` hundredths of a second each, looping.
fn write_gif(out: impl std::io::Write, images: &[Frame], delay: u16) -> anyhow::Result<usize> {
    let (w, h) = (u16::try_from(images[0].width())?, u16::try_from(images[0].height())?);
    match indexed(images) {
        Some((palette, frames)) => {
            let mut encoder = gif::Encoder::new(out, w, h, &palette)?;
            encoder.set_repeat(gif::Repeat::Infinite)?;
            for pixels in frames {
                let mut frame = gif::Frame::from_indexed_pixels(w, h, pixels, None);
                frame.delay = delay;
                encoder.write_frame(&frame)?;
            }
        }
        None => {
            let mut encoder = gif::Encoder::new(out, w, h, &[])?;
            encoder.set_repeat(gif::Repeat::Infinite)?;
            for image in images {
                let mut frame = gif::Frame::from_rgb_speed(w, h, image.rgb(), 10);
                frame.delay = delay;
                encoder.write_frame(&frame)?;
            }
        }
    }
    Ok(images.len())
}

/// A contact sheet of up to 16 images spread evenly over the episode, 4 per row.
pub(crate) fn write_png(out: impl std::io::Write, images: &[Frame]) -> anyhow::Result<usize> {
    let n = images.len().min(16);
    let picks: Vec<&Frame> = (0..n)
        .map(|i| &images[i * (images.len() - 1) / (n - 1).max(1)])
        .collect();
    let (cols, gap) = (n.min(4), 4);
    let rows = n.div_ceil(cols);
    let (fw, fh) = (images[0].width(), images[0].height());
    let (w, h) = (cols * fw + (cols - 1) * gap, rows * fh + (rows - 1) * gap);
    let mut rgb = vec![40u8; w * h * 3];
    for (k, image) in picks.iter().enumerate() {
        let (x0, y0) = ((k % cols) * (fw + gap), (k / cols) * (fh + gap));
        for y in 0..fh {
            let row = &image.rgb()[3 * y * fw..3 * (y + 1) * fw];
            let i = ((y0 + y) * w + x0) * 3;
            rgb[i..i + 3 * fw].copy_from_slice(row);
        }
    }
    let mut encoder = png::Encoder::new(out, w as u32, h as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(&rgb)?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn few_colours_make_an_exact_palette_and_many_do_not() {
        let two = Frame::new(2, 1, vec![1, 2, 3, 4, 5, 6]);
        let (palette, frames) = indexed(&[two.clone(), two]).unwrap();
        assert_eq!(palette, [1, 2, 3, 4, 5, 6]);
        assert_eq!(frames, [vec![0, 1], vec![0, 1]]);
        let many = Frame::new(300, 1, (0..300u32).flat_map(|k| [k as u8, (k >> 8) as u8, 0]).collect());
        assert!(indexed(&[many]).is_none());
    }

    #[test]
    fn upscaling_repeats_pixels() {
        let f = upscale(&Frame::new(2, 1, vec![9, 9, 9, 0, 0, 0]), 2);
        assert_eq!((f.width(), f.height()), (4, 2));
        assert_eq!(f.pixel(1, 1), [9, 9, 9]);
        assert_eq!(f.pixel(2, 0), [0, 0, 0]);
    }
}
