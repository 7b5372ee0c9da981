//! Projection: a landmarked frame → its behaviour vector.
//!
//! The paper tracks every frame with the AAM search and keeps the fitted `c`.
//! Here every frame already has landmarks (tracked, or given by the actor),
//! so the parameters follow in closed form:
//!
//! 1. Procrustes-align the landmarks to the mean shape `x₀`: pose
//!    `(t, s, θ)` and aligned shape `x`.
//! 2. Sample the texture under the landmarks and normalise it: `(α, β)`, `g`.
//! 3. `c = Q_cᵀ(b − b̄)` with `b = (r P_sᵀ(x − x̄), P_gᵀ(g − ḡ))`, which in
//!    terms of the stored eq. 1 matrices is
//!    `c = r² Q_sᵀ(x − x₀) + Q_gᵀ(g − g₀)` (exact: `Q` is orthonormal).
//! 4. Append the scaled pose ([`super::PoseScaling`]).

use super::{model::raw_pose, procrustes, texture, Aam, Progress};
use crate::error::{Error, Result};
use crate::linalg::{gemm, MatRef};
use crate::track::Track;
use crate::video::VideoSource;
use rayon::prelude::*;

/// Frames projected together: their centred textures form one matrix, so
/// step 3 is two matrix products (GEMM) instead of a matrix–vector product
/// per frame, which would stream the whole texture basis from memory for
/// every frame.
const BATCH: usize = 48;

impl Aam {
    /// One frame's behaviour vector (`behaviour_dims()` numbers).
    pub fn project_frame(
        &self,
        image: &image::RgbImage,
        landmarks: &[[f64; 2]],
    ) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.behaviour_dims()];
        self.project_batch(&[(image, landmarks)], &mut out)?;
        Ok(out)
    }

    /// Projects several frames at once into `out` (row-major, one row of
    /// `behaviour_dims()` per frame).
    pub(crate) fn project_batch(
        &self,
        frames: &[(&image::RgbImage, &[[f64; 2]])],
        out: &mut [f64],
    ) -> Result<()> {
        let nb = frames.len();
        let dims = self.behaviour_dims();
        assert_eq!(out.len(), nb * dims, "project_batch: output size");
        let np = self.n_points;
        let m = self.n_modes();
        let d = 3 * self.frame.n_texels();
        let mean: Vec<[f64; 2]> = self.shape_mean.chunks(2).map(|c| [c[0], c[1]]).collect();
        // Centred textures g − g₀ and aligned shapes x − x₀, one row per frame.
        let mut g = vec![0.0; nb * d];
        let mut xs = vec![0.0; nb * 2 * np];
        let mut poses = Vec::with_capacity(nb);
        for (j, (image, landmarks)) in frames.iter().enumerate() {
            if landmarks.len() != np {
                return Err(Error::invalid(format!(
                    "frame has {} landmarks but the AAM was built with {}",
                    landmarks.len(),
                    np
                )));
            }
            if landmarks
                .iter()
                .any(|p| !p[0].is_finite() || !p[1].is_finite())
            {
                return Err(Error::invalid("frame has non-finite landmarks"));
            }
            if image.width() == 0 || image.height() == 0 {
                return Err(Error::invalid("frame image is empty"));
            }
            let (pose, x) = procrustes::align(&mean, landmarks);
            let gj = &mut g[j * d..(j + 1) * d];
            self.frame.sample(image, landmarks, gj);
            let (alpha, beta) = texture::normalise(gj);
            for (v, m0) in gj.iter_mut().zip(&self.texture_mean) {
                *v -= m0;
            }
            let xj = &mut xs[j * 2 * np..(j + 1) * 2 * np];
            for (k, p) in x.iter().enumerate() {
                xj[2 * k] = p[0] - self.shape_mean[2 * k];
                xj[2 * k + 1] = p[1] - self.shape_mean[2 * k + 1];
            }
            poses.push(raw_pose(&pose, alpha, beta));
        }
        // C = (g − g₀) Q_gᵀ + r² (x − x₀) Q_sᵀ, both bases stored as rows.
        let mut c = vec![0.0; nb * m];
        gemm(
            1.0,
            MatRef::row_major(&g, nb, d),
            MatRef::row_major(&self.texture_modes, m, d).t(),
            0.0,
            &mut c,
        );
        gemm(
            self.r * self.r,
            MatRef::row_major(&xs, nb, 2 * np),
            MatRef::row_major(&self.shape_modes, m, 2 * np).t(),
            1.0,
            &mut c,
        );
        for (j, row) in out.chunks_mut(dims).enumerate() {
            row[..m].copy_from_slice(&c[j * m..(j + 1) * m]);
            row[m..].copy_from_slice(&self.pose.to_behaviour(&poses[j]));
        }
        Ok(())
    }

    /// Projects every frame of `video` (in parallel, [`BATCH`] frames at a
    /// time) into a behaviour [`Track`] tagged with this model's [`Aam::id`],
    /// with a segment per clip when `video` joins several ([`crate::video::clips`]).
    /// `progress` receives one unit per frame.
    pub fn project(&self, video: &dyn VideoSource, progress: Progress) -> Result<Track> {
        let n = video.len();
        if n == 0 {
            return Err(Error::invalid(format!(
                "{}: has no frames",
                video.describe()
            )));
        }
        if video.n_points() != self.n_points {
            return Err(Error::invalid(format!(
                "{}: has {} landmarks per frame but the AAM was built with {}",
                video.describe(),
                video.n_points(),
                self.n_points
            )));
        }
        let dims = self.behaviour_dims();
        let mut data = vec![0.0; n * dims];
        data.par_chunks_mut(dims * BATCH)
            .enumerate()
            .try_for_each(|(ci, rows)| -> Result<()> {
                let first = ci * BATCH;
                let nb = rows.len() / dims;
                let mut imgs = Vec::with_capacity(nb);
                let mut lms = Vec::with_capacity(nb);
                for i in first..first + nb {
                    imgs.push(video.image(i)?);
                    lms.push(video.landmarks(i)?);
                }
                let frames: Vec<(&image::RgbImage, &[[f64; 2]])> = imgs
                    .iter()
                    .zip(&lms)
                    .map(|(im, lm)| (im, lm.as_slice()))
                    .collect();
                if let Err(e) = self.project_batch(&frames, rows) {
                    // Name the offending frame: re-run the batch frame by frame.
                    for (j, f) in frames.iter().enumerate() {
                        self.project_batch(&[*f], &mut rows[j * dims..(j + 1) * dims])
                            .map_err(|e| {
                                Error::invalid(format!(
                                    "{}: frame {}: {e}",
                                    video.describe(),
                                    first + j
                                ))
                            })?;
                    }
                    return Err(e);
                }
                progress(nb as u64);
                Ok(())
            })?;
        let mut t = Track::new(video.fps(), self.column_names(), data, self.id.clone());
        t.meta = serde_json::json!({ "source": video.describe(), "aam_id": self.id });
        // Clips joined into one source: one segment per clip.
        let starts = video.clip_starts();
        if starts.len() > 1 {
            t.set_segments(starts)?;
        }
        Ok(t)
    }
}
