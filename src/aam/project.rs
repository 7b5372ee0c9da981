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
use crate::track::Track;
use crate::video::VideoSource;
use rayon::prelude::*;

impl Aam {
    /// One frame's behaviour vector (`behaviour_dims()` numbers).
    pub fn project_frame(
        &self,
        image: &image::RgbImage,
        landmarks: &[[f64; 2]],
    ) -> Result<Vec<f64>> {
        if landmarks.len() != self.n_points {
            return Err(Error::invalid(format!(
                "frame has {} landmarks but the AAM was built with {}",
                landmarks.len(),
                self.n_points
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
        let np = self.n_points;
        let mean: Vec<[f64; 2]> = self.shape_mean.chunks(2).map(|c| [c[0], c[1]]).collect();
        let (pose, x) = procrustes::align(&mean, landmarks);
        let mut g = vec![0.0; 3 * self.frame.n_texels()];
        self.frame.sample(image, landmarks, &mut g);
        let (alpha, beta) = texture::normalise(&mut g);
        let m = self.n_modes();
        let r2 = self.r * self.r;
        let d = g.len();
        let mut out = Vec::with_capacity(self.behaviour_dims());
        for mi in 0..m {
            let qs = &self.shape_modes[mi * 2 * np..(mi + 1) * 2 * np];
            let mut c = 0.0;
            for (j, p) in x.iter().enumerate() {
                c += qs[2 * j] * (p[0] - self.shape_mean[2 * j])
                    + qs[2 * j + 1] * (p[1] - self.shape_mean[2 * j + 1]);
            }
            c *= r2;
            let qg = &self.texture_modes[mi * d..(mi + 1) * d];
            c += qg
                .iter()
                .zip(&g)
                .zip(&self.texture_mean)
                .map(|((q, v), m0)| q * (v - m0))
                .sum::<f64>();
            out.push(c);
        }
        out.extend(self.pose.to_behaviour(&raw_pose(&pose, alpha, beta)));
        Ok(out)
    }

    /// Projects every frame of `video` (in parallel) into a behaviour
    /// [`Track`] tagged with this model's [`Aam::id`]. `progress` receives one
    /// unit per frame.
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
        data.par_chunks_mut(dims)
            .enumerate()
            .try_for_each(|(i, row)| -> Result<()> {
                let img = video.image(i)?;
                let lm = video.landmarks(i)?;
                let b = self
                    .project_frame(&img, &lm)
                    .map_err(|e| Error::invalid(format!("{}: frame {i}: {e}", video.describe())))?;
                row.copy_from_slice(&b);
                progress(1);
                Ok(())
            })?;
        let mut t = Track::new(video.fps(), self.column_names(), data, self.id.clone());
        t.meta = serde_json::json!({ "source": video.describe(), "aam_id": self.id });
        Ok(t)
    }
}
