//! Tracks of several clips (segments): the split, the pathlet points and
//! every model treat each clip as its own sequence, so nothing crosses a cut;
//! `jphmm track concat` and `track export`. Small sizes throughout.

mod common;

use common::scenario::synthetic_track;
use common::{jphmm, s, tmp};
use jphmm::models::{self, ModelName, TrainOptions};
use jphmm::pathlet::{pathlet_layout, pathlet_layout_in, point_lengths, synthetic, PathletSpace};
use jphmm::track::Track;

const DIMS: usize = 4;
/// Added to every value of the second clip: far beyond the range of the
/// first, so that anything built from frames of both clips lands between.
const OFFSET: f64 = 1000.0;

/// Two clips of one "person": the second lifted by [`OFFSET`].
fn two_clips(a_seconds: f64, b_seconds: f64) -> Track {
    let a = synthetic::track(a_seconds, 25.0, DIMS, 0.02, 3).track;
    let mut b = synthetic::track(b_seconds, 25.0, DIMS, 0.02, 4).track;
    b.data.iter_mut().for_each(|v| *v += OFFSET);
    Track::concat(&[a, b]).unwrap()
}

/// Which clip the values of a frame (or point) come from: `Some(0)` near 0,
/// `Some(1)` near [`OFFSET`], `None` in between (made of both clips).
fn clip_of(x: &[f64]) -> Option<usize> {
    let near = |c: f64| x.iter().all(|v| (v - c).abs() < OFFSET / 4.0);
    if near(0.0) {
        Some(0)
    } else if near(OFFSET) {
        Some(1)
    } else {
        None
    }
}

fn opts() -> TrainOptions {
    TrainOptions {
        only: ModelName::ALL.to_vec(),
        states: models::StateCounts {
            jphmm_states: 8,
            appearance_hmm_states: 8,
            pathlet_hmm_states: 8,
        },
        hmm: models::HmmFitOptions {
            iters: 5,
            ..Default::default()
        },
        ..TrainOptions::default()
    }
}

#[test]
fn split_holdout_takes_the_end_of_each_clip() {
    let t = two_clips(40.0, 20.0); // 1000 + 500 frames
    assert_eq!(t.segments, vec![0, 1000]);
    let (train, info) = models::split_holdout(&t, 0.1).unwrap();
    assert_eq!((info.train_frames, info.holdout_frames), (1350, 150));
    assert_eq!(info.segment_frames, vec![1000, 500]);
    assert_eq!(
        info.splits(),
        vec![(0..900, 900..1000), (1000..1450, 1450..1500)]
    );
    assert_eq!(train.segments, vec![0, 900]);
    assert_eq!(train.frame(899), t.frame(899));
    assert_eq!(train.frame(900), t.frame(1000));
    let held = info.holdout_part(&t);
    assert_eq!(held.segments, vec![0, 100]);
    assert_eq!(held.frame(0), t.frame(900));
    assert_eq!(held.frame(100), t.frame(1450));
    assert_eq!(held.frames(), 150);
    // the record keeps the clips; a track of one clip's record has no such field
    let json = serde_json::to_string(&info).unwrap();
    assert!(json.contains("\"segment_frames\":[1000,500]"), "{json}");
    let back: models::TrainingInfo = serde_json::from_str(&json).unwrap();
    assert_eq!(back.splits(), info.splits());
    let (_, one) = models::split_holdout(&t.segment_tracks()[0], 0.1).unwrap();
    assert!(!serde_json::to_string(&one).unwrap().contains("segment"));
    assert_eq!(one.splits(), vec![(0..900, 900..1000)]);
    // a clip too short to train on is named
    let short = Track::concat(&[t.slice(0, 2), t.slice(2, 200)]).unwrap();
    let e = models::split_holdout(&short, 0.1).unwrap_err().to_string();
    assert!(e.contains("segment 0") && e.contains("2 frames"), "{e}");
}

#[test]
fn no_point_or_pathlet_spans_two_clips() {
    let t = two_clips(40.0, 30.0);
    let (space, pts) = PathletSpace::fit(&t, 5, 0.99, Some(8), None, None).unwrap();
    let p = space.point_dim();
    let lengths = point_lengths(&t);
    assert_eq!(lengths, vec![999, 749]);
    assert_eq!(pts.len(), (999 + 749) * p);
    // the arc-length resampling runs inside each clip: no point between them
    for (i, x) in pts.chunks(p).enumerate() {
        assert_eq!(
            clip_of(&x[..DIMS]),
            Some(usize::from(i >= 999)),
            "point {i}"
        );
    }
    // every pathlet of every offset lies inside one clip
    for (start, count) in pathlet_layout_in(&lengths, 5, true, 1) {
        let end = start + count * 5;
        assert!(
            end <= 999 || start >= 999,
            "pathlets {start}..{end} span the cut"
        );
    }
    assert_eq!(
        pathlet_layout_in(&[999], 5, true, 2),
        pathlet_layout(999, 5, true, 2)
    );
    // the variance weighting keeps the clips apart too
    let (ws, wpts) = PathletSpace::fit(&t, 5, 0.99, Some(8), None, Some(1.0)).unwrap();
    assert_eq!(wpts.len(), (999 + 749) * p);
    assert_eq!(ws.points(&t).unwrap().len(), wpts.len());
    // and so does every long pathlet: each decodes to points of one clip
    let seqs = space.pathlets_in(&pts, &lengths, true, 2);
    let long = seqs.long();
    assert_eq!(seqs.lengths.len(), 10);
    for i in 0..long.len() {
        let x = space.decode_sequence(long.row(i));
        let clips: Vec<Option<usize>> = x.chunks(p).map(|q| clip_of(&q[..DIMS])).collect();
        assert!(
            clips.iter().all(|c| c.is_some() && *c == clips[0]),
            "long pathlet {i} decodes to {clips:?}"
        );
    }
}

#[test]
fn models_trained_on_two_clips_never_play_across_the_cut() {
    let t = two_clips(60.0, 60.0);
    let trained = models::train_all(&t, &opts(), &|_| {}).expect("training works");
    assert_eq!(trained.models.len(), ModelName::ALL.len());
    for m in &trained.models {
        assert_eq!(m.training().segment_frames, vec![1500, 1500]);
        for seed in 0..6 {
            let g = m.generate(30.0, seed).unwrap();
            let first = clip_of(g.frame(0));
            for (k, f) in g.rows().enumerate() {
                let c = clip_of(f);
                assert!(
                    c.is_some() && c == first,
                    "{}: seed {seed}, frame {k} is {c:?} after a start in {first:?}",
                    m.name()
                );
            }
        }
    }
}

#[test]
fn gcv_over_clips_sums_the_clips() {
    use jphmm::pathlet::spline::{whittaker_gcv, whittaker_gcv_in};
    let t = two_clips(20.0, 12.0);
    let (a, b) = (&t.data[..500 * DIMS], &t.data[500 * DIMS..]);
    let (_, ga) = whittaker_gcv(a, DIMS);
    let (_, gb) = whittaker_gcv(b, DIMS);
    let (_, both) = whittaker_gcv_in(&t.data, DIMS, &t.segment_lengths());
    for ((x, y), z) in ga.iter().zip(&gb).zip(&both) {
        assert!((x.rss + y.rss - z.rss).abs() <= 1e-9 * z.rss.max(1e-12));
        assert!((x.edf + y.edf - z.edf).abs() <= 1e-9 * z.edf);
    }
    // one segment is the plain criterion
    let (one, _) = whittaker_gcv_in(a, DIMS, &[500]);
    assert_eq!(one.rho, whittaker_gcv(a, DIMS).0.rho);
}

#[test]
fn track_concat_joins_clips_and_refuses_other_spaces() {
    let dir = tmp();
    let a = synthetic_track(dir.path().join("a.track"), 4.0, DIMS, 1);
    let b = synthetic_track(dir.path().join("b.track"), 2.0, DIMS, 2);
    let ab = dir.path().join("ab.track");
    let run = jphmm(["track", "concat", s(&a), s(&b), "--out", s(&ab)]).ok();
    assert!(
        run.stdout.contains("2 segments ([100, 50] frames)"),
        "{run}"
    );
    let t = Track::read(&ab).unwrap();
    assert_eq!((t.frames(), t.segments.clone()), (150, vec![0, 100]));
    // a segmented track joins as its segments
    let aba = dir.path().join("aba.track");
    jphmm(["track", "concat", s(&ab), s(&a), "--out", s(&aba)]).ok();
    assert_eq!(Track::read(&aba).unwrap().segments, vec![0, 100, 150]);
    // export keeps the clips
    let csv = dir.path().join("ab.csv");
    jphmm(["track", "export", s(&ab), "--csv", s(&csv)]).ok();
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("frame,segment,c0,"), "{text:.40}");
    assert!(text.lines().nth(101).unwrap().starts_with("100,1,"));

    // other columns, another AAM, a missing file: one line naming the file
    let wide = synthetic_track(dir.path().join("wide.track"), 2.0, DIMS + 1, 3);
    jphmm(["track", "concat", s(&a), s(&wide), "--out", s(&ab)])
        .refused(&["wide.track", "columns"]);
    let mut other = Track::read(&b).unwrap();
    other.aam_id = "0123456789abcdef".into();
    let other_p = dir.path().join("other.track");
    other.write(&other_p).unwrap();
    jphmm(["track", "concat", s(&a), s(&other_p), "--out", s(&ab)])
        .refused(&["other.track", "AAM"]);
    jphmm(["track", "concat", s(&a), "nowhere.track", "--out", s(&ab)]).refused(&["nowhere.track"]);
    // the failed runs left the earlier result alone
    assert_eq!(Track::read(&ab).unwrap().segments, vec![0, 100]);
    // a file with a bad segment list is refused naming it
    let bytes = std::fs::read(&ab).unwrap();
    let hlen = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[16..16 + hlen]).unwrap();
    let bad_header = header.replace("\"segments\":[0,100]", "\"segments\":[0,150]");
    let mut bad = bytes[..12].to_vec();
    bad.extend_from_slice(&(bad_header.len() as u32).to_le_bytes());
    bad.extend_from_slice(bad_header.as_bytes());
    bad.extend_from_slice(&bytes[16 + hlen..]);
    let bad_p = dir.path().join("bad.track");
    std::fs::write(&bad_p, bad).unwrap();
    jphmm(["track", "export", s(&bad_p), "--csv", s(&csv)]).refused(&["bad.track", "segments"]);
}
