//! `jphmm serve` over HTTP, driven by a scripted client on loopback: a full
//! session, idempotent retries, refusals (out of order, wrong secret,
//! completed subject, traversal, oversized bodies, missing token), resume
//! after a reload and after a server kill, and the stimuli's pixels against
//! the desktop's render.

mod serve_common;

use jphmm::results::{read_session_csv, SessionMeta, SessionMode, Side};
use jphmm::serve::client::request;
use jphmm::serve::stimulus::unpack;
use jphmm::session::schedule::Schedule;
use jphmm::session::Pool;
use serve_common::*;

fn start(s: &jphmm::serve::bench::ServerProcess, subject: &str) -> serde_json::Value {
    let r = post(s, "/api/start", &start_body(subject));
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    r.json()
}

#[test]
fn full_session_by_a_scripted_client() {
    let a = quick_area();
    let e = a.load();
    let s = a.serve();
    let ex = get(&s, "/api/experiment").json();
    assert_eq!(ex["fps"], 25.0);
    assert_eq!(ex["frames"], 50);
    assert_eq!(ex["consent"], "I agree to take part.");
    assert_eq!(ex["frame_width"], 96);
    // The page and its assets, with nothing from other hosts.
    let page = get(&s, "/");
    assert_eq!(page.status, 200);
    let html = String::from_utf8_lossy(&page.body);
    assert!(html.contains("/app.js") && !html.contains("http"), "{html}");
    assert!(page
        .header("content-security-policy")
        .unwrap()
        .contains("default-src 'self'"));
    assert_eq!(get(&s, "/app.js").status, 200);
    assert_eq!(get(&s, "/style.css").status, 200);

    let st = start(&s, "P01");
    assert_eq!(st["next"], 0);
    assert_eq!(st["resumed"], false);
    let secret = st["secret"].as_str().unwrap().to_string();
    assert_eq!(secret.len(), 64);
    let trials = st["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 9);
    assert_eq!(trials[0]["block"], "practice");
    assert_eq!(trials[0]["break_after"], 10.0);
    assert_eq!(trials[0]["after_practice"], true);
    assert_eq!(trials[4]["break_after"], 5.0);
    assert_eq!(trials[8]["break_after"], 0.0);
    for n in 1..=9u32 {
        let r = post(&s, "/api/trial", &trial_body(&secret, n, 50));
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        let j = r.json();
        assert_eq!(j["next"], n);
        assert_eq!(j["duplicate"], false);
        assert_eq!(j["completed"], n == 9);
        if n == 9 {
            assert_eq!(j["completion_code"], "QUICK-DONE");
        }
    }
    // The files are the desktop's, rows in the schedule rebuilt from the sidecar's seed.
    let dir = a.results_dir();
    let csv = only(&dir, "csv");
    let meta = SessionMeta::read(&only(&dir, "json")).unwrap();
    assert!(meta.completed);
    assert_eq!(meta.mode, SessionMode::Online);
    assert_eq!(meta.subject, "P01");
    assert_eq!(meta.measured_refresh_hz, Some(60.0));
    let o = meta.online.as_ref().unwrap();
    assert_eq!(o.user_agent, "test-agent/1.0");
    assert_eq!(
        (o.window_width, o.window_height, o.fullscreen),
        (1280, 800, true)
    );
    assert_eq!(o.study_id.as_deref(), Some("STUDY1"));
    assert_eq!(o.prolific_session_id.as_deref(), Some("SESS1"));
    assert_eq!(o.hidden_trials, vec![2]);
    assert!(meta.ended_unix_ms.is_some());
    let pool = Pool::open(&e, &a.stimuli).unwrap();
    let sched = Schedule::new(&e, &pool.manifest, meta.schedule_seed).unwrap();
    let rows = read_session_csv(&csv).unwrap();
    assert_eq!(rows.len(), 9);
    for (i, r) in rows.iter().enumerate() {
        assert!(sched.trials[i].matches(r), "row {i}");
        // The page sees blinded ids only, never the model-naming manifest ids.
        let left = trials[i]["left"].as_str().unwrap();
        assert!(!left.contains("jphmm") && !left.contains("hmm"), "{left}");
        assert_eq!(
            left,
            jphmm::serve::stimulus::public_id(&pool.manifest_hash, &sched.trials[i].left_stimulus)
        );
        let n = i as u32 + 1;
        if n % 4 == 0 {
            assert_eq!((r.response, r.rt_ms, r.chose_jphmm), (None, None, None));
        } else {
            assert_eq!(r.response, Some(Side::Left));
            assert_eq!(r.rt_ms, Some(512.5));
            assert_eq!(
                r.chose_jphmm,
                Some(sched.trials[i].jphmm_side == Side::Left)
            );
        }
        assert_eq!((r.frames_shown, r.frames_dropped), (49, 1));
        assert_eq!(r.onset_unix_ms, 1_800_000_000_000 + u64::from(n) * 5000);
        assert_eq!(r.playback_ms, Some(2001.5));
    }
    // The analysis reads the online session like a desktop one.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jphmm"))
        .arg("analyse")
        .arg(&dir)
        .env("JPHMM_NO_PROGRESS", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A completed subject gets no second session.
    let r = post(&s, "/api/start", &start_body("P01"));
    assert_refused(&r, "completed subject");
    assert_eq!(
        (r.status, r.json()["code"].as_str()),
        (409, Some("completed"))
    );
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2, "no new files");
    // The finished session's secret writes nothing more.
    let r = post(&s, "/api/trial", &trial_body(&secret, 9, 50));
    assert_refused(&r, "secret of a completed session");
}

#[test]
fn stimuli_are_the_desktop_render_within_jpeg_error() {
    let a = quick_area();
    let e = a.load();
    let s = a.serve();
    let pool = Pool::open(&e, &a.stimuli).unwrap();
    let id = "jphmm-002";
    // Manifest ids are not served: they would tell the participant the model.
    assert_eq!(get(&s, &format!("/api/stimulus/{id}")).status, 404);
    let public = jphmm::serve::stimulus::public_id(&pool.manifest_hash, id);
    let r = get(&s, &format!("/api/stimulus/{public}"));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/x-jphmm-frames"));
    let (w, h, frames) = unpack(&r.body).unwrap();
    assert_eq!((w, h, frames.len()), (96, 96, 50));
    let clip = jphmm::session::player::load_clip(&a.aam, &pool, id, 50).unwrap();
    for k in [0, 17, 49] {
        let got = image::load_from_memory(frames[k]).unwrap().to_rgb8();
        let want = &clip.frames[k];
        let mse: f64 = got
            .as_raw()
            .iter()
            .zip(want.as_raw())
            .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
            .sum::<f64>()
            / want.as_raw().len() as f64;
        let psnr = 10.0 * (255.0f64 * 255.0 / mse.max(1e-9)).log10();
        assert!(psnr > 32.0, "frame {k}: PSNR {psnr:.1} dB");
    }
    // The second request is the cached bytes.
    assert_eq!(get(&s, &format!("/api/stimulus/{public}")).body, r.body);
    // The server rendered the pool into its disk cache before it listened, so
    // a restart reads the same bytes instead of rendering again.
    let disk = jphmm::serve::stimulus::disk_path(&pool, id, 50);
    assert_eq!(std::fs::read(&disk).unwrap(), r.body, "{}", disk.display());
    for e in &pool.manifest.stimuli {
        assert!(
            jphmm::serve::stimulus::disk_path(&pool, &e.id, 50).is_file(),
            "{}",
            e.id
        );
    }
}

#[test]
fn retries_are_idempotent_and_order_is_enforced() {
    let a = quick_area();
    let s = a.serve();
    let st = start(&s, "P02");
    let secret = st["secret"].as_str().unwrap();
    assert_eq!(
        post(&s, "/api/trial", &trial_body(secret, 1, 50)).status,
        200
    );
    // The same trial again (an ack lost on the way): success, nothing written.
    let r = post(&s, "/api/trial", &trial_body(secret, 1, 50));
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["duplicate"], true);
    assert_eq!(r.json()["next"], 1);
    // A trial ahead of the file is refused.
    let r = post(&s, "/api/trial", &trial_body(secret, 3, 50));
    assert_refused(&r, "out of order");
    assert_eq!(
        (r.status, r.json()["code"].as_str()),
        (409, Some("out_of_order"))
    );
    // A wrong secret is refused, and so is an impossible row.
    let r = post(&s, "/api/trial", &trial_body(&"0".repeat(64), 2, 50));
    assert_eq!(r.status, 403);
    assert_refused(&r, "wrong secret");
    let mut b = trial_body(secret, 2, 50);
    b["frames_shown"] = 50.into();
    assert_refused(&post(&s, "/api/trial", &b), "frames not adding up");
    let mut b = trial_body(secret, 2, 50);
    b["response"] = "up".into();
    assert_refused(&post(&s, "/api/trial", &b), "bad side");
    let mut b = trial_body(secret, 2, 50);
    b["rt_ms"] = 1e9.into();
    assert_refused(&post(&s, "/api/trial", &b), "rt beyond the window");
    let mut b = trial_body(secret, 2, 50);
    b["evil"] = 1.into();
    assert_refused(&post(&s, "/api/trial", &b), "unknown field");
    assert_refused(
        &post_raw(&s, "/api/trial", b"{\"secret\":"),
        "truncated JSON",
    );
    assert_refused(&post_raw(&s, "/api/trial", b"\xff\xfe"), "not JSON");
    assert_refused(&post_raw(&s, "/api/trial", b"[]"), "not an object");
    assert_refused(&get(&s, "/api/trial"), "wrong method");
    let rows = read_session_csv(&only(&a.results_dir(), "csv")).unwrap();
    assert_eq!(rows.len(), 1, "only trial 1 was written, once");
    let r = post(&s, "/api/trial", &trial_body(secret, 2, 50));
    assert_eq!(r.status, 200);
    assert_eq!(
        read_session_csv(&only(&a.results_dir(), "csv"))
            .unwrap()
            .len(),
        2
    );
}

#[test]
fn reload_resumes_with_the_same_schedule_and_a_new_secret() {
    let a = quick_area();
    let s = a.serve();
    let st = start(&s, "P03");
    let old = st["secret"].as_str().unwrap().to_string();
    for n in 1..=3 {
        assert_eq!(post(&s, "/api/trial", &trial_body(&old, n, 50)).status, 200);
    }
    let again = start(&s, "P03");
    assert_eq!(again["next"], 3);
    assert_eq!(again["resumed"], true);
    assert_eq!(again["trials"], st["trials"], "same schedule");
    assert_eq!(again["session"], st["session"]);
    let new = again["secret"].as_str().unwrap();
    assert_ne!(new, old);
    // The older page can no longer write.
    assert_eq!(post(&s, "/api/trial", &trial_body(&old, 4, 50)).status, 403);
    assert_eq!(post(&s, "/api/trial", &trial_body(new, 4, 50)).status, 200);

    // A killed and restarted server continues from the rows on disk.
    let addr = s.addr.to_string();
    s.kill();
    let s = a.serve_on(&addr);
    assert_eq!(
        post(&s, "/api/trial", &trial_body(new, 5, 50)).status,
        403,
        "secrets do not survive a restart"
    );
    let third = start(&s, "P03");
    assert_eq!(third["next"], 4);
    assert_eq!(third["resumed"], true);
    assert_eq!(third["trials"], st["trials"]);
    let secret = third["secret"].as_str().unwrap();
    for n in 5..=9 {
        assert_eq!(
            post(&s, "/api/trial", &trial_body(secret, n, 50)).status,
            200
        );
    }
    let rows = read_session_csv(&only(&a.results_dir(), "csv")).unwrap();
    assert_eq!(
        rows.iter().map(|r| r.trial).collect::<Vec<_>>(),
        (1..=9).collect::<Vec<_>>()
    );
    assert_eq!(start_status(&s, "P03"), 409);
}

fn start_status(s: &jphmm::serve::bench::ServerProcess, subject: &str) -> u16 {
    post(s, "/api/start", &start_body(subject)).status
}

#[test]
fn hostile_parameters_are_refused() {
    let a = quick_area();
    let s = a.serve();
    let token = s.token.clone();
    // Stimulus ids: only manifest ids, never paths.
    for target in [
        "/api/stimulus/..%2Fmanifest.json",
        "/api/stimulus/..%2F..%2F..%2Fetc%2Fpasswd",
        "/api/stimulus/%2Fetc%2Fpasswd",
        "/api/stimulus/tracks%2Fjphmm-000.track",
        "/api/stimulus/..",
        "/api/stimulus/../manifest.json",
        "/api/stimulus/jphmm-000/../../manifest.json",
        "/api/stimulus/%00",
        "/api/stimulus/%ff",
        "/../../etc/passwd",
        "/..%2F..%2Fetc%2Fpasswd",
        "//etc/passwd",
        "/app.js/../../Cargo.toml",
        "/stimuli/quick/manifest.json",
        "/results",
    ] {
        let r = get(&s, target);
        assert_refused(&r, target);
        assert!(
            !String::from_utf8_lossy(&r.body).contains("root:"),
            "{target}"
        );
    }
    // Participant ids and the other start fields.
    for subject in [
        "../x",
        "..",
        "a/b",
        "/etc/passwd",
        "a\\b",
        ".hidden",
        "a\u{0}b",
        "",
        "C:evil",
        "%2e%2e",
    ] {
        let r = post(&s, "/api/start", &start_body(subject));
        if subject == "%2e%2e" {
            // Not a path once it reaches the server: a literal (harmless) id.
            assert_eq!(r.status, 200);
            continue;
        }
        assert_refused(&r, subject);
    }
    let mut b = start_body("ok1");
    b["study_id"] = "x\ny".into();
    assert_refused(&post(&s, "/api/start", &b), "study id with a newline");
    let mut b = start_body("ok1");
    b["session_id"] = "s".repeat(500).into();
    assert_refused(&post(&s, "/api/start", &b), "long session id");
    let mut b = start_body("ok1");
    b["refresh_hz"] = (-5.0).into();
    assert_refused(&post(&s, "/api/start", &b), "negative refresh rate");
    // Experimenter token in hostile forms.
    for t in ["..%2F..%2Fetc%2Fpasswd", "%00", "", &token[..10]] {
        assert_refused(&get(&s, &format!("/api/results.zip?token={t}")), t);
    }
    // Nothing escaped the results directory; only the harmless id has files.
    let names: Vec<String> = std::fs::read_dir(a.results_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| n.starts_with("%2e%2e_")), "{names:?}");
    assert!(!a.results.join("x").exists() && !a.tmp.path().join("x_").exists());
}

#[test]
fn oversized_bodies_are_refused() {
    let a = quick_area();
    let s = a.serve();
    let st = start(&s, "P05");
    // The server answers 413 and closes without reading the rest of the body,
    // so the connection may be reset before its answer is read: either is a
    // refusal, and nothing may be recorded.
    let refused = |target: &str, b: &serde_json::Value, what: &str| match request(
        s.addr,
        "POST",
        target,
        Some(b.to_string().as_bytes()),
        T,
    ) {
        Ok(r) => {
            assert_eq!(r.status, 413, "{what}");
            assert_refused(&r, what);
        }
        Err(e) => assert!(
            matches!(
                e.kind(),
                std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset
            ),
            "{what}: {e}"
        ),
    };
    let mut b = trial_body(st["secret"].as_str().unwrap(), 1, 50);
    b["padding"] = "x".repeat(100_000).into();
    refused("/api/trial", &b, "oversized trial");
    let mut b = start_body("P06");
    b["user_agent"] = "x".repeat(1_000_000).into();
    refused("/api/start", &b, "oversized start");
    assert_eq!(
        read_session_csv(&only(&a.results_dir(), "csv"))
            .unwrap()
            .len(),
        0
    );
}

#[test]
fn the_experimenter_page_needs_its_token() {
    let a = quick_area();
    let s = a.serve();
    for p in ["/experimenter", "/api/progress", "/api/results.zip"] {
        let r = get(&s, p);
        assert_eq!(r.status, 401, "{p}");
        assert_refused(&r, p);
        let r = get(&s, &format!("{p}?token=wrong"));
        assert_eq!(r.status, 403, "{p}");
        assert_refused(&r, p);
    }
    let st = start(&s, "P07");
    assert_eq!(
        post(
            &s,
            "/api/trial",
            &trial_body(st["secret"].as_str().unwrap(), 1, 50)
        )
        .status,
        200
    );
    let q = format!("?token={}", s.token);
    let page = get(&s, &format!("/experimenter{q}"));
    assert_eq!(page.status, 200);
    assert!(String::from_utf8_lossy(&page.body).contains("/api/results.zip"));
    let p = get(&s, &format!("/api/progress{q}")).json();
    assert_eq!(p["experiment"], "quick");
    let rows = p["sessions"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["subject"], "P07");
    assert_eq!(rows[0]["trials_done"], 1);
    assert_eq!(rows[0]["trials_planned"], 9);
    assert_eq!(rows[0]["completed"], false);
    assert_eq!(rows[0]["mode"], "online");
    let z = get(&s, &format!("/api/results.zip{q}"));
    assert_eq!(z.status, 200);
    assert_eq!(z.header("content-type"), Some("application/zip"));
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(z.body)).unwrap();
    let mut names: Vec<String> = (0..zip.len())
        .map(|i| zip.by_index(i).unwrap().name().to_string())
        .collect();
    names.sort();
    assert_eq!(names.len(), 2);
    assert!(
        names[0].starts_with("quick/P07_") && names[0].ends_with(".csv"),
        "{names:?}"
    );
    let csv = only(&a.results_dir(), "csv");
    let mut inside = String::new();
    std::io::Read::read_to_string(&mut zip.by_name(&names[0]).unwrap(), &mut inside).unwrap();
    assert_eq!(inside, std::fs::read_to_string(csv).unwrap());
}

#[test]
fn bad_inputs_are_refused_before_listening() {
    let a = quick_area();
    // A pool built for another version of the file.
    let changed = std::fs::read_to_string(&a.experiment)
        .unwrap()
        .replace("subjects = 2", "subjects = 3");
    std::fs::write(&a.experiment, changed).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jphmm"))
        .arg("serve")
        .arg("--experiment")
        .arg(&a.experiment)
        .arg("--stimuli")
        .arg(&a.stimuli)
        .arg("--results")
        .arg(&a.results)
        .args(["--bind", "127.0.0.1:0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: ") && err.contains("different version"),
        "{err}"
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("listening"));
}
