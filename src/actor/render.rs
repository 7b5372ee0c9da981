//! A small software rasteriser that paints the actor's face from its projected
//! geometry ([`super::head::Face`]).
//!
//! Regions (face, hair, neck, ears, eyes, lips, mouth interior) are polygons
//! through the landmarks, smoothed by Catmull–Rom splines that pass *through*
//! the landmarks, so the landmarks lie on the rendered feature boundaries.
//! Polygons are scan-converted with four sub-scanlines per row and exact
//! horizontal coverage (anti-aliased edges); each covered pixel is coloured by
//! a per-region shader. Skin is lit per pixel with a Lambert-plus-specular
//! model whose normal comes from intersecting the pixel's viewing ray with the
//! face ellipsoid in the current head pose, so shading follows the pose.
//! Strokes and soft blobs (brows, lash lines, creases, folds, wrinkles, nose
//! shading) are distance-field primitives evaluated inside their bounding
//! boxes. Texture follows behaviour: the mouth interior, teeth and tongue
//! appear as the jaw opens, the lids cover the eyes, the irises follow gaze,
//! smiles deepen the nasolabial folds and blush the cheeks, brow raises wrinkle
//! the forehead and frowns crease the glabella.

use super::behaviour::sig;
use super::head::{Face, FACE_AXES, FACE_CENTRE};
use image::RgbImage;

type P2 = [f64; 2];
type Rgb = [f32; 3];

const SKIN: Rgb = [0.87, 0.66, 0.54];
const HAIR: Rgb = [0.22, 0.14, 0.09];
const LIPS: Rgb = [0.74, 0.38, 0.39];
const SHIRT: Rgb = [0.20, 0.30, 0.46];
const BROW: Rgb = [0.2, 0.13, 0.09];
const IRIS: Rgb = [0.36, 0.25, 0.14];
const SHADOW: Rgb = [0.35, 0.18, 0.12];

/// An RGB floating-point canvas with reusable scratch buffers.
pub struct Canvas {
    w: usize,
    h: usize,
    px: Vec<Rgb>,
    cov: Vec<f32>,
    xs: Vec<f32>,
    edges: Vec<[f32; 4]>,
}

/// The plain background (a gentle vertical gradient), precomputed once per size.
pub fn background(w: u32, h: u32) -> Vec<Rgb> {
    let (w, h) = (w as usize, h as usize);
    let mut v = Vec::with_capacity(w * h);
    for y in 0..h {
        let t = y as f32 / h.max(1) as f32;
        let c = [0.56 - 0.08 * t, 0.60 - 0.08 * t, 0.64 - 0.07 * t];
        v.extend(std::iter::repeat(c).take(w));
    }
    v
}

impl Canvas {
    fn new(w: usize, h: usize, bg: &[Rgb]) -> Canvas {
        Canvas {
            w,
            h,
            px: bg.to_vec(),
            cov: vec![0.0; w + 2],
            xs: Vec::with_capacity(64),
            edges: Vec::with_capacity(128),
        }
    }

    #[inline]
    fn blend(&mut self, x: usize, y: usize, c: Rgb, a: f32) {
        let p = &mut self.px[y * self.w + x];
        for k in 0..3 {
            p[k] += a * (c[k] - p[k]);
        }
    }

    /// Fills a polygon (even-odd rule) with anti-aliased edges; `shade(x, y)` colours each pixel.
    fn fill(&mut self, pts: &[P2], opacity: f32, mut shade: impl FnMut(f64, f64) -> Rgb) {
        if pts.len() < 3 {
            return;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in pts {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        let xmin = (x0 - 1.0).floor().max(0.0) as usize;
        let xmax = ((x1 + 1.0).ceil().max(0.0) as usize).min(self.w - 1);
        let ymin = (y0 - 1.0).floor().max(0.0) as usize;
        let ymax = ((y1 + 1.0).ceil().max(0.0) as usize).min(self.h - 1);
        if xmin > xmax || ymin > ymax {
            return;
        }
        self.edges.clear();
        for k in 0..pts.len() {
            let a = pts[k];
            let b = pts[(k + 1) % pts.len()];
            if a[1] != b[1] {
                self.edges
                    .push([a[0] as f32, a[1] as f32, b[0] as f32, b[1] as f32]);
            }
        }
        let mut cov = std::mem::take(&mut self.cov);
        let mut xs = std::mem::take(&mut self.xs);
        for y in ymin..=ymax {
            let (mut lo, mut hi) = (usize::MAX, 0usize);
            for sub in 0..4 {
                let sy = y as f32 - 0.5 + (sub as f32 + 0.5) * 0.25;
                xs.clear();
                for e in &self.edges {
                    if (e[1] <= sy) != (e[3] <= sy) {
                        xs.push(e[0] + (sy - e[1]) * (e[2] - e[0]) / (e[3] - e[1]));
                    }
                }
                if xs.len() < 2 {
                    continue;
                }
                xs.sort_unstable_by(|a, b| a.total_cmp(b));
                for pair in xs.chunks_exact(2) {
                    let a = (pair[0] + 0.5).clamp(xmin as f32, xmax as f32 + 1.0);
                    let b = (pair[1] + 0.5).clamp(xmin as f32, xmax as f32 + 1.0);
                    if b <= a {
                        continue;
                    }
                    let (ia, ib) = (a as usize, b as usize);
                    lo = lo.min(ia);
                    hi = hi.max(ib.min(xmax));
                    if ia == ib {
                        cov[ia] += 0.25 * (b - a);
                    } else {
                        cov[ia] += 0.25 * (ia as f32 + 1.0 - a);
                        for c in &mut cov[ia + 1..ib] {
                            *c += 0.25;
                        }
                        if ib <= xmax {
                            cov[ib] += 0.25 * (b - ib as f32);
                        }
                    }
                }
            }
            if lo > hi {
                continue;
            }
            for (x, c) in cov.iter_mut().enumerate().take(hi + 1).skip(lo) {
                if *c > 0.002 {
                    let a = c.min(1.0) * opacity;
                    *c = 0.0;
                    let col = shade(x as f64, y as f64);
                    let p = &mut self.px[y * self.w + x];
                    for k in 0..3 {
                        p[k] += a * (col[k] - p[k]);
                    }
                }
            }
            for c in &mut cov[lo..=hi + 1] {
                *c = 0.0;
            }
        }
        self.cov = cov;
        self.xs = xs;
    }

    /// Paints a polyline with per-vertex half-widths `hw`: `solid` gives an
    /// anti-aliased stroke, otherwise a soft falloff (for shading and creases).
    fn stroke(&mut self, pts: &[P2], hw: &[f64], color: Rgb, alpha: f32, solid: bool) {
        if pts.is_empty() || alpha <= 0.001 {
            return;
        }
        let m = hw.iter().cloned().fold(0.0, f64::max) + 1.0;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in pts {
            x0 = x0.min(p[0] - m);
            x1 = x1.max(p[0] + m);
            y0 = y0.min(p[1] - m);
            y1 = y1.max(p[1] + m);
        }
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        let xmin = x0.floor().max(0.0) as usize;
        let xmax = (x1.ceil().max(0.0) as usize).min(self.w - 1);
        let ymin = y0.floor().max(0.0) as usize;
        let ymax = (y1.ceil().max(0.0) as usize).min(self.h - 1);
        if xmin > xmax || ymin > ymax {
            return;
        }
        let nseg = pts.len().saturating_sub(1).max(1);
        for y in ymin..=ymax {
            for x in xmin..=xmax {
                let (px, py) = (x as f64, y as f64);
                let mut best = 0.0f64;
                for k in 0..nseg {
                    let a = pts[k];
                    let b = pts[(k + 1).min(pts.len() - 1)];
                    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                    let l2 = dx * dx + dy * dy;
                    let t = if l2 > 1e-12 {
                        (((px - a[0]) * dx + (py - a[1]) * dy) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (ex, ey) = (px - a[0] - t * dx, py - a[1] - t * dy);
                    let d = (ex * ex + ey * ey).sqrt();
                    let w = hw[k.min(hw.len() - 1)] * (1.0 - t) + hw[(k + 1).min(hw.len() - 1)] * t;
                    let v = if solid {
                        (w - d + 0.5).clamp(0.0, 1.0)
                    } else {
                        let u = (1.0 - d / w.max(1e-6)).max(0.0);
                        u * u * (3.0 - 2.0 * u)
                    };
                    best = best.max(v);
                }
                if best > 0.0 {
                    self.blend(x, y, color, alpha * best as f32);
                }
            }
        }
    }

    /// A soft elliptical blob (axis-aligned radii `rx`, `ry`).
    fn blob(&mut self, c: P2, rx: f64, ry: f64, color: Rgb, alpha: f32) {
        if alpha <= 0.001 || rx <= 0.0 || ry <= 0.0 {
            return;
        }
        let xmin = (c[0] - rx).floor().max(0.0) as usize;
        let xmax = ((c[0] + rx).ceil().max(0.0) as usize).min(self.w - 1);
        let ymin = (c[1] - ry).floor().max(0.0) as usize;
        let ymax = ((c[1] + ry).ceil().max(0.0) as usize).min(self.h - 1);
        for y in ymin..=ymax {
            let dy = (y as f64 - c[1]) / ry;
            for x in xmin..=xmax {
                let dx = (x as f64 - c[0]) / rx;
                let u = 1.0 - (dx * dx + dy * dy);
                if u > 0.0 {
                    let u = u.min(1.0);
                    self.blend(x, y, color, alpha * (u * u * (3.0 - 2.0 * u)) as f32);
                }
            }
        }
    }

    fn into_image(self) -> RgbImage {
        let mut buf = Vec::with_capacity(self.w * self.h * 3);
        for p in &self.px {
            for &v in p {
                buf.push((v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8);
            }
        }
        RgbImage::from_raw(self.w as u32, self.h as u32, buf).expect("buffer matches size")
    }
}

/// Closed Catmull–Rom spline through `pts`, `n` samples per segment.
pub fn smooth_closed(pts: &[P2], n: usize) -> Vec<P2> {
    let m = pts.len();
    let mut out = Vec::with_capacity(m * n);
    for i in 0..m {
        let p0 = pts[(i + m - 1) % m];
        let p1 = pts[i];
        let p2 = pts[(i + 1) % m];
        let p3 = pts[(i + 2) % m];
        for k in 0..n {
            out.push(catmull(p0, p1, p2, p3, k as f64 / n as f64));
        }
    }
    out
}

/// Open Catmull–Rom spline through `pts` (end points duplicated), `n` samples per segment.
pub fn smooth_open(pts: &[P2], n: usize) -> Vec<P2> {
    let m = pts.len();
    let mut out = Vec::with_capacity(m * n);
    for i in 0..m.saturating_sub(1) {
        let p0 = pts[i.saturating_sub(1)];
        let p1 = pts[i];
        let p2 = pts[i + 1];
        let p3 = pts[(i + 2).min(m - 1)];
        for k in 0..n {
            out.push(catmull(p0, p1, p2, p3, k as f64 / n as f64));
        }
    }
    if let Some(&l) = pts.last() {
        out.push(l);
    }
    out
}

fn catmull(p0: P2, p1: P2, p2: P2, p3: P2, t: f64) -> P2 {
    let t2 = t * t;
    let t3 = t2 * t;
    let mut o = [0.0; 2];
    for k in 0..2 {
        o[k] = 0.5
            * (2.0 * p1[k]
                + (-p0[k] + p2[k]) * t
                + (2.0 * p0[k] - 5.0 * p1[k] + 4.0 * p2[k] - p3[k]) * t2
                + (-p0[k] + 3.0 * p1[k] - 3.0 * p2[k] + p3[k]) * t3);
    }
    o
}

fn lerp(a: P2, b: P2, t: f64) -> P2 {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

fn add(a: P2, d: P2) -> P2 {
    [a[0] + d[0], a[1] + d[1]]
}

/// `a` where `w = 0`, `b` where `w = 1`.
fn mix(a: Rgb, b: Rgb, w: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * w,
        a[1] + (b[1] - a[1]) * w,
        a[2] + (b[2] - a[2]) * w,
    ]
}

/// 0 inside radius `r`, 1 outside, a smoothstep over one pixel across it.
fn edge(r: f64, d: f64) -> f32 {
    let u = ((d - r) + 0.5).clamp(0.0, 1.0);
    (u * u * (3.0 - 2.0 * u)) as f32
}

fn scale(c: Rgb, f: f32) -> Rgb {
    [c[0] * f, c[1] * f, c[2] * f]
}

/// Per-pixel lighting of the face ellipsoid in the current pose.
struct Shading {
    m: [[f64; 3]; 3],
    c: P2,
    inv_s: f64,
    light: [f64; 3],
    half: [f64; 3],
}

impl Shading {
    fn new(face: &Face, axes: [f64; 3]) -> Shading {
        let r = face.pose.r;
        let a = [
            1.0 / (axes[0] * axes[0]),
            1.0 / (axes[1] * axes[1]),
            1.0 / (axes[2] * axes[2]),
        ];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| r[i][k] * a[k] * r[j][k]).sum();
            }
        }
        let cc = face.pose.to_camera(FACE_CENTRE);
        let c = face.pose.project_camera(cc);
        let s = face.pose.scale_at(cc[2]);
        let l = norm([-0.45, 0.4, 0.85]);
        let half = norm([l[0], l[1], l[2] + 1.0]);
        Shading {
            m,
            c,
            inv_s: 1.0 / s,
            light: l,
            half,
        }
    }

    /// Diffuse and specular terms at pixel `(x, y)`.
    #[inline]
    fn at(&self, x: f64, y: f64) -> (f32, f32) {
        let m = &self.m;
        let px = (x - self.c[0]) * self.inv_s;
        let py = -(y - self.c[1]) * self.inv_s;
        let b = m[0][2] * px + m[1][2] * py;
        let c = m[0][0] * px * px + 2.0 * m[0][1] * px * py + m[1][1] * py * py - 1.0;
        let disc = (b * b - m[2][2] * c).max(0.0);
        let z = (-b + disc.sqrt()) / m[2][2];
        let n = [
            m[0][0] * px + m[0][1] * py + m[0][2] * z,
            m[1][0] * px + m[1][1] * py + m[1][2] * z,
            m[2][0] * px + m[2][1] * py + m[2][2] * z,
        ];
        let inv = 1.0 / (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-9);
        let nl = (n[0] * self.light[0] + n[1] * self.light[1] + n[2] * self.light[2]) * inv;
        let nh = ((n[0] * self.half[0] + n[1] * self.half[1] + n[2] * self.half[2]) * inv).max(0.0);
        let nh2 = nh * nh;
        let nh8 = nh2 * nh2 * nh2 * nh2;
        (nl.max(0.0) as f32, (nh8 * nh8) as f32)
    }

    fn skin(&self, x: f64, y: f64) -> Rgb {
        let (d, s) = self.at(x, y);
        let f = 0.5 + 0.58 * d;
        [
            SKIN[0] * f + 0.08 * s,
            SKIN[1] * f + 0.07 * s,
            SKIN[2] * f + 0.06 * s,
        ]
    }
}

fn norm(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Linear interpolation of a left-to-right polyline's y at `x`.
fn y_at(line: &[P2], x: f64) -> f64 {
    if x <= line[0][0] {
        return line[0][1];
    }
    for w in line.windows(2) {
        if x <= w[1][0] {
            let t = (x - w[0][0]) / (w[1][0] - w[0][0]).max(1e-9);
            return w[0][1] + t * (w[1][1] - w[0][1]);
        }
    }
    line[line.len() - 1][1]
}

/// Renders one frame of the face on the background `bg` (`w` × `h`).
pub fn render(face: &Face, bg: &[Rgb], w: u32, h: u32) -> RgbImage {
    let mut cv = Canvas::new(w as usize, h as usize, bg);
    let lm = &face.lm;
    let s = &face.s;
    let u = face.pose.unit;
    let smile = s[sig::SMILE].clamp(0.0, 1.0) as f32;
    let raise = s[sig::BROW_RAISE].clamp(0.0, 1.0) as f32;
    let frown = s[sig::FROWN].clamp(0.0, 1.0) as f32;
    let squint = s[sig::SQUINT].clamp(0.0, 1.0) as f32;
    let sh = Shading::new(face, FACE_AXES);
    let hair_sh = Shading::new(face, [1.05, 1.45, 1.1]);

    // Shirt and neck.
    let sy0 = face.shirt[0][1];
    cv.fill(&face.shirt, 1.0, |_, y| {
        scale(SHIRT, (1.0 - 0.002 * (y - sy0)) as f32)
    });
    let ncx = 0.5 * (face.neck[0][0] + face.neck[1][0]);
    let nhw = 0.5 * (face.neck[1][0] - face.neck[0][0]).abs().max(1.0);
    let ntop = 0.5 * (face.neck[0][1] + face.neck[1][1]);
    cv.fill(&face.neck, 1.0, |x, y| {
        let nx = ((x - ncx) / (nhw * 1.15)).clamp(-1.0, 1.0);
        let diff = (0.3 - 0.5 * nx + 0.8 * (1.0 - nx * nx).sqrt()).max(0.0) * 0.5;
        let below = ((y - ntop) / (0.5 * u)).clamp(0.0, 1.0);
        scale(SKIN, (0.32 + diff * (0.45 + 0.55 * below)) as f32)
    });

    // Ears, behind the face.
    for ear in &face.ears {
        let e = smooth_closed(ear, 3);
        cv.fill(&e, 1.0, |x, y| {
            scale(SKIN, 0.25 + 0.6 * sh.at(x, y).0 + 0.1)
        });
        let c = [0.5 * (ear[0][0] + ear[5][0]), 0.5 * (ear[2][1] + ear[7][1])];
        cv.blob(c, 0.06 * u, 0.13 * u, SHADOW, 0.35);
    }

    // Face.
    let mut outline: Vec<P2> = lm[..17].to_vec();
    outline.extend_from_slice(&face.forehead);
    let outline = smooth_closed(&outline, 3);
    cv.fill(&outline, 1.0, |x, y| sh.skin(x, y));

    // Skin details.
    for (e0, e1) in [(36, 39), (42, 45)] {
        let c = lerp(lm[e0], lm[e1], 0.5);
        let b = lerp(lm[if e0 == 36 { 19 } else { 24 }], c, 0.5);
        cv.blob(lerp(b, c, 0.4), 0.24 * u, 0.12 * u, SHADOW, 0.18);
        cv.blob(
            add(c, [0.0, 0.09 * u]),
            0.16 * u,
            0.05 * u,
            SHADOW,
            0.1 + 0.1 * squint,
        );
    }
    let blush = 0.05 + 0.12 * smile * (0.4 + squint);
    for (k, n) in [(3usize, 31usize), (13, 35)] {
        let c = lerp(lm[k], lm[n], 0.55);
        cv.blob(
            add(c, [0.0, -0.04 * u]),
            0.2 * u,
            0.13 * u,
            [0.85, 0.4, 0.38],
            blush,
        );
    }
    // Nasolabial folds deepen with smiles.
    for (n, m, sx) in [(31usize, 48usize, -1.0f64), (35, 54, 1.0)] {
        let a = add(lm[n], [sx * 0.05 * u, -0.02 * u]);
        let b = add(lm[m], [sx * (0.06 + 0.03 * smile as f64) * u, 0.02 * u]);
        let c = add(lm[m], [sx * 0.04 * u, 0.14 * u]);
        let mid = add(lerp(a, b, 0.5), [sx * 0.03 * u, 0.0]);
        let pts = smooth_open(&[a, mid, b, c], 3);
        cv.stroke(&pts, &[0.03 * u], SHADOW, 0.03 + 0.3 * smile, false);
    }
    // Forehead wrinkles with brow raises; glabella creases with frowns.
    if raise > 0.05 {
        for k in 0..3 {
            let dy = -(0.16 + 0.07 * k as f64) * u;
            let pts: Vec<P2> = [18usize, 20, 23, 25]
                .iter()
                .map(|&i| add(lm[i], [0.0, dy]))
                .collect();
            let pts = smooth_open(&pts, 3);
            cv.stroke(&pts, &[0.018 * u], SHADOW, 0.22 * (raise - 0.05), false);
        }
    }
    if frown > 0.05 {
        for (i, sx) in [(21usize, 1.0f64), (22, -1.0)] {
            let a = add(lm[i], [sx * 0.03 * u, 0.02 * u]);
            let b = add(lm[i], [sx * 0.045 * u, -0.1 * u]);
            cv.stroke(&[a, b], &[0.014 * u], SHADOW, 0.35 * frown, false);
        }
    }
    // Nose: side shadow, wings, nostrils, tip highlight, shadow below.
    let side: Vec<P2> = [27usize, 28, 29, 30]
        .iter()
        .map(|&i| add(lm[i], [0.06 * u, 0.0]))
        .collect();
    cv.stroke(
        &side,
        &[0.03 * u, 0.045 * u, 0.06 * u, 0.06 * u],
        SHADOW,
        0.22,
        false,
    );
    cv.stroke(
        &[add(lm[27], [-0.05 * u, 0.0]), add(lm[29], [-0.06 * u, 0.0])],
        &[0.03 * u],
        SHADOW,
        0.08,
        false,
    );
    cv.blob(lm[30], 0.06 * u, 0.06 * u, [1.0, 0.9, 0.85], 0.18);
    for (a, b) in [(31usize, 32usize), (35, 34)] {
        let wing = smooth_open(
            &[add(lm[a], [0.0, -0.07 * u]), lm[a], lerp(lm[a], lm[b], 0.6)],
            3,
        );
        cv.stroke(&wing, &[0.018 * u], SHADOW, 0.35, false);
        let nost = add(lerp(lm[a], lm[b], 0.6), [0.0, -0.012 * u]);
        cv.blob(nost, 0.035 * u, 0.018 * u, [0.2, 0.08, 0.06], 0.7);
    }
    let under: Vec<P2> = [31usize, 32, 33, 34, 35]
        .iter()
        .map(|&i| add(lm[i], [0.0, 0.035 * u]))
        .collect();
    cv.stroke(&under, &[0.035 * u], SHADOW, 0.14, false);
    // Shadow under the lower lip, highlight on the chin.
    cv.blob(
        add(lm[57], [0.0, 0.06 * u]),
        0.15 * u,
        0.045 * u,
        SHADOW,
        0.22,
    );
    cv.blob(
        add(lm[8], [-0.03 * u, -0.14 * u]),
        0.16 * u,
        0.09 * u,
        [1.0, 0.85, 0.75],
        0.08,
    );

    // Hair over the forehead.
    let hair = smooth_closed(&face.hair, 2);
    let hc = face.hair[7];
    cv.fill(&hair, 1.0, |x, y| {
        let (d, sp) = hair_sh.at(x, y);
        let strand = (((x - hc[0]) * 0.9 + (y - hc[1]) * 0.25).sin() * 0.5 + 0.5) as f32;
        let f = 0.45 + 0.75 * d + 0.1 * strand;
        [
            HAIR[0] * f + 0.12 * sp,
            HAIR[1] * f + 0.1 * sp,
            HAIR[2] * f + 0.08 * sp,
        ]
    });

    // Eyes.
    for (k, idx) in [[36usize, 37, 38, 39, 40, 41], [42, 43, 44, 45, 46, 47]]
        .iter()
        .enumerate()
    {
        let pts: Vec<P2> = idx.iter().map(|&i| lm[i]).collect();
        let eye = smooth_closed(&pts, 4);
        let ic = face.iris[k];
        let r = face.iris_r;
        let ecx = 0.5 * (lm[idx[0]][0] + lm[idx[3]][0]);
        let ehw = 0.5 * (lm[idx[3]][0] - lm[idx[0]][0]).abs().max(1.0);
        let top = 0.5 * (lm[idx[1]][1] + lm[idx[2]][1]);
        cv.fill(&eye, 1.0, |x, y| {
            let lidsh = (0.6 + 0.4 * ((y - top) / (0.35 * r)).clamp(0.0, 1.0)) as f32;
            let (dx, dy) = (x - ic[0], y - ic[1]);
            let dp = (dx * dx + dy * dy).sqrt();
            let d = dp / r;
            // The iris, pupil, limbal ring and highlight are composited with
            // one-pixel smooth edges (a camera pixel integrates over its area):
            // point-sampled hard edges would flicker under sub-pixel gaze
            // motion, texture "noise" no real video has.
            let t = ((x - ecx) / ehw) as f32;
            let sclera = scale([0.93, 0.9, 0.87], 1.0 - 0.25 * t * t);
            let ring = scale(IRIS, (0.8 + 0.6 * (d.clamp(0.42, 0.86) - 0.42)) as f32);
            let iris = mix(ring, scale(IRIS, 0.45), edge(0.86 * r, dp));
            let iris = mix([0.04, 0.03, 0.03], iris, edge(0.42 * r, dp));
            let (hx, hy) = (dx + 0.32 * r, dy + 0.35 * r);
            let iris = mix(
                [0.97, 0.97, 0.97],
                iris,
                edge(0.05f64.sqrt() * r, (hx * hx + hy * hy).sqrt()),
            );
            let c = mix(iris, sclera, edge(r, dp));
            scale(c, lidsh)
        });
        // Lid crease above, lash line on the upper lid, soft lower lid line.
        let upper: Vec<P2> = idx[..4].iter().map(|&i| lm[i]).collect();
        let lower: Vec<P2> = [idx[3], idx[4], idx[5], idx[0]]
            .iter()
            .map(|&i| lm[i])
            .collect();
        let open = ((lm[idx[5]][1] - lm[idx[1]][1]) / (0.11 * u)).clamp(0.0, 1.0);
        let crease: Vec<P2> = upper
            .iter()
            .enumerate()
            .map(|(j, p)| {
                add(
                    *p,
                    [
                        0.0,
                        -(0.025 + 0.035 * open) * u * if j == 0 || j == 3 { 0.5 } else { 1.0 },
                    ],
                )
            })
            .collect();
        cv.stroke(&smooth_open(&crease, 3), &[0.015 * u], SHADOW, 0.35, false);
        cv.stroke(&smooth_open(&lower, 3), &[0.012 * u], SHADOW, 0.3, false);
        cv.stroke(
            &smooth_open(&upper, 3),
            &[0.01 * u, 0.016 * u, 0.016 * u, 0.008 * u],
            [0.1, 0.06, 0.05],
            0.95,
            true,
        );
    }

    // Brows.
    for idx in [[17usize, 18, 19, 20, 21], [26, 25, 24, 23, 22]] {
        let pts: Vec<P2> = idx.iter().map(|&i| lm[i]).collect();
        let pts = smooth_open(&pts, 3);
        let n = pts.len();
        let hw: Vec<f64> = (0..n)
            .map(|j| {
                let t = j as f64 / (n - 1) as f64;
                (0.012 + 0.022 * t.powf(0.7)) * u
            })
            .collect();
        cv.stroke(&pts, &hw, BROW, 0.9, true);
    }

    // Lips and mouth interior.
    let outer: Vec<P2> = (48..60).map(|i| lm[i]).collect();
    let outer = smooth_closed(&outer, 3);
    let (ml, mr) = (lm[48], lm[54]);
    let mcx = 0.5 * (ml[0] + mr[0]);
    let mhw = 0.5 * (mr[0] - ml[0]).abs().max(1.0);
    let inner_up: Vec<P2> = (60..65).map(|i| lm[i]).collect();
    let upper_line = smooth_open(&inner_up, 3);
    cv.fill(&outer, 1.0, |x, y| {
        let (d, sp) = sh.at(x, y);
        let mid = y_at(&upper_line, x);
        let lower = y > mid;
        let f = if lower {
            0.52 + 0.55 * d
        } else {
            0.42 + 0.45 * d
        };
        let hl = if lower { 0.1 * sp + 0.05 } else { 0.02 * sp };
        [
            LIPS[0] * f + hl,
            LIPS[1] * f + hl * 0.8,
            LIPS[2] * f + hl * 0.8,
        ]
    });
    let inner: Vec<P2> = (60..68).map(|i| lm[i]).collect();
    let inner_s = smooth_closed(&inner, 3);
    let ut = &face.upper_teeth;
    let lt = &face.lower_teeth;
    let bottom = lm[66][1];
    let gap_h = (lm[66][1] - lm[62][1]).max(1e-3);
    cv.fill(&inner_s, 1.0, |x, y| {
        let sx = ((x - mcx) / mhw).abs();
        let dark = (1.0 - 0.6 * sx.min(1.0)) as f32;
        let tooth_gap = {
            let q = (x - mcx) / mhw * 4.0;
            let fr = (q - q.round()).abs();
            if fr < 0.08 {
                0.75
            } else {
                1.0
            }
        };
        if y < y_at(ut, x) && sx < 0.85 {
            scale([0.93, 0.9, 0.82], dark * tooth_gap)
        } else if y > y_at(lt, x) && sx < 0.75 {
            scale([0.85, 0.82, 0.75], dark * tooth_gap * 0.8)
        } else {
            let t = (((y - (bottom - 0.45 * gap_h)) / (0.45 * gap_h)).clamp(0.0, 1.0)) as f32;
            let base = [0.2, 0.05, 0.06];
            let tongue = [0.62, 0.28, 0.3];
            let c = [
                base[0] + t * (tongue[0] - base[0]) * (1.0 - sx as f32).max(0.0),
                base[1] + t * (tongue[1] - base[1]) * (1.0 - sx as f32).max(0.0),
                base[2] + t * (tongue[2] - base[2]) * (1.0 - sx as f32).max(0.0),
            ];
            scale(c, 0.5 + 0.5 * dark)
        }
    });
    let closed = (1.0 - gap_h / (0.04 * u)).clamp(0.0, 1.0) as f32;
    cv.stroke(
        &upper_line,
        &[0.012 * u],
        [0.3, 0.1, 0.1],
        0.35 + 0.45 * closed,
        false,
    );

    cv.into_image()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_coverage_is_exact_for_a_square() {
        let bg = vec![[0.0; 3]; 16 * 16];
        let mut cv = Canvas::new(16, 16, &bg);
        // Square covering pixel cells [2.5, 6.5) x [2.5, 6.5): exactly 4 x 4 pixels.
        cv.fill(
            &[[2.5, 2.5], [6.5, 2.5], [6.5, 6.5], [2.5, 6.5]],
            1.0,
            |_, _| [1.0, 1.0, 1.0],
        );
        let sum: f32 = cv.px.iter().map(|p| p[0]).sum();
        assert!((sum - 16.0).abs() < 1e-4, "{sum}");
        assert_eq!(cv.px[3 * 16 + 3][0], 1.0);
        assert_eq!(cv.px[2 * 16 + 2][0], 0.0);
        // Half-pixel offset: the edge pixels get half coverage.
        let mut cv = Canvas::new(16, 16, &bg);
        cv.fill(
            &[[3.0, 2.5], [7.0, 2.5], [7.0, 6.5], [3.0, 6.5]],
            1.0,
            |_, _| [1.0, 1.0, 1.0],
        );
        assert!((cv.px[4 * 16 + 3][0] - 0.5).abs() < 1e-4);
        let sum: f32 = cv.px.iter().map(|p| p[0]).sum();
        assert!((sum - 16.0).abs() < 1e-4, "{sum}");
    }

    #[test]
    fn splines_pass_through_their_points() {
        let pts = [[0.0, 0.0], [4.0, 1.0], [8.0, 0.0], [4.0, -3.0]];
        let c = smooth_closed(&pts, 4);
        for (k, p) in pts.iter().enumerate() {
            assert_eq!(c[4 * k], *p);
        }
        let o = smooth_open(&pts, 3);
        assert_eq!(o[0], pts[0]);
        assert_eq!(*o.last().unwrap(), pts[3]);
        assert_eq!(o[3], pts[1]);
    }
}
