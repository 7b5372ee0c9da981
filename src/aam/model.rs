//! Building the appearance model (paper section 4, eq. 1).
//!
//! 1. **Frames.** `frames` build frames spread evenly over the video (the
//!    paper's hand-marked frames): frame `⌊(2i+1)·N / 2K⌋` for `i < K`. Up to
//!    `held_out` other frames, also spread evenly, are kept aside to measure
//!    the reconstruction PSNR.
//! 2. **Shapes.** Generalised Procrustes analysis ([`super::procrustes`])
//!    gives the mean shape `x̄` (centred, unit norm), every frame's aligned
//!    shape `x_i` and its pose. Shape PCA: `x ≈ x̄ + P_s b_s`.
//! 3. **Reference frame.** The mean shape scaled to the texture width (by
//!    default the natural face width in the video, at most
//!    [`AUTO_MAX_TEXTURE_WIDTH`] pixels) and Delaunay-triangulated
//!    ([`super::triangulation`]); textures are sampled into it by the
//!    piecewise-affine warp ([`super::warp`]) and photometrically normalised
//!    ([`super::texture`]).
//! 4. **Texture PCA** `g ≈ ḡ + P_g b_g`, via the eigen-decomposition of the
//!    K × K Gram matrix (the texture has tens of thousands of dimensions).
//! 5. **Combined PCA** of `b = (r·b_s, b_g)`, `r² = Σλ_g / Σλ_s` (the total
//!    variances of the texture and shape data): `b ≈ b̄ + Q c`, keeping the
//!    fewest modes that retain `variance` of the total. The shape and texture
//!    PCAs keep `sub_variance` (default `1 − (1 − variance)/4`, i.e. 99.5 % for
//!    98 %), so that most of the truncation happens in the combined model.
//! 6. **Eq. 1**: `x = x₀ + Q_s c`, `g = g₀ + Q_g c` with
//!    `Q_s = P_s Q_{c,s} / r`, `Q_g = P_g Q_{c,g}`, `x₀ = x̄ + P_s b̄_s / r`,
//!    `g₀ = ḡ + P_g b̄_g`. Because `Q` has orthonormal columns, projection
//!    is `c = r² Q_sᵀ (x − x₀) + Q_gᵀ (g − g₀)` (see [`super::project`]).

use super::procrustes::{self, Similarity};
use super::texture;
use super::triangulation::delaunay;
use super::warp::RefFrame;
use super::{Aam, PoseScaling, Progress};
use crate::error::{Error, Result};
use crate::linalg::{modes_for_fraction, Pca};
use crate::video::VideoSource;
use nalgebra::{DMatrix, DMatrixView, SymmetricEigen};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Largest automatic texture reference width (pixels). Wider faces are
/// sampled at this width, which keeps rendering fast (the texture matrix has
/// 3 × texels × modes entries).
pub(crate) const AUTO_MAX_TEXTURE_WIDTH: f64 = 110.0;

/// Options of [`Aam::build`]; also `jphmm aam build`'s flags (each field's
/// first paragraph is its `--help` line).
#[derive(Debug, Clone, PartialEq, serde::Serialize, clap::Args)]
pub struct BuildOptions {
    /// Number of build frames, spread over the video.
    #[arg(long, default_value_t = 1000)]
    pub frames: usize,
    /// Fraction of the combined variance to retain.
    #[arg(long, default_value_t = 0.98)]
    pub variance: f64,
    /// Fraction kept by the shape and texture PCAs; `None`: `1 − (1 − variance)/4`.
    #[arg(skip)]
    pub sub_variance: Option<f64>,
    /// Texture reference width in pixels (default: natural face width, at most 110).
    ///
    /// `None`: the natural face width, at most [`AUTO_MAX_TEXTURE_WIDTH`].
    #[arg(long, long_help = None)]
    pub texture_width: Option<u32>,
    /// Held-out frames used to measure the reconstruction PSNR.
    #[arg(long, default_value_t = 50)]
    pub held_out: usize,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            frames: 1000,
            variance: 0.98,
            sub_variance: None,
            texture_width: None,
            held_out: 50,
        }
    }
}

impl BuildOptions {
    /// The fraction the shape and texture PCAs keep: `sub_variance`, or
    /// (`None`) `1 − (1 − variance)/4`.
    pub fn sub_variance(&self) -> f64 {
        self.sub_variance
            .unwrap_or(1.0 - (1.0 - self.variance) / 4.0)
    }

    /// At least 2 build frames and a variance fraction in (0, 1]; the error
    /// names the flag and the `[aam]` key.
    pub fn check(&self) -> std::result::Result<(), crate::error::OptionError> {
        use crate::error::OptionError;
        if self.frames < 2 {
            return Err(OptionError::keyed(
                "frames",
                "aam.frames",
                "needs at least 2 frames",
            ));
        }
        let v = self.variance;
        if !(v.is_finite() && v > 0.0 && v <= 1.0) {
            return Err(OptionError::keyed(
                "variance",
                "aam.variance",
                format!("{v} must be a fraction in (0, 1]"),
            ));
        }
        Ok(())
    }

    /// Total progress units [`Aam::build`] reports for `video`.
    pub fn work(&self, video: &dyn VideoSource) -> u64 {
        let n = video.len();
        let k = self.frames.min(n);
        (k + self.held_out.min(n - k)) as u64
    }
}

/// Variances of the three PCAs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelStats {
    /// Retained shape-mode variances (descending).
    pub shape_variances: Vec<f64>,
    /// Total shape variance (all modes).
    pub shape_total: f64,
    /// Retained texture-mode variances.
    pub texture_variances: Vec<f64>,
    /// Total texture variance.
    pub texture_total: f64,
    /// Retained combined (appearance) mode variances.
    pub combined_variances: Vec<f64>,
    /// Total variance of the combined data `(r·b_s, b_g)`.
    pub combined_total: f64,
}

/// What [`Aam::build`] measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    /// Number of appearance modes M.
    pub modes: usize,
    /// Fraction of the combined variance retained.
    pub variance_retained: f64,
    /// Shape modes kept.
    pub shape_modes: usize,
    /// Texture modes kept.
    pub texture_modes: usize,
    /// PSNR (dB) of render(project(frame)) against the frame, over the face
    /// (pixels inside the triangulated landmarks), on held-out frames; `None`
    /// if every frame was used to build.
    pub reconstruction_psnr_db: Option<f64>,
    /// The same over the whole image (background included).
    pub reconstruction_psnr_full_db: Option<f64>,
    /// Face PSNR on (up to 50) build frames, for comparison.
    pub train_psnr_db: f64,
    /// Build frames used.
    pub build_frames: usize,
    /// Held-out frames measured.
    pub held_out_frames: usize,
    /// Texels of the reference frame.
    pub texels: usize,
    /// Reference frame size (width, height).
    pub reference_size: (usize, usize),
    /// Shape weight r.
    pub shape_weight: f64,
    /// Generalised Procrustes iterations.
    pub gpa_iterations: usize,
    /// Wall-clock build time (s), PSNR measurement excluded.
    pub build_seconds: f64,
}

fn spread(n: usize, k: usize) -> Vec<usize> {
    (0..k).map(|i| ((2 * i + 1) * n) / (2 * k)).collect()
}

fn load_shape(video: &dyn VideoSource, i: usize, np: usize) -> Result<Vec<[f64; 2]>> {
    let l = video.landmarks(i)?;
    if l.len() != np {
        return Err(Error::invalid(format!(
            "{}: frame {i} has {} landmarks, expected {np}",
            video.describe(),
            l.len()
        )));
    }
    if l.iter().any(|p| !p[0].is_finite() || !p[1].is_finite()) {
        return Err(Error::invalid(format!(
            "{}: frame {i} has non-finite landmarks",
            video.describe()
        )));
    }
    Ok(l)
}

/// Mean colour (sum, count) of the pixels outside the landmarks' bounding box
/// (grown by 2 pixels); the border pixels if the box covers the whole image.
fn background_sum(img: &image::RgbImage, shape: &[[f64; 2]]) -> ([f64; 3], u64) {
    let (w, h) = img.dimensions();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in shape {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let (x0, y0, x1, y1) = (x0 - 2.0, y0 - 2.0, x1 + 2.0, y1 + 2.0);
    let mut s = [0.0; 3];
    let mut n = 0u64;
    for (x, y, p) in img.enumerate_pixels() {
        let (fx, fy) = (x as f64, y as f64);
        if fx < x0 || fx > x1 || fy < y0 || fy > y1 {
            for c in 0..3 {
                s[c] += p[c] as f64;
            }
            n += 1;
        }
    }
    if n == 0 {
        for (x, y, p) in img.enumerate_pixels() {
            if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
                for c in 0..3 {
                    s[c] += p[c] as f64;
                }
                n += 1;
            }
        }
    }
    (s, n)
}

/// Raw pose numbers `(tx, ty, ln s, θ, α, ln β)`.
pub(crate) fn raw_pose(p: &Similarity, alpha: f64, beta: f64) -> [f64; 6] {
    [p.tx, p.ty, p.scale.ln(), p.theta, alpha, beta.ln()]
}

impl Aam {
    /// Builds a model from `video` (see the module docs for the steps).
    /// `progress` receives one unit per frame sampled (build and held-out).
    pub fn build(
        video: &dyn VideoSource,
        opts: &BuildOptions,
        progress: Progress,
    ) -> Result<(Aam, BuildReport)> {
        let t0 = Instant::now();
        let sub = check_options(video, opts)?;
        let n = video.len();
        let np = video.n_points();
        let (iw, ih) = video.size();
        // 1. frames
        let k = opts.frames.min(n);
        let (build_idx, held_idx) = choose_frames(n, k, opts.held_out);

        // 2. shapes and GPA
        let shapes: Vec<Vec<[f64; 2]>> = build_idx
            .par_iter()
            .map(|&i| load_shape(video, i, np))
            .collect::<Result<_>>()?;
        let gpa = procrustes::gpa(&shapes, 100, 1e-10);

        // 3. reference frame, and the textures of the build frames
        let frame = reference_frame(video, &gpa, opts.texture_width)?;
        let (mut xdata, per_frame) = sample_textures(video, &frame, &build_idx, &shapes, progress)?;
        let d = 3 * frame.n_texels();

        // 4. texture PCA through the Gram matrix
        let tex = TexturePca::fit(&mut xdata, d, k, sub);
        let mt = tex.modes();

        // shape PCA
        let sdata = DMatrix::from_fn(k, 2 * np, |i, j| gpa.aligned[i][j / 2][j % 2]);
        let spca = Pca::fit(&sdata, sub, None);
        let ms = spca.n_modes();
        let r = if spca.total_variance > 0.0 {
            (tex.total / spca.total_variance).sqrt()
        } else {
            1.0
        };

        // 5. combined PCA
        let bs: Vec<Vec<f64>> = (0..k)
            .map(|i| spca.project(&sdata.row(i).iter().copied().collect::<Vec<_>>()))
            .collect();
        let cdata = DMatrix::from_fn(k, ms + mt, |i, j| {
            if j < ms {
                r * bs[i][j]
            } else {
                tex.scores[(i, j - ms)]
            }
        });
        let cpca = Pca::fit(&cdata, opts.variance, None);
        let m = cpca.n_modes();

        // 6. eq. 1 matrices
        let (shape_mean, shape_modes) = shape_matrices(&spca, &cpca, r, np);
        let (texture_mean, texture_modes) = texture_matrices(&xdata, d, &tex, &cpca, ms);
        drop(xdata);

        let pose = pose_scaling(&gpa, &per_frame, &cpca, tex.denom);
        let background = mean_background(&per_frame);
        let stats = ModelStats {
            shape_variances: spca.variances.clone(),
            shape_total: spca.total_variance,
            texture_variances: tex.variances[..mt].to_vec(),
            texture_total: tex.total,
            combined_variances: cpca.variances.clone(),
            combined_total: cpca.total_variance,
        };
        let mut aam = Aam {
            id: String::new(),
            image_size: (iw, ih),
            n_points: np,
            frame,
            texture_mean_f32: texture_mean.iter().map(|&v| v as f32).collect(),
            texture_modes_f32: texture_modes.iter().map(|&v| v as f32).collect(),
            shape_mean,
            shape_modes,
            r,
            texture_mean,
            texture_modes,
            pose,
            background,
            stats,
            meta: serde_json::json!({
                "source": video.describe(),
                "source_frames": n,
                "fps": video.fps(),
                "build_frames": k,
                "variance": opts.variance,
                "sub_variance": sub,
            })
            .to_string(),
        };
        aam.id = super::format::compute_id(&aam);
        let build_seconds = t0.elapsed().as_secs_f64();

        // reconstruction quality
        let held = reconstruction_error(&aam, video, &held_idx, progress)?;
        let train_idx: Vec<usize> = spread(k, k.min(50))
            .into_iter()
            .map(|j| build_idx[j])
            .collect();
        let train = reconstruction_error(&aam, video, &train_idx, &|_| {})?;
        let report = BuildReport {
            modes: m,
            variance_retained: cpca.variance_retained(),
            shape_modes: ms,
            texture_modes: mt,
            reconstruction_psnr_db: (!held_idx.is_empty()).then(|| texture::psnr_db(held.0)),
            reconstruction_psnr_full_db: (!held_idx.is_empty()).then(|| texture::psnr_db(held.1)),
            train_psnr_db: texture::psnr_db(train.0),
            build_frames: k,
            held_out_frames: held_idx.len(),
            texels: aam.n_texels(),
            reference_size: aam.reference_size(),
            shape_weight: r,
            gpa_iterations: gpa.iterations,
            build_seconds,
        };
        Ok((aam, report))
    }
}

/// Checks the options and the video's size; returns the sub-model variance.
fn check_options(video: &dyn VideoSource, opts: &BuildOptions) -> Result<f64> {
    opts.check()?;
    let sub = opts.sub_variance();
    if !(sub > 0.0 && sub <= 1.0) {
        return Err(Error::invalid(format!(
            "sub-model variance must be in (0, 1], got {sub}"
        )));
    }
    let n = video.len();
    if n < 2 {
        return Err(Error::invalid(format!(
            "{}: has {n} frame(s); building an AAM needs at least 2",
            video.describe()
        )));
    }
    let np = video.n_points();
    if np < 3 {
        return Err(Error::invalid(format!(
            "{}: {np} landmarks per frame; at least 3 needed",
            video.describe()
        )));
    }
    Ok(sub)
}

/// Step 1: `k` build frames spread over the `n`, and up to `held_out` of the
/// others, also spread, for the reconstruction PSNR.
fn choose_frames(n: usize, k: usize, held_out: usize) -> (Vec<usize>, Vec<usize>) {
    let build_idx = spread(n, k);
    let mut in_build = vec![false; n];
    for &i in &build_idx {
        in_build[i] = true;
    }
    let rest: Vec<usize> = (0..n).filter(|&i| !in_build[i]).collect();
    let h = held_out.min(rest.len());
    let held_idx = spread(rest.len(), h).into_iter().map(|j| rest[j]).collect();
    (build_idx, held_idx)
}

/// Step 3: the mean shape scaled to the texture width (`texture_width`, or
/// the natural face width at the median scale, at most
/// [`AUTO_MAX_TEXTURE_WIDTH`]), with a 2-pixel margin, triangulated.
fn reference_frame(
    video: &dyn VideoSource,
    gpa: &procrustes::Gpa,
    texture_width: Option<u32>,
) -> Result<RefFrame> {
    let mut scales: Vec<f64> = gpa.poses.iter().map(|p| p.scale).collect();
    scales.sort_by(|a, b| a.total_cmp(b));
    let median_scale = scales[scales.len() / 2];
    let (mut minx, mut miny, mut maxx, mut maxy) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &gpa.mean {
        minx = minx.min(p[0]);
        miny = miny.min(p[1]);
        maxx = maxx.max(p[0]);
        maxy = maxy.max(p[1]);
    }
    let natural = (maxx - minx) * median_scale;
    let width = match texture_width {
        Some(w) => w as f64,
        None => natural.min(AUTO_MAX_TEXTURE_WIDTH),
    }
    .max(8.0);
    let sc = width / (maxx - minx);
    let margin = 2.0;
    let ref_shape: Vec<[f64; 2]> = gpa
        .mean
        .iter()
        .map(|p| [(p[0] - minx) * sc + margin, (p[1] - miny) * sc + margin])
        .collect();
    let gw = ((maxx - minx) * sc + 2.0 * margin).ceil() as usize + 1;
    let gh = ((maxy - miny) * sc + 2.0 * margin).ceil() as usize + 1;
    let tris = delaunay(&ref_shape).map_err(|e| {
        Error::invalid(format!(
            "{}: triangulating the mean shape: {e}",
            video.describe()
        ))
    })?;
    Ok(RefFrame::new(ref_shape, tris, gw, gh))
}

/// Per build frame: the photometric normalisation `(α, β)` and the
/// background colour sum and pixel count.
type FrameSample = (f64, f64, [f64; 3], u64);

/// The normalised textures of the build frames, one column each (D × K,
/// column-major), and what each frame's sampling measured.
fn sample_textures(
    video: &dyn VideoSource,
    frame: &RefFrame,
    build_idx: &[usize],
    shapes: &[Vec<[f64; 2]>],
    progress: Progress,
) -> Result<(Vec<f64>, Vec<FrameSample>)> {
    let (iw, ih) = video.size();
    let d = 3 * frame.n_texels();
    let mut xdata = vec![0.0; d * build_idx.len()];
    let per_frame: Vec<FrameSample> = xdata
        .par_chunks_mut(d)
        .enumerate()
        .map(|(j, col)| {
            let i = build_idx[j];
            let img = video.image(i)?;
            if img.dimensions() != (iw, ih) {
                return Err(Error::invalid(format!(
                    "{}: frame {i} is {}×{}, expected {iw}×{ih}",
                    video.describe(),
                    img.width(),
                    img.height()
                )));
            }
            frame.sample(&img, &shapes[j], col);
            let (a, b) = texture::normalise(col);
            let (s, c) = background_sum(&img, &shapes[j]);
            progress(1);
            Ok((a, b, s, c))
        })
        .collect::<Result<_>>()?;
    Ok((xdata, per_frame))
}

/// Step 4: the texture PCA, through the eigen-decomposition of the K × K Gram
/// matrix of the centred textures.
struct TexturePca {
    /// Mean texture ḡ.
    mean: Vec<f64>,
    /// The Gram matrix's eigen-decomposition.
    eig: SymmetricEigen<f64, nalgebra::Dyn>,
    /// Eigenvalue indices in descending order.
    order: Vec<usize>,
    /// Mode variances, descending (all K).
    variances: Vec<f64>,
    /// Total variance.
    total: f64,
    /// Singular values `σ_j = √(λ_j (K − 1))` of the retained modes.
    sigma: Vec<f64>,
    /// Scores `b_g` (K × modes): frame i on mode j is `σ_j u_ij`.
    scores: DMatrix<f64>,
    /// `K − 1` (at least 1), the variance denominator.
    denom: f64,
}

impl TexturePca {
    /// Centres the D × K `xdata` in place and fits the PCA, keeping the
    /// fewest modes that retain `sub` of the variance.
    fn fit(xdata: &mut [f64], d: usize, k: usize, sub: f64) -> TexturePca {
        let mut gmean = vec![0.0; d];
        for col in xdata.chunks(d) {
            for (m, v) in gmean.iter_mut().zip(col) {
                *m += v;
            }
        }
        for m in &mut gmean {
            *m /= k as f64;
        }
        xdata.par_chunks_mut(d).for_each(|col| {
            for (v, m) in col.iter_mut().zip(&gmean) {
                *v -= m;
            }
        });
        let gram = gram_matrix(xdata, d, k);
        let denom = (k - 1).max(1) as f64;
        let eig = SymmetricEigen::new(gram);
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let lam: Vec<f64> = order
            .iter()
            .map(|&i| eig.eigenvalues[i].max(0.0) / denom)
            .collect();
        let t_total: f64 = lam.iter().sum();
        let rank = lam
            .iter()
            .take_while(|&&l| l > 1e-12 * lam[0].max(1e-300))
            .count()
            .max(1);
        let mt = modes_for_fraction(&lam, t_total, sub).clamp(1, rank);
        let sigma: Vec<f64> = lam[..mt].iter().map(|l| (l * denom).sqrt()).collect();
        let scores = DMatrix::from_fn(k, mt, |i, j| sigma[j] * eig.eigenvectors[(i, order[j])]);
        TexturePca {
            mean: gmean,
            eig,
            order,
            variances: lam,
            total: t_total,
            sigma,
            scores,
            denom,
        }
    }

    /// Number of retained modes.
    fn modes(&self) -> usize {
        self.sigma.len()
    }
}

/// Step 6, shape: `x₀ = x̄ + P_s b̄_s / r` and the rows of `Q_s = P_s Q_{c,s} / r`.
fn shape_matrices(spca: &Pca, cpca: &Pca, r: f64, np: usize) -> (Vec<f64>, Vec<f64>) {
    let m = cpca.n_modes();
    let mut shape_mean = spca.mean.clone();
    for (j, pj) in spca.components.iter().enumerate() {
        let w = cpca.mean[j] / r;
        for (x, p) in shape_mean.iter_mut().zip(pj) {
            *x += w * p;
        }
    }
    let mut shape_modes = vec![0.0; m * 2 * np];
    for (mi, q) in cpca.components.iter().enumerate() {
        let row = &mut shape_modes[mi * 2 * np..(mi + 1) * 2 * np];
        for (j, pj) in spca.components.iter().enumerate() {
            let w = q[j] / r;
            for (x, p) in row.iter_mut().zip(pj) {
                *x += w * p;
            }
        }
    }
    (shape_mean, shape_modes)
}

/// Step 6, texture: `g₀ = ḡ + P_g b̄_g` and the rows of `Q_g = P_g Q_{c,g}`,
/// from the centred D × K textures `xdata` (`ms` shape modes come first in
/// the combined model).
fn texture_matrices(
    xdata: &[f64],
    d: usize,
    tex: &TexturePca,
    cpca: &Pca,
    ms: usize,
) -> (Vec<f64>, Vec<f64>) {
    let m = cpca.n_modes();
    let k = tex.scores.nrows();
    let mt = tex.modes();
    // P_g = X U Σ⁻¹, so P_g v = X (U Σ⁻¹ v): weights (K × (M+1)), then one product with X.
    let wts = DMatrix::from_fn(k, m + 1, |i, col| {
        let v = |j: usize| {
            if col < m {
                cpca.components[col][ms + j]
            } else {
                cpca.mean[ms + j]
            }
        };
        (0..mt)
            .map(|j| tex.eig.eigenvectors[(i, tex.order[j])] / tex.sigma[j] * v(j))
            .sum::<f64>()
    });
    let xview = DMatrixView::from_slice(xdata, d, k);
    let y = xview * wts; // D × (M+1)
    let mut texture_modes = vec![0.0; m * d];
    for mi in 0..m {
        texture_modes[mi * d..(mi + 1) * d].copy_from_slice(y.column(mi).as_slice());
    }
    let texture_mean: Vec<f64> = tex
        .mean
        .iter()
        .zip(y.column(m).iter())
        .map(|(a, b)| a + b)
        .collect();
    (texture_mean, texture_modes)
}

/// The scaling of the raw pose numbers: their mean and standard deviation
/// over the build frames, and the typical appearance-parameter size `k`.
fn pose_scaling(
    gpa: &procrustes::Gpa,
    per_frame: &[FrameSample],
    cpca: &Pca,
    denom: f64,
) -> PoseScaling {
    let k = per_frame.len();
    let m = cpca.n_modes();
    let raws: Vec<[f64; 6]> = gpa
        .poses
        .iter()
        .zip(per_frame)
        .map(|(p, f)| raw_pose(p, f.0, f.1))
        .collect();
    let mut mean = [0.0; 6];
    let mut sd = [0.0; 6];
    for z in &raws {
        for j in 0..6 {
            mean[j] += z[j] / k as f64;
        }
    }
    for z in &raws {
        for j in 0..6 {
            sd[j] += (z[j] - mean[j]).powi(2) / denom;
        }
    }
    for s in &mut sd {
        *s = s.sqrt().max(1e-9);
    }
    let kscale = (cpca.variances.iter().sum::<f64>() / m as f64)
        .sqrt()
        .max(1e-12);
    PoseScaling {
        mean,
        sd,
        k: kscale,
    }
}

/// The mean background colour over the build frames.
fn mean_background(per_frame: &[FrameSample]) -> [f64; 3] {
    let (mut bsum, mut bn) = ([0.0; 3], 0u64);
    for f in per_frame {
        for (b, v) in bsum.iter_mut().zip(f.2) {
            *b += v;
        }
        bn += f.3;
    }
    std::array::from_fn(|c| bsum[c] / bn.max(1) as f64)
}

/// `XᵀX` for the D × K column-major `x`, accumulated over row blocks in parallel.
fn gram_matrix(x: &[f64], d: usize, k: usize) -> DMatrix<f64> {
    const BLOCK: usize = 2048;
    // nalgebra's gemm on the strided views below made invalid reads (SIGSEGV
    // under valgrind) with fewer than 6 build frames; so few columns take
    // plain dot products, which cost nothing at that size.
    if k < 6 {
        let col = |j: usize| &x[j * d..(j + 1) * d];
        return DMatrix::from_fn(k, k, |i, j| {
            col(i).iter().zip(col(j)).map(|(a, b)| a * b).sum()
        });
    }
    let starts: Vec<usize> = (0..d).step_by(BLOCK).collect();
    starts
        .par_iter()
        .fold(
            || DMatrix::zeros(k, k),
            |mut acc: DMatrix<f64>, &s| {
                let l = BLOCK.min(d - s);
                let a = DMatrixView::from_slice_with_strides(&x[s..], l, k, 1, d);
                let at = DMatrixView::from_slice_with_strides(&x[s..], k, l, d, 1);
                acc.gemm(1.0, &at, &a, 1.0);
                acc
            },
        )
        .reduce(|| DMatrix::zeros(k, k), |a, b| a + b)
}

/// Pooled mean squared error of render(project(frame)) over `frames`:
/// (inside the face, whole image).
pub(crate) fn reconstruction_error(
    aam: &Aam,
    video: &dyn VideoSource,
    frames: &[usize],
    progress: Progress,
) -> Result<(f64, f64)> {
    let sums: Vec<(f64, u64, f64, u64)> = frames
        .par_iter()
        .map(|&i| {
            let img = video.image(i)?;
            let lm = video.landmarks(i)?;
            let b = aam.project_frame(&img, &lm)?;
            let out = aam.render(&b);
            let mask = super::render::face_mask(aam, &lm);
            let (mut se_f, mut n_f, mut se) = (0.0, 0u64, 0.0);
            for (pi, (p, q)) in img.pixels().zip(out.pixels()).enumerate() {
                let e: f64 = (0..3).map(|c| (p[c] as f64 - q[c] as f64).powi(2)).sum();
                se += e;
                if mask[pi] {
                    se_f += e;
                    n_f += 3;
                }
            }
            progress(1);
            Ok((se_f, n_f, se, img.len() as u64))
        })
        .collect::<Result<_>>()?;
    let (sf, nf, s, n) = sums.iter().fold((0.0, 0u64, 0.0, 0u64), |a, b| {
        (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3)
    });
    Ok((sf / nf.max(1) as f64, s / n.max(1) as f64))
}
