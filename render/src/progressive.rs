//! Progressive rendering: a scene that gave no sample count is rendered in passes that
//! continue the same sample sequences, until the estimated noise of the running mean is
//! below a target or the next pass would overrun the time budget. The noise comes from
//! the spread of the passes: with pass means m_i over n_i samples and N = Σ n_i,
//!
//!   M = Σ n_i m_i / N,  σ̂² = (Σ n_i m_i² − N M²)/(P − 1),  SE(M) = σ̂/√N,
//!
//! per pixel and channel (P passes), mapped to 8-bit sRGB levels through the display
//! encoding at the scene's exposure and averaged as an RMS over the image.

use std::time::Instant;

use crate::post::srgb_encode;
use crate::scene::{PreparedScene, Progressive};

/// Samples per pixel of the first pass.
const FIRST_PASS_SPP: u32 = 4;

/// The share of the budget kept free when a pass is planned: a pass's time is predicted
/// from the last pass's speed, and lavapipe's varies by a few per cent from pass to pass
/// (the default 512² preview overran its 1 s by up to 7 % with no margin).
const PLAN_MARGIN: f64 = 0.03;

/// The accumulated image and what was reached.
#[derive(Debug, Clone)]
pub struct Converged {
    pub pixels: Vec<[f32; 4]>,
    pub samples_per_pixel: u32,
    /// RMS noise estimate in 8-bit sRGB levels; `None` after a single pass.
    pub noise_srgb8: Option<f64>,
    pub passes: u32,
}

/// Running sums over the passes.
struct Accumulator {
    sum: Vec<[f64; 3]>,
    sum_sq: Vec<[f64; 3]>,
    samples: u32,
    passes: u32,
}

impl Accumulator {
    fn new(pixels: usize) -> Accumulator {
        Accumulator {
            sum: vec![[0.0; 3]; pixels],
            sum_sq: vec![[0.0; 3]; pixels],
            samples: 0,
            passes: 0,
        }
    }

    /// Adds a pass of `n` samples per pixel whose per-pixel means are `pass`.
    fn add(&mut self, pass: &[[f32; 4]], n: u32) {
        let w = n as f64;
        for ((s, q), p) in self.sum.iter_mut().zip(&mut self.sum_sq).zip(pass) {
            for c in 0..3 {
                let m = p[c] as f64;
                s[c] += w * m;
                q[c] += w * m * m;
            }
        }
        self.samples += n;
        self.passes += 1;
    }

    fn mean(&self) -> Vec<[f32; 4]> {
        let n = self.samples.max(1) as f64;
        self.sum
            .iter()
            .map(|s| [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32, 1.0])
            .collect()
    }

    /// RMS over pixels and channels of 255·(srgb(k(M + SE)) − srgb(kM)), k = 2^ev.
    fn noise_srgb8(&self, exposure_ev: f32) -> Option<f64> {
        if self.passes < 2 {
            return None;
        }
        let n = self.samples as f64;
        let k = exposure_ev.exp2() as f64;
        let mut total = 0.0f64;
        for (s, q) in self.sum.iter().zip(&self.sum_sq) {
            for c in 0..3 {
                let mean = s[c] / n;
                let variance = ((q[c] - n * mean * mean) / (self.passes - 1) as f64).max(0.0);
                let se = (variance / n).sqrt();
                let lo = srgb_encode((k * mean) as f32) as f64;
                let hi = srgb_encode((k * (mean + se)) as f32) as f64;
                total += (255.0 * (hi - lo)).powi(2);
            }
        }
        Some((total / (3 * self.sum.len()) as f64).sqrt())
    }
}

/// What a pass of n samples per pixel takes. A pass has a fixed cost as well as one per
/// sample (at 512² on lavapipe, ~75 ms of a 4-spp pass of 170 ms: per-pixel setup in the
/// shader), so the last pass's speed overestimates a larger pass and underestimates a
/// smaller one. Once two passes of different sizes are known (not counting the first,
/// which also warms the device up), t(n) = a + b·n through them; before that, passes at
/// the last one's speed, and only as large as it or larger (any size after the first).
#[derive(Debug, Default)]
struct PassCost {
    /// (samples per pixel, ms) of the last two passes after the first, or of the first.
    last: Vec<(u32, f64)>,
    /// Only the first pass is known: its time includes the device's warm-up (shader
    /// compilation on GL), so its speed overestimates any later pass, smaller ones too.
    first_only: bool,
}

impl PassCost {
    /// Pass number `pass` (from 1) took `ms` for `spp` samples per pixel.
    fn record(&mut self, pass: u32, spp: u32, ms: f64) {
        // The first pass stands alone until the second replaces it.
        if pass <= 2 {
            self.last.clear();
        }
        self.first_only = pass == 1;
        self.last.push((spp, ms));
        if self.last.len() > 2 {
            self.last.remove(0);
        }
    }

    /// The largest pass that ends within `left_ms`.
    fn affordable(&self, left_ms: f64) -> u32 {
        let Some(&(n, t)) = self.last.last() else {
            return 0;
        };
        let clamp = |x: f64| x.floor().clamp(0.0, u32::MAX as f64) as u32;
        if let [(n1, t1), (n2, t2)] = self.last[..]
            && n1 != n2
        {
            let b = (t2 - t1) / (f64::from(n2) - f64::from(n1));
            let a = t2 - b * f64::from(n2);
            if b > 0.0 && a >= 0.0 {
                return clamp((left_ms - a) / b);
            }
        }
        let by_speed = clamp(left_ms / (t / f64::from(n)).max(1e-6));
        if by_speed >= n || self.first_only {
            by_speed
        } else {
            0
        }
    }
}

/// Sets `scene`'s environment to draw `pass_spp` more samples per pixel after the
/// `done` drawn by earlier passes: both strategies continue their sequences where those
/// passes stopped, and the split of the running total is the one-pass split of that
/// total, so the passes' sample-weighted mean is the one-pass render of the total. A
/// scene without an environment is left as it is.
pub fn continue_sequences(scene: &mut PreparedScene, done: u32, pass_spp: u32) {
    if let Some(env) = scene.env.as_mut() {
        let total = done + pass_spp;
        let (bsdf_done, bsdf_total) = (env.bsdf_share_of(done), env.bsdf_share_of(total));
        env.bsdf_sample_offset = bsdf_done;
        env.light_sample_offset = done - bsdf_done;
        let bsdf = bsdf_total - bsdf_done;
        env.set_samples_per_pixel(pass_spp - bsdf, bsdf);
    }
}

/// Renders `scene` progressively with `render_pass`, which draws the scene it is given
/// (its environment's sample counts and offset set for that pass) and returns linear
/// RGBA. The first pass has 4 samples per pixel and the second at most as many; each
/// later one takes what the noise target still needs, and is only started when, at the
/// last pass's speed, it ends within the budget less [`PLAN_MARGIN`].
pub fn render<E>(
    scene: &PreparedScene,
    settings: Progressive,
    mut render_pass: impl FnMut(&PreparedScene) -> Result<Vec<[f32; 4]>, E>,
) -> Result<Converged, E> {
    let start = Instant::now();
    let mut pass_scene = scene.clone();
    let mut acc = Accumulator::new((scene.width_px * scene.height_px) as usize);
    let max_spp = settings.max_samples_per_pixel.max(2);
    let mut pass_spp = FIRST_PASS_SPP.min(max_spp);
    let mut noise = None;
    let mut cost = PassCost::default();
    loop {
        continue_sequences(&mut pass_scene, acc.samples, pass_spp);
        let pass_start = Instant::now();
        let pixels = render_pass(&pass_scene)?;
        let pass_ms = pass_start.elapsed().as_secs_f64() * 1e3;
        acc.add(&pixels, pass_spp);
        noise = acc.noise_srgb8(scene.exposure_ev).or(noise);
        // What a pass costs beyond its samples: adding it up and estimating the noise.
        let overhead_ms = pass_start.elapsed().as_secs_f64() * 1e3 - pass_ms;
        if noise.is_some_and(|n| n <= settings.target_noise_srgb8) || acc.samples >= max_spp {
            break;
        }
        // The next pass, in pairs (one of each strategy), at most up to the cap:
        // - as many samples as fit in the time left, less the pass's overhead and a
        //   margin (`PassCost`);
        // - no more than the noise target needs: the noise falls as 1/√N, so N(n/t)²
        //   samples in all reach it (10 % over, so that a small pass need not follow);
        //   with no estimate yet (one pass), at most doubling the total. Few large
        //   passes pay the fixed cost fewer times than a doubling sequence.
        cost.record(acc.passes, pass_spp, pass_ms);
        let left_ms = settings.budget_ms * (1.0 - PLAN_MARGIN)
            - start.elapsed().as_secs_f64() * 1e3
            - overhead_ms;
        let affordable = cost.affordable(left_ms);
        let needed = match noise {
            Some(n) => {
                let ratio = n / settings.target_noise_srgb8.max(f64::MIN_POSITIVE);
                (acc.samples as f64 * (1.1 * ratio * ratio - 1.0))
                    .ceil()
                    .clamp(2.0, u32::MAX as f64) as u32
            }
            None => acc.samples,
        };
        let next = affordable.min(needed).min(max_spp - acc.samples) / 2 * 2;
        if next < 2 {
            break;
        }
        pass_spp = next;
    }
    Ok(Converged {
        pixels: acc.mean(),
        samples_per_pixel: acc.samples,
        noise_srgb8: noise,
        passes: acc.passes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::fixtures::sphere_under_the_sky;

    /// Passes continue the sample sequences, so that a progressive render to 64
    /// samples draws the samples of the single-pass render of 64: with an even split it
    /// is that render (to rounding); with another split the per-pass MIS weights differ
    /// slightly, and it agrees to within a few per cent.
    #[test]
    fn passes_add_up_to_the_single_pass_render() {
        let mut scene = sphere_under_the_sky(24);
        assert!(scene.env.as_ref().expect("env").progressive.is_some());
        let settings = Progressive {
            target_noise_srgb8: 0.0,
            budget_ms: f64::INFINITY,
            max_samples_per_pixel: 64,
        };
        for (fraction, tolerance) in [(0.5f32, 1e-4f32), (0.3, 0.05)] {
            scene.env.as_mut().expect("env").bsdf_fraction = fraction;
            let mut passes = Vec::new();
            let mut bsdf_total = 0;
            let done = render(&scene, settings, |s| {
                let env = s.env.as_ref().expect("env");
                passes.push(env.samples_per_pixel());
                assert_eq!(env.bsdf_sample_offset, bsdf_total, "BSDF samples continue");
                bsdf_total += env.bsdf_samples_per_pixel;
                Ok::<_, ()>(crate::cpu::render(s))
            })
            .expect("render");
            // No time limit and a target of 0: the second pass waits for a noise
            // estimate, the third takes the rest.
            assert_eq!(passes, [4, 4, 56]);
            assert_eq!((done.samples_per_pixel, done.passes), (64, 3));
            assert!(done.noise_srgb8.is_some_and(|n| n > 0.0));
            let mut single = scene.clone();
            let env = single.env.as_mut().expect("env");
            let bsdf = env.bsdf_share_of(64);
            assert_eq!(
                bsdf, bsdf_total,
                "the passes drew the single pass's BSDF samples"
            );
            env.set_samples_per_pixel(64 - bsdf, bsdf);
            let reference = crate::cpu::render(&single);
            let (mut diff, mut sum) = (0.0f32, 0.0f32);
            for (a, b) in done.pixels.iter().zip(&reference) {
                for c in 0..3 {
                    if fraction == 0.5 {
                        assert!(
                            (a[c] - b[c]).abs() <= 1e-4 * b[c].abs().max(1e-2),
                            "{a:?} vs {b:?}"
                        );
                    }
                    diff += (a[c] - b[c]).abs();
                    sum += b[c].abs();
                }
            }
            assert!(
                diff <= tolerance * sum,
                "fraction {fraction}: {diff} of {sum}"
            );
        }
    }

    /// A loose target stops after the two passes the estimate needs; a spent budget
    /// stops after the first.
    #[test]
    fn rendering_stops_at_the_noise_target_or_the_budget() {
        let scene = sphere_under_the_sky(16);
        let cpu = |s: &PreparedScene| Ok::<_, ()>(crate::cpu::render(s));
        let loose = Progressive {
            target_noise_srgb8: 1e9,
            budget_ms: f64::INFINITY,
            max_samples_per_pixel: 1024,
        };
        let done = render(&scene, loose, cpu).expect("render");
        assert_eq!((done.samples_per_pixel, done.passes), (8, 2));
        let spent = Progressive {
            target_noise_srgb8: 0.0,
            budget_ms: 0.0,
            max_samples_per_pixel: 1024,
        };
        let done = render(&scene, spent, cpu).expect("render");
        assert_eq!(
            (done.samples_per_pixel, done.passes, done.noise_srgb8),
            (4, 1, None)
        );
    }

    /// After the two passes the estimate needs, the next pass takes the samples that
    /// the noise target calls for, N(n/t)² in all (10 % over), in one pass rather than a
    /// doubling sequence. Passes here are Monte Carlo-like: a pass of n samples is off
    /// the mean by ±0.1/√n, alternately.
    #[test]
    fn a_pass_is_sized_by_the_noise_target() {
        let scene = sphere_under_the_sky(16);
        let mut sign = 1.0f32;
        let mut mc_pass = |s: &PreparedScene| {
            let n = s.env.as_ref().expect("env").samples_per_pixel() as f32;
            let v = 0.5 + sign * 0.1 / n.sqrt();
            sign = -sign;
            Ok::<_, ()>(vec![[v, v, v, 1.0]; 256])
        };
        let mut first_two = Accumulator::new(256);
        first_two.add(&[[0.55f32, 0.55, 0.55, 1.0]; 256], 4);
        first_two.add(&[[0.45f32, 0.45, 0.45, 1.0]; 256], 4);
        let after_two = first_two.noise_srgb8(0.0).expect("two passes");
        let settings = Progressive {
            target_noise_srgb8: after_two / 2.0,
            budget_ms: f64::INFINITY,
            max_samples_per_pixel: 1024,
        };
        let done = render(&scene, settings, &mut mc_pass).expect("render");
        // 8·(1.1·2² − 1) = 27.2: 28 more samples, 36 in all.
        assert_eq!(done.samples_per_pixel, 36, "{done:?}");
        assert_eq!(done.passes, 3);
    }

    /// A pass of fixed cost 75 ms plus 25 ms per sample: after the first pass (slow,
    /// warming up) and one more, only passes at least as large as the last are planned;
    /// with two sizes known, the line through them plans smaller ones too.
    #[test]
    fn a_pass_is_planned_by_its_fixed_and_per_sample_cost() {
        let t = |n: u32| 75.0 + 25.0 * f64::from(n);
        let mut cost = PassCost::default();
        cost.record(1, 4, 400.0);
        assert_eq!(
            cost.affordable(250.0),
            2,
            "after the first, smaller passes too"
        );
        assert_eq!(
            cost.affordable(1000.0),
            10,
            "the first pass's speed: 100 ms/spp"
        );
        cost.record(2, 4, t(4));
        assert_eq!(cost.affordable(t(4) * 2.0), 8, "linear in the last pass");
        assert_eq!(
            cost.affordable(t(4) * 0.9),
            0,
            "smaller than the last: not planned"
        );
        cost.record(3, 8, t(8));
        assert_eq!(cost.affordable(t(2)), 2, "the line through both");
        assert_eq!(cost.affordable(t(30)), 30);
        assert_eq!(cost.affordable(50.0), 0);
    }

    /// Passes of a known noise: pixel value 1/2 ± δ, δ alternating by pass. The mean
    /// is ½ and the estimate shrinks as samples accumulate.
    #[test]
    fn the_noise_estimate_follows_the_spread_of_the_passes() {
        let mut acc = Accumulator::new(4);
        assert_eq!(acc.noise_srgb8(0.0), None);
        let pass = |v: f32| vec![[v, v, v, 1.0]; 4];
        acc.add(&pass(0.45), 4);
        acc.add(&pass(0.55), 4);
        let first = acc.noise_srgb8(0.0).expect("two passes");
        assert!(first > 1.0, "{first}");
        for k in 0..30 {
            acc.add(&pass(if k % 2 == 0 { 0.45 } else { 0.55 }), 4);
        }
        let later = acc.noise_srgb8(0.0).expect("noise");
        assert!(later < first / 3.0, "{later} vs {first}");
        assert!((acc.mean()[0][0] - 0.5).abs() < 0.01);
        // Identical passes: no noise.
        let mut flat = Accumulator::new(2);
        flat.add(&pass(0.3)[..2], 8);
        flat.add(&pass(0.3)[..2], 8);
        assert!(flat.noise_srgb8(0.0).expect("noise") < 1e-9);
    }
}
