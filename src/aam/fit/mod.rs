//! Fitting the AAM to frames without landmarks: the AAM search of paper
//! section 6.1 ("the trained AAM was then used to match to each frame in the
//! sequence, using the result from the previous frame to initialise the
//! search").
//!
//! **Algorithm: project-out inverse compositional fitting** (Matthews &
//! Baker 2004, "Active Appearance Models Revisited", IJCV 60(2), sections 4
//! and 5; the piecewise-affine composition of their section 4.1.3). The shape
//! is `s = N(s₀ + Σ pᵢ sᵢ; q)`: the mean shape `s₀` of the texture reference
//! frame, orthonormal shape modes `sᵢ`, and a similarity `N` with the four
//! orthonormalised global-shape vectors `s*₁…s*₄` (`s₀`, `s₀` rotated by 90°,
//! unit x and y translations). With `A₀` the mean texture and `A₁…A_m` an
//! orthonormal basis of the texture variation,
//!
//! - the steepest-descent images `SDⱼ = ∇A₀ · ∂W/∂pⱼ` (evaluated at the
//!   identity warp, `∂W/∂pⱼ(x) = Σ_k λ_k(x) sⱼ[v_k]` over the vertices of the
//!   texel's triangle) are projected out of `span(1, A₀, A₁…A_m)`;
//! - `H = Σ SDᵀ SD` and `R = H⁻¹ SDᵀ` (Cholesky) are precomputed;
//! - each iteration samples the frame under the current mesh, normalises it
//!   photometrically as at build time ([`super::texture`]), forms the error
//!   `e = g − A₀` and takes `Δp = R e`;
//! - the warp update `W(x; p) ← W(x; p) ∘ W(x; Δp)⁻¹` moves each vertex of
//!   `s₀ − Σ Δpⱼ sⱼ` through the current mesh's affine map of every
//!   triangle holding that vertex and averages the results; the new mesh is
//!   projected back onto the model (Procrustes for `q`, then
//!   `p = Sᵀ(aligned − s₀)`, each `pᵢ` clamped to ±3 standard deviations).
//!
//! The shape modes are the eigenvectors of the model's shape covariance
//! `Q_sᵀ Λ Q_s` (eq. 1: `x = x₀ + Q_s c`, `Var cᵢ = λᵢ`), and the texture
//! basis is `Q_g` orthonormalised, so the model file needs no extra
//! matrices. The matching error is the mean square of the projected-out
//! residual `‖e − A(Aᵀe)‖² / D` at the finest level: the part of the frame's
//! normalised texture the model cannot explain (units of the texture's
//! variance, so 0.01 is 1 % of it).
//!
//! **Pyramid.** [`SearchOptions::levels`] levels: level `l` halves the image
//! `l` times (2×2 box averaging) and uses a reference frame of half the size
//! per level, whose template and texture basis are the finest ones sampled
//! through the same 2×2 box. The search runs from the coarsest level to the
//! finest, each level starting from the previous level's result.
//!
//! **Never worse than the start.** Each frame's result is compared, by
//! matching error, with its starting points (the previous frame's result,
//! projected onto the model); when the search ended worse than where it
//! began (it diverged), the start is kept. A search can then lag behind a
//! fast movement for a frame, but a diverged result never replaces a better
//! start.
//!
//! **Lost track.** A frame whose error exceeds [`SearchOptions::lost_factor`]
//! times the running median `m` of the last [`RECENT`] good frames' errors,
//! and `m` plus [`SearchOptions::lost_margin`] (the threshold's minimum), is a
//! *jump*. The running median starts from the error of the annotated frame
//! a run starts from, so the first frame after an annotated frame is checked
//! like every other. After a jump the search is repeated from the last good
//! pose with the mean shape, and from that pose shifted by ±10 %, ±25 % and
//! ±50 % of the face width in x and y, keeping the best; the frame is
//! flagged *restarted*. If even the best is above the threshold the frame is
//! *lost*: its (best) result is kept but flagged, it does not enter the
//! running median, and the next frame starts from the last good frame's
//! result.
//!
//! **Order and anchors.** Annotated frames (anchors) keep their annotated
//! points and reset the search. Tracking runs forward from each anchor to
//! the next one, and backward from the first anchor to frame 0; the segments
//! between anchors are independent and run in parallel. With no anchor the
//! search starts at frame 0 from the initial points given.
//!
//! Accuracy and speed on the actor (`jphmm bench fit`, `jphmm aam
//! bootstrap --oracle`): docs/aam.md, "Tracking a video".

mod bench;
mod level;
mod search;
mod track;
mod vector;

pub use bench::{bench, cpu_seconds, BenchOptions, BenchReport};

use super::Aam;
use crate::error::{Error, Result};
use crate::video::Landmarks;
use level::Level;

/// Number of recent good frames whose median error sets the lost-track threshold.
pub(crate) const RECENT: usize = 25;

/// Options of the AAM search ([`Fitter`]). `levels` is also `jphmm aam
/// fit`'s flag `--levels` (its first paragraph the `--help` line); the
/// others are not flags and keep their defaults there.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SearchOptions {
    /// Pyramid levels.
    ///
    /// 1 = full resolution only.
    #[arg(long, default_value_t = 2, long_help = None)]
    pub levels: usize,
    /// Iterations per level at most.
    #[arg(skip = SearchOptions::default().max_iterations)]
    pub max_iterations: usize,
    /// Convergence: largest vertex move (pixels of the level's image) below which the search stops.
    #[arg(skip = SearchOptions::default().tolerance)]
    pub tolerance: f64,
    /// An error above this many times the recent median is a jump (lost track).
    #[arg(skip = SearchOptions::default().lost_factor)]
    pub lost_factor: f64,
    /// A jump must also exceed the recent median by this much (texture variance units).
    #[arg(skip = SearchOptions::default().lost_margin)]
    pub lost_margin: f64,
    /// Shape parameters are clamped to ± this many standard deviations.
    #[arg(skip = SearchOptions::default().shape_limit)]
    pub shape_limit: f64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            levels: 2,
            max_iterations: 20,
            tolerance: 0.02,
            lost_factor: 4.0,
            lost_margin: 0.1,
            shape_limit: 3.0,
        }
    }
}

/// The result of fitting one frame.
#[derive(Debug, Clone)]
pub struct FrameFit {
    /// Fitted landmarks (frame pixel coordinates).
    pub landmarks: Landmarks,
    /// Mean square matching error (see the module docs).
    pub error: f64,
    /// The search converged (the last level's update fell below the tolerance).
    pub converged: bool,
    /// The error jumped on this frame and the search was restarted (see the module docs).
    pub restarted: bool,
    /// The track was lost on this frame: even the restarts stayed above the threshold.
    pub lost: bool,
    /// The frame's points were given (annotated), not fitted.
    pub annotated: bool,
}

/// A whole video fitted.
#[derive(Debug, Clone)]
pub struct VideoFit {
    /// One result per frame.
    pub frames: Vec<FrameFit>,
}

impl VideoFit {
    /// Number of lost frames.
    pub fn lost(&self) -> usize {
        self.frames.iter().filter(|f| f.lost).count()
    }
    /// Number of frames whose search was restarted after an error jump.
    pub fn restarted(&self) -> usize {
        self.frames.iter().filter(|f| f.restarted).count()
    }
    /// The fitted landmarks of every frame.
    pub fn landmarks(&self) -> Vec<Landmarks> {
        self.frames.iter().map(|f| f.landmarks.clone()).collect()
    }
    /// Writes `frame,error,converged,lost,annotated,restarted` (one row per
    /// frame) atomically.
    pub fn write_errors_csv(&self, path: &std::path::Path) -> Result<()> {
        crate::io::write_atomic(path, |w| {
            writeln!(w, "frame,error,converged,lost,annotated,restarted")?;
            for (i, f) in self.frames.iter().enumerate() {
                writeln!(
                    w,
                    "{i},{:.8},{},{},{},{}",
                    f.error, f.converged as u8, f.lost as u8, f.annotated as u8, f.restarted as u8
                )?;
            }
            Ok(())
        })
    }
}

/// Writes a landmark CSV `frame,x0,y0,…` (0-based pixel coordinates) atomically.
pub fn write_landmarks_csv(path: &std::path::Path, lms: &[Landmarks]) -> Result<()> {
    let np = lms.first().map_or(0, |l| l.len());
    crate::io::write_atomic(path, |w| {
        write!(w, "frame")?;
        for k in 0..np {
            write!(w, ",x{k},y{k}")?;
        }
        writeln!(w)?;
        for (i, l) in lms.iter().enumerate() {
            write!(w, "{i}")?;
            for p in l {
                write!(w, ",{:.3},{:.3}", p[0], p[1])?;
            }
            writeln!(w)?;
        }
        Ok(())
    })
}

/// The fitter: an AAM with its search precomputed for every pyramid level.
#[derive(Debug, Clone)]
pub struct Fitter {
    levels: Vec<Level>,
    n_points: usize,
    opts: SearchOptions,
}

impl Fitter {
    /// Precomputes the search for `aam` (see the module docs): the shape
    /// modes in the reference frame's grid units, then each pyramid level's
    /// template, appearance basis, warp directions and update matrix, down
    /// to the first level too small to search (fewer than 20 texels).
    pub fn new(aam: &Aam, opts: &SearchOptions) -> Result<Fitter> {
        if opts.levels == 0 || opts.levels > 4 {
            return Err(Error::invalid(format!(
                "pyramid levels must be 1 to 4, got {}",
                opts.levels
            )));
        }
        let shape_vecs = level::shape_basis(aam);
        let mut levels = Vec::new();
        for l in 0..opts.levels {
            match Level::build(aam, l, &shape_vecs)? {
                Some(lv) => levels.push(lv),
                None => break,
            }
        }
        Ok(Fitter {
            levels,
            n_points: aam.n_points,
            opts: opts.clone(),
        })
    }

    /// Number of pyramid levels actually used.
    pub(crate) fn n_levels(&self) -> usize {
        self.levels.len()
    }

    /// Number of shape modes at the finest level.
    pub(crate) fn n_shape_modes(&self) -> usize {
        self.levels[0].modes.len()
    }
}

/// Point-to-point error of `fit` against `truth` as a fraction of the
/// inter-ocular distance (outer eye corners 36 and 45 of the iBUG 68-point
/// layout, as in the 300-W benchmark): the mean over points of
/// `‖fitᵢ − truthᵢ‖ / ‖truth₃₆ − truth₄₅‖`.
pub fn point_error(fit: &[[f64; 2]], truth: &[[f64; 2]]) -> f64 {
    let iod = if truth.len() == 68 {
        ((truth[36][0] - truth[45][0]).powi(2) + (truth[36][1] - truth[45][1]).powi(2)).sqrt()
    } else {
        // Other layouts: the diagonal of the points' bounding box.
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in truth {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        ((x1 - x0).powi(2) + (y1 - y0).powi(2)).sqrt()
    };
    let s: f64 = fit
        .iter()
        .zip(truth)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .sum();
    s / fit.len().max(1) as f64 / iod.max(1e-9)
}
