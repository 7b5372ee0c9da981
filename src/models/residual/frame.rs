//! The `frame` residual: the training track minus its pathlet
//! reconstruction at the track's frame rate, fitted by the residual
//! autoregression with a size that follows the frame speed.

use super::var::{ResidualVar, VAR_ORDER};
use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use serde::{Deserialize, Serialize};

/// Number of speed bins of a [`SpeedScale`] (deciles of the training
/// reconstruction's frame speed).
pub const SPEED_BINS: usize = 10;

/// How the frame residual's standard deviation follows the motion of the
/// frames it is added to: the frame speed `s_t = ‖x̂_t − x̂_{t−1}‖` of the
/// reconstruction (`t = 0` takes frame 1's) falls in one of [`SPEED_BINS`]
/// bins, and column `j` of the residual is `scale[b][j]` times a draw of the
/// stationary autoregression fitted to the residual divided by the same
/// scales. A tracker's error is the same in still and moving frames, the
/// representation's error grows with the motion; the scale keeps both.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SpeedScale {
    /// Upper edges of the first `B − 1` bins, increasing (track units per frame).
    pub edges: Vec<f64>,
    /// Standard-deviation multiplier per bin (rows, `B`) and column (`D`).
    pub scale: Vec<Vec<f64>>,
}

impl SpeedScale {
    /// The bin of a frame speed.
    pub fn bin(&self, speed: f64) -> usize {
        bin_of(&self.edges, speed)
    }

    /// Fits the scales of a residual (`n × d`) on the speeds of the frames it
    /// belongs to: the bin edges are the speed deciles, and `scale[b][j]` is
    /// the root mean square of column `j`'s centred residual over the frames
    /// in bin `b`, over its root mean square over all frames (floored at 1e-3).
    /// With no frames every scale is 1.
    pub fn fit(res: &[f64], d: usize, speeds: &[f64]) -> SpeedScale {
        let n = speeds.len();
        if n == 0 {
            return SpeedScale {
                edges: vec![0.0; SPEED_BINS - 1],
                scale: vec![vec![1.0; d]; SPEED_BINS],
            };
        }
        let mut sorted = speeds.to_vec();
        sorted.sort_by(f64::total_cmp);
        let edges: Vec<f64> = (1..SPEED_BINS)
            .map(|b| sorted[(b * n / SPEED_BINS).min(n - 1)])
            .collect();
        let mean: Vec<f64> = (0..d)
            .map(|j| (0..n).map(|t| res[t * d + j]).sum::<f64>() / n as f64)
            .collect();
        let mut all = vec![0.0; d];
        let mut per = vec![vec![0.0; d]; SPEED_BINS];
        let mut count = vec![0usize; SPEED_BINS];
        for t in 0..n {
            let b = bin_of(&edges, speeds[t]);
            count[b] += 1;
            for j in 0..d {
                let y = (res[t * d + j] - mean[j]).powi(2);
                all[j] += y;
                per[b][j] += y;
            }
        }
        let scale = per
            .iter()
            .zip(&count)
            .map(|(row, &c)| {
                row.iter()
                    .zip(&all)
                    .map(|(&s, &a)| {
                        if c == 0 || a <= 0.0 {
                            1.0
                        } else {
                            ((s / c as f64) / (a / n as f64)).sqrt().max(1e-3)
                        }
                    })
                    .collect()
            })
            .collect();
        SpeedScale { edges, scale }
    }
}

/// The bin of `speed` among increasing upper `edges`.
fn bin_of(edges: &[f64], speed: f64) -> usize {
    edges.partition_point(|&e| e < speed)
}

/// Frame speeds `‖x_t − x_{t−1}‖` of row-major frames of `d` columns
/// (frame 0 takes frame 1's; a single frame is still).
pub fn frame_speeds(data: &[f64], d: usize) -> Vec<f64> {
    let n = data.len() / d;
    let mut s: Vec<f64> = (0..n)
        .map(|t| {
            if t == 0 {
                return 0.0;
            }
            data[(t - 1) * d..t * d]
                .iter()
                .zip(&data[t * d..(t + 1) * d])
                .map(|(a, b)| (b - a) * (b - a))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    if n > 1 {
        s[0] = s[1];
    }
    s
}

impl ResidualVar {
    /// Fits the autoregression to the frame residual of a training track
    /// ([`frame_residual`]).
    pub(crate) fn fit_frames(
        space: &PathletSpace,
        points: &[f64],
        track: &Track,
    ) -> Result<ResidualVar> {
        let d = space.dims();
        // each segment on its own: its points, frames and speeds
        let (mut res, mut speeds, mut rows) = (Vec::new(), Vec::new(), Vec::new());
        let lengths = crate::pathlet::point_lengths(track);
        let segs = super::segment_points(points, &lengths, space.point_dim());
        for (pts, seg) in segs.zip(track.segment_tracks()) {
            let (r, rec) = frame_residual(space, pts, &seg)?;
            rows.push(r.len() / d);
            res.extend_from_slice(&r);
            speeds.extend(frame_speeds(&rec, d));
        }
        if speeds.len() < 10 * SPEED_BINS {
            return Err(Error::invalid(format!(
                "residual: {} frames are too few to fit the frame residual (at least {})",
                speeds.len(),
                10 * SPEED_BINS
            )));
        }
        let sc = SpeedScale::fit(&res, d, &speeds);
        for (t, row) in res.chunks_mut(d).enumerate() {
            let k = &sc.scale[sc.bin(speeds[t])];
            for (v, s) in row.iter_mut().zip(k) {
                *v /= s;
            }
        }
        let mut v = ResidualVar::fit_in(&res, d, VAR_ORDER, &rows)?;
        v.speed_scale = Some(sc);
        Ok(v)
    }
}

/// The frame residual of a training track of one segment: its frames minus their pathlet
/// reconstruction (`frames × D`, row-major, over the frames the offset-0
/// pathlets cover). The reconstruction decodes the behaviour columns of each
/// point from its pathlet's PCA coordinates but keeps the point's own time
/// column, so the reconstructed points fall where the track's did, and is
/// brought back to the track's frames by the PCHIP generation uses
/// ([`PathletSpace::points_to_track`]).
pub fn frame_residual(
    space: &PathletSpace,
    points: &[f64],
    track: &Track,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let p = space.point_dim();
    let d = space.dims();
    let seqs = space.pathlets(points, false, 1);
    let mut back = space.decode_sequence(&seqs.data);
    for (xh, x) in back.chunks_mut(p).zip(points.chunks(p)) {
        xh[d] = x[d];
    }
    let rec = space.points_to_track(&back, track.fps, Some(track.frames()))?;
    let n = rec.frames();
    let res = track.data[..n * d]
        .iter()
        .zip(&rec.data[..n * d])
        .map(|(a, b)| a - b)
        .collect();
    Ok((res, rec.data))
}
