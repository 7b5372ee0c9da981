//! Tracking a whole video: runs of frames from each anchor with lost-track
//! recovery, in parallel between anchors.

use super::{Fitter, FrameFit, VideoFit, RECENT};
use crate::aam::procrustes;
use crate::error::{Error, Result};
use crate::video::{FrameSource, Landmarks};
use rayon::prelude::*;
use std::collections::BTreeMap;

impl Fitter {
    /// Checks that starting points suit this model and the frame size.
    pub fn check_start(&self, pts: &[[f64; 2]], size: (u32, u32), what: &str) -> Result<()> {
        if pts.len() != self.n_points {
            return Err(Error::invalid(format!(
                "{what}: {} points, but the AAM was built with {} (another point layout)",
                pts.len(),
                self.n_points
            )));
        }
        let (w, h) = (size.0 as f64, size.1 as f64);
        if let Some(k) = pts.iter().position(|p| {
            !p[0].is_finite()
                || !p[1].is_finite()
                || p[0] < -0.25 * w
                || p[0] > 1.25 * w
                || p[1] < -0.25 * h
                || p[1] > 1.25 * h
        }) {
            return Err(Error::invalid(format!(
                "{what}: point {} ({:.1}, {:.1}) is far outside the {}×{} image",
                k + 1,
                pts[k][0],
                pts[k][1],
                size.0,
                size.1
            )));
        }
        Ok(())
    }

    /// Tracks frames `order` in sequence from `start`, with lost-track recovery.
    fn track_run(
        &self,
        frames: &dyn FrameSource,
        order: &[usize],
        start: &[[f64; 2]],
        start_error: Option<f64>,
        progress: crate::aam::Progress,
    ) -> Result<Vec<(usize, FrameFit)>> {
        let mut out = Vec::with_capacity(order.len());
        let mut last_good: Vec<[f64; 2]> = start.to_vec();
        let mut recent: std::collections::VecDeque<f64> = Default::default();
        if let Some(e) = start_error {
            recent.push_back(e);
        }
        for &i in order {
            let pyr = self.pyramid(frames.image(i)?);
            let mut fit = self.fit_pyramid(&pyr, &last_good);
            let threshold = if recent.is_empty() {
                None
            } else {
                let v: Vec<f64> = recent.iter().copied().collect();
                let med = crate::stats::median(&v);
                Some((self.opts.lost_factor * med).max(med + self.opts.lost_margin))
            };
            if let Some(th) = threshold {
                if fit.error > th {
                    fit.restarted = true;
                    for cand in self.restarts(&last_good) {
                        let f2 = self.fit_pyramid(&pyr, &cand);
                        if f2.error < fit.error {
                            fit = FrameFit {
                                restarted: true,
                                ..f2
                            };
                        }
                    }
                    if fit.error > th {
                        fit.lost = true;
                    }
                }
            }
            if !fit.lost {
                last_good = fit.landmarks.clone();
                recent.push_back(fit.error);
                if recent.len() > RECENT {
                    recent.pop_front();
                }
            }
            out.push((i, fit));
            progress(1);
        }
        Ok(out)
    }

    /// Restart points after a jump: the last good pose with the mean shape,
    /// and that pose shifted by ±10 %, ±25 % and ±50 % of the face width in x and y.
    fn restarts(&self, last: &[[f64; 2]]) -> Vec<Vec<[f64; 2]>> {
        let lv = &self.levels[0];
        let (pose, _) = procrustes::align(&lv.s0c, last);
        let mean: Vec<[f64; 2]> = lv.s0c.iter().map(|&p| pose.apply(p)).collect();
        let (mut x0, mut x1) = (f64::MAX, f64::MIN);
        for p in &mean {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
        }
        let mut v = vec![mean.clone()];
        for f in [0.1, 0.25, 0.5] {
            let d = f * (x1 - x0);
            for (dx, dy) in [(d, 0.0), (-d, 0.0), (0.0, d), (0.0, -d)] {
                v.push(mean.iter().map(|p| [p[0] + dx, p[1] + dy]).collect());
            }
        }
        v
    }

    /// Fits every frame of `frames` (see the module docs for the order).
    /// `anchors` are annotated frames (kept as given); `init` starts frame 0
    /// when there is no anchor. `progress` receives one unit per frame.
    pub fn fit_video(
        &self,
        frames: &dyn FrameSource,
        anchors: &BTreeMap<usize, Landmarks>,
        init: Option<&[[f64; 2]]>,
        progress: crate::aam::Progress,
    ) -> Result<VideoFit> {
        let n = frames.len();
        if n == 0 {
            return Err(Error::invalid(format!(
                "{}: has no frames",
                frames.describe()
            )));
        }
        for (&f, l) in anchors {
            if f >= n {
                return Err(Error::invalid(format!(
                    "{}: annotated frame {f} does not exist ({n} frames)",
                    frames.describe()
                )));
            }
            self.check_start(l, frames.size(), &format!("annotated frame {f}"))?;
        }
        if let Some(p) = init {
            self.check_start(p, frames.size(), "--init")?;
        }
        // Runs: (anchor it starts from, frames in order). A run never
        // crosses the start of a clip (a cut): each clip is tracked on its
        // own, from its own anchors.
        type Seg = (Option<usize>, Vec<usize>);
        let mut segs: Vec<Seg> = Vec::new();
        let starts = frames.clip_starts();
        for (c, &s) in starts.iter().enumerate() {
            let e = starts.get(c + 1).copied().unwrap_or(n);
            let keys: Vec<usize> = anchors.range(s..e).map(|(&k, _)| k).collect();
            if keys.is_empty() {
                let p = init.ok_or_else(|| {
                    Error::invalid(if starts.len() == 1 {
                        format!(
                            "{}: no annotated frame and no --init: nothing to start the search from",
                            frames.describe()
                        )
                    } else {
                        format!(
                            "{}: clip {} (frames {s}..{e}) has no annotated frame and there is no --init: nothing to start its search from",
                            frames.describe(),
                            c + 1
                        )
                    })
                })?;
                self.check_start(p, frames.size(), "--init")?;
                segs.push((None, (s..e).collect()));
            } else {
                if keys[0] > s {
                    segs.push((Some(keys[0]), (s..keys[0]).rev().collect()));
                }
                for (j, &a) in keys.iter().enumerate() {
                    let end = keys.get(j + 1).copied().unwrap_or(e);
                    if a + 1 < end {
                        segs.push((Some(a), (a + 1..end).collect()));
                    }
                }
            }
        }
        let results: Vec<Vec<(usize, FrameFit)>> = segs
            .par_iter()
            .map(|(anchor, order)| -> Result<Vec<(usize, FrameFit)>> {
                match anchor {
                    Some(a) => {
                        let pts = &anchors[a];
                        let e = self.error(&frames.image(*a)?, pts);
                        self.track_run(frames, order, pts, Some(e), progress)
                    }
                    None => self.track_run(frames, order, init.expect("checked"), None, progress),
                }
            })
            .collect::<Result<_>>()?;
        let mut slots: Vec<Option<FrameFit>> = vec![None; n];
        for r in results {
            for (i, f) in r {
                slots[i] = Some(f);
            }
        }
        let anchor_fits: Vec<(usize, FrameFit)> = anchors
            .par_iter()
            .map(|(&a, pts)| -> Result<(usize, FrameFit)> {
                let e = self.error(&frames.image(a)?, pts);
                progress(1);
                Ok((
                    a,
                    FrameFit {
                        landmarks: pts.clone(),
                        error: e,
                        converged: true,
                        restarted: false,
                        lost: false,
                        annotated: true,
                    },
                ))
            })
            .collect::<Result<_>>()?;
        for (a, f) in anchor_fits {
            slots[a] = Some(f);
        }
        Ok(VideoFit {
            frames: slots
                .into_iter()
                .map(|s| s.expect("every frame fitted"))
                .collect(),
        })
    }
}
