// The participant's page of `jphmm serve`: consent, browser check,
// instructions, then the desktop session's protocol (practice, break, blocks,
// rests), each trial's row sent the moment the trial ends.
//
// Timing (as on the desktop, docs/session.md):
// * both stimuli are drawn into ONE canvas in the same requestAnimationFrame
//   callback; frame k is shown from t0 + k/fps, t0 the first callback of
//   playback; a frame never drawn counts as dropped;
// * the next trial's two stimuli are fetched and decoded (createImageBitmap)
//   during the current response window and neutral interval; playback starts
//   only when both are decoded;
// * rt_ms is measured with event timestamps (performance.now's clock) from the
//   response window's onset; onset_unix_ms is performance.timeOrigin + t0.
// The server reveals the schedule a trial at a time (each answer names the
// next trial and the one after, their stimuli under ids blinded per trial and
// side). Unsent trials are kept in localStorage and retried with backoff.
// Only one window runs a session: a page whose session was continued in
// another window says so and stops.
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);
  const subject = params.get("PROLIFIC_PID") || params.get("subject") || "";
  const studyId = params.get("STUDY_ID");
  const prolificSession = params.get("SESSION_ID");
  const FRAME_TOLERANCE = 1e-3;
  const GAP = 32;

  // What tests and the experimenter can inspect (no stimulus ids).
  const state = { phase: "loading", trial: null, frame: null, next: null, error: null, refreshHz: null };
  window.jphmmState = state;

  let exp = null;       // /api/experiment
  let session = null;   // /api/start: secret, session, total
  let completion = null;
  let halted = false;   // the page has stopped for good (error, another window)
  const known = new Map(); // trial number -> the trial as revealed by the server
  const queueKey = () => "jphmm:" + exp.name + ":" + subject + ":queue";

  // ---------- screens ----------
  function show(title, text, buttons) {
    state.phase = state.phase === "loading" ? "message" : state.phase;
    $("trial").classList.add("hidden");
    $("message").classList.remove("hidden");
    $("message-title").textContent = title;
    const t = $("message-text");
    t.textContent = "";
    if (text instanceof Node) t.appendChild(text); else t.textContent = text || "";
    const b = $("message-buttons");
    b.textContent = "";
    for (const [label, fn, id] of buttons || []) {
      const el = document.createElement("button");
      el.type = "button";
      el.textContent = label;
      if (id) el.id = id;
      el.addEventListener("click", fn, { once: true });
      b.appendChild(el);
    }
    const first = b.querySelector("button");
    if (first) first.focus();
  }
  class Halted extends Error {}
  function halt(phase, title, text) {
    if (halted) return;
    halted = true;
    state.phase = phase;
    $("net").classList.add("hidden");
    if (document.fullscreenElement) document.exitFullscreen().catch(() => {});
    show(title, text, []);
  }
  function fail(msg) {
    state.error = msg;
    halt("error", "Sorry, the experiment cannot continue", msg);
  }
  function superseded() {
    halt("superseded", "This session continued in another window",
      "The experiment was opened again in another window or tab, which now runs it. " +
      "Please close this window and continue in the other one.");
  }
  function codeBox(lead, c) {
    const box = document.createElement("div");
    box.appendChild(document.createTextNode(lead));
    if (c && c.completion_code) {
      box.appendChild(document.createElement("br"));
      box.appendChild(document.createTextNode("Your completion code:"));
      const code = document.createElement("div");
      code.className = "code";
      code.id = "completion-code";
      code.textContent = c.completion_code;
      box.appendChild(code);
    }
    if (c && c.completion_url) {
      const a = document.createElement("a");
      a.href = c.completion_url;
      a.id = "completion-link";
      a.textContent = "Return to the study site";
      box.appendChild(document.createElement("br"));
      box.appendChild(a);
    }
    return box;
  }
  function alreadyCompleted(c) {
    try { localStorage.removeItem(queueKey()); } catch (_) { /* ignore */ }
    halt("already_completed", "Already completed",
      codeBox("You have already completed this experiment. Thank you!", c));
  }
  const clickOnce = (title, text, label, id) =>
    new Promise((resolve) => show(title, text, [[label, resolve, id]]));

  // ---------- HTTP ----------
  async function api(method, path, body) {
    const r = await fetch(path, {
      method,
      headers: body ? { "Content-Type": "application/json" } : {},
      body: body ? JSON.stringify(body) : undefined,
      cache: "no-store",
    });
    let j = null;
    try { j = await r.json(); } catch (_) { j = null; }
    return { status: r.status, body: j };
  }
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  const errorText = (r) => (r.body && r.body.error) || ("HTTP " + r.status);

  // ---------- the revealed schedule ----------
  function learn(trials) {
    for (const t of trials || []) {
      const fresh = !known.has(t.trial) || known.get(t.trial).left !== t.left;
      known.set(t.trial, t);
      if (fresh && state.trial !== null && t.trial > state.trial) preload(t.trial);
    }
  }
  // Trial n as revealed by the server: waits for the acknowledgement that
  // reveals it (the page runs at most one trial ahead of the server).
  async function trialInfo(n) {
    let waited = 0;
    while (!known.has(n)) {
      if (halted) throw new Halted();
      if (queue().length === 0 && !sending && waited > 1000) {
        // Nothing left to send, yet the trial is unknown: ask again.
        if (!(await startSession(true))) throw new Halted();
        waited = 0;
      }
      flush();
      await sleep(100);
      waited += 100;
    }
    return known.get(n);
  }

  // ---------- stimuli ----------
  const loaded = new Map(); // blinded id -> Promise<ImageBitmap[]>
  function stale(msg) { const e = new Error(msg); e.stale = true; return e; }
  function load(id) {
    if (!loaded.has(id)) {
      const p = (async () => {
        let delay = 500;
        for (;;) {
          if (halted) throw new Halted();
          let r = null;
          try {
            r = await fetch("/api/stimulus/" + encodeURIComponent(id),
              { headers: { "X-Jphmm-Secret": session.secret }, cache: "no-store" });
          } catch (_) { r = null; }
          if (r && r.status === 200) {
            const buf = await r.arrayBuffer();
            return await decode(buf);
          }
          if (r && r.status < 500) {
            let j = null;
            try { j = await r.json(); } catch (_) { j = null; }
            if (r.status === 409 && j && j.code === "superseded") { superseded(); throw new Halted(); }
            // Unknown id or secret: the server restarted; start again for fresh ids.
            if (r.status === 403 || r.status === 404) throw stale("stimulus: HTTP " + r.status);
            throw new Error("A video could not be loaded (" + ((j && j.error) || ("HTTP " + r.status)) + ").");
          }
          await sleep(delay);
          delay = Math.min(delay * 2, 10000);
        }
      })();
      loaded.set(id, p);
      p.catch(() => loaded.delete(id));
    }
    return loaded.get(id);
  }
  async function decode(buf) {
    const v = new DataView(buf);
    const magic = String.fromCharCode(v.getUint8(0), v.getUint8(1), v.getUint8(2), v.getUint8(3));
    if (magic !== "JPF1") throw new Error("stimulus: bad format");
    const n = v.getUint32(12, true);
    let off = 16 + 4 * n;
    const jobs = [];
    for (let k = 0; k < n; k++) {
      const len = v.getUint32(16 + 4 * k, true);
      jobs.push(createImageBitmap(new Blob([new Uint8Array(buf, off, len)], { type: "image/jpeg" })));
      off += len;
    }
    return Promise.all(jobs);
  }
  // Frees every loaded stimulus except those of trials after `n`.
  function release(n) {
    const keep = [];
    for (const [k, t] of known) {
      if (k > n) keep.push(t.left, t.right); else known.delete(k);
    }
    for (const [id, p] of loaded) {
      if (!keep.includes(id)) {
        loaded.delete(id);
        p.then((frames) => frames.forEach((f) => f.close())).catch(() => {});
      }
    }
  }
  function preload(n) {
    const t = known.get(n);
    if (t) { load(t.left).catch(() => {}); load(t.right).catch(() => {}); }
  }
  // Both stimuli of trial n, decoded; after a server restart the ids are
  // fetched again with a new start.
  async function framesOf(n) {
    for (let attempt = 0; ; attempt++) {
      const t = await trialInfo(n);
      try {
        return await Promise.all([load(t.left), load(t.right)]);
      } catch (e) {
        if (!(e && e.stale) || attempt >= 3) throw e;
        if (!(await startSession(true))) throw new Halted();
      }
    }
  }

  // ---------- the send queue ----------
  let sending = false;
  let backoff = 500;
  function queue() {
    try { return JSON.parse(localStorage.getItem(queueKey()) || "[]"); } catch (_) { return []; }
  }
  function saveQueue(q) {
    try { localStorage.setItem(queueKey(), JSON.stringify(q)); } catch (_) { /* storage full or blocked */ }
  }
  function enqueue(row) {
    const q = queue();
    if (!q.some((r) => r.trial === row.trial)) q.push(row);
    saveQueue(q);
    flush();
  }
  let flushWaiters = [];
  async function flush() {
    if (sending || halted) return;
    sending = true;
    try {
      for (;;) {
        const q = queue();
        if (q.length === 0 || halted) break;
        let r;
        try {
          r = await api("POST", "/api/trial", Object.assign({ secret: session.secret }, q[0]));
        } catch (_) {
          r = { status: 0, body: null };
        }
        if (r.status === 200) {
          backoff = 500;
          $("net").classList.add("hidden");
          saveQueue(queue().filter((x) => x.trial !== q[0].trial));
          state.next = r.body.next;
          learn(r.body.trials);
          if (r.body.completed) completion = r.body;
          continue;
        }
        if (r.status === 409 && r.body && r.body.code === "superseded") {
          superseded();
          return;
        }
        if (r.status === 403 && r.body && r.body.code === "bad_secret") {
          // The server restarted: start again (same session), then resend.
          const s = await startSession(true);
          if (!s) return;
          if (s.completed) break;
          continue;
        }
        if (r.status >= 400 && r.status < 500) {
          fail("Your answer could not be saved (" + errorText(r) + "). Please close this window.");
          return;
        }
        $("net").classList.remove("hidden");
        await sleep(backoff);
        backoff = Math.min(backoff * 2, 10000);
      }
    } finally {
      sending = false;
      const w = flushWaiters; flushWaiters = [];
      w.forEach((f) => f());
    }
  }
  async function drained() {
    while (queue().length > 0) {
      await new Promise((r) => { flushWaiters.push(r); flush(); });
      if (halted) return;
      if (queue().length > 0) await sleep(200);
    }
  }

  // ---------- browser check ----------
  function measureRefresh(n) {
    return new Promise((resolve) => {
      const ts = [];
      function f(t) {
        ts.push(t);
        if (ts.length > n) {
          const d = [];
          for (let i = 1; i < ts.length; i++) d.push(ts[i] - ts[i - 1]);
          d.sort((a, b) => a - b);
          resolve(1000 / d[Math.floor(d.length / 2)]);
        } else requestAnimationFrame(f);
      }
      requestAnimationFrame(f);
    });
  }
  function needed() {
    const w = Math.max(exp.min_window_width || 0, 2 * exp.frame_width + 3 * GAP);
    const h = Math.max(exp.min_window_height || 0, exp.frame_height + 120);
    return [w, h];
  }
  async function browserCheck() {
    for (;;) {
      state.phase = "check";
      show("Checking your display…", "Please wait a moment.", []);
      const hz = await measureRefresh(90);
      state.refreshHz = hz;
      const [w, h] = needed();
      const problems = [];
      if (hz < exp.fps * 0.98) {
        problems.push("Your display shows " + hz.toFixed(1) + " frames per second, but the videos play at " +
          exp.fps + " frames per second. Please use another display or browser.");
      }
      if (innerWidth < w || innerHeight < h) {
        problems.push("Your browser window is " + innerWidth + " × " + innerHeight +
          " pixels; this experiment needs at least " + w + " × " + h +
          ". Please enlarge the window (or use a larger screen).");
      }
      if (problems.length === 0) return hz;
      state.phase = "check_failed";
      await clickOnce("Your browser cannot show this experiment yet", problems.join("\n\n"), "Check again", "recheck");
    }
  }

  // ---------- session ----------
  // Before consent: has this participant already completed? (Other answers
  // are learnt again at the start.)
  async function completedBefore() {
    let r;
    try { r = await api("POST", "/api/status", { subject }); } catch (_) { return false; }
    if (r.status === 409 && r.body && r.body.code === "completed") {
      if (queue().length > 0) return false; // our last answer's acknowledgement was lost
      alreadyCompleted(r.body);
      return true;
    }
    if (r.status >= 400 && r.status < 500) {
      fail(errorText(r));
      return true;
    }
    return false;
  }
  async function startSession(quiet) {
    let delay = 500;
    for (;;) {
      if (halted) return null;
      let r;
      try {
        r = await api("POST", "/api/start", {
          subject,
          study_id: studyId,
          session_id: prolificSession,
          user_agent: navigator.userAgent,
          refresh_hz: state.refreshHz,
          window_width: innerWidth,
          window_height: innerHeight,
          screen_width: screen.width,
          screen_height: screen.height,
          fullscreen: !!document.fullscreenElement,
        });
      } catch (_) { r = { status: 0, body: null }; }
      if (r.status === 200) {
        session = r.body;
        state.next = session.next;
        learn(session.trials);
        return session;
      }
      if (r.status === 409 && r.body && r.body.code === "completed") {
        if (quiet || queue().length > 0) {
          // Our last trial was written but its answer was lost: the session is complete.
          completion = r.body;
          saveQueue([]);
          return { completed: true };
        }
        alreadyCompleted(r.body);
        return null;
      }
      if (r.status >= 400 && r.status < 500) {
        fail(errorText(r));
        return null;
      }
      await sleep(delay);
      delay = Math.min(delay * 2, 10000);
    }
  }

  // ---------- drawing ----------
  const canvas = $("canvas");
  const ctx = canvas.getContext("2d", { alpha: false });
  function setupCanvas() {
    canvas.width = 2 * exp.frame_width + GAP;
    canvas.height = exp.frame_height;
    canvas.style.width = canvas.width + "px";
    canvas.style.height = canvas.height + "px";
    const t = $("targets");
    for (const b of t.querySelectorAll("button")) {
      b.style.width = exp.frame_width + "px";
      b.style.height = exp.frame_height + "px";
    }
  }
  function clear() {
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
  }
  function fixation() {
    clear();
    ctx.strokeStyle = "#888";
    ctx.lineWidth = 3;
    const cx = canvas.width / 2, cy = canvas.height / 2;
    ctx.beginPath();
    ctx.moveTo(cx - 12, cy); ctx.lineTo(cx + 12, cy);
    ctx.moveTo(cx, cy - 12); ctx.lineTo(cx, cy + 12);
    ctx.stroke();
  }
  function status(text, fraction) {
    $("status").style.visibility = text ? "visible" : "hidden";
    $("status-text").textContent = text;
    $("bar-fill").style.width = Math.max(0, Math.min(1, fraction)) * 100 + "%";
  }
  function showTrialScreen() {
    $("message").classList.add("hidden");
    $("trial").classList.remove("hidden");
  }

  // ---------- one trial ----------
  async function runTrial(n) {
    state.trial = n;
    state.phase = "neutral";
    showTrialScreen();
    $("targets").classList.add("hidden");
    fixation();
    status("", 0);
    const neutralEnd = performance.now() + exp.neutral_seconds * 1000;
    const info = await trialInfo(n);
    const [left, right] = await framesOf(n);
    if (halted) throw new Halted();
    preload(n + 1);
    const wait = neutralEnd - performance.now();
    if (wait > 0) await sleep(wait);
    if (halted) throw new Halted();

    // Playback: frame k from t0 + k/fps, both stimuli in one callback.
    state.phase = "playback";
    const n_frames = exp.frames;
    const shown = new Uint8Array(n_frames);
    let hidden = document.hidden;
    const onVis = () => { if (document.hidden) hidden = true; };
    document.addEventListener("visibilitychange", onVis);
    const { t0, end } = await new Promise((resolve) => {
      let t0 = null;
      function f(ts) {
        if (t0 === null) { t0 = ts; clear(); }
        const k = Math.max(0, Math.floor((ts - t0) * exp.fps / 1000 + FRAME_TOLERANCE));
        if (k < n_frames) {
          if (!shown[k]) {
            ctx.drawImage(left[k], 0, 0);
            ctx.drawImage(right[k], exp.frame_width + GAP, 0);
          }
          shown[k] = 1;
          state.frame = k;
          status("", 0);
          requestAnimationFrame(f);
        } else {
          resolve({ t0, end: ts });
        }
      }
      requestAnimationFrame(f);
    });
    document.removeEventListener("visibilitychange", onVis);
    if (halted) throw new Halted();
    state.frame = null;
    clear();
    const framesShown = shown.reduce((a, b) => a + b, 0);

    // Response window.
    state.phase = "response";
    $("targets").classList.remove("hidden");
    const onset = performance.now();
    const deadline = onset + exp.response_seconds * 1000;
    const choice = await new Promise((resolve) => {
      let done = false;
      const finish = (side, ts) => {
        if (done) return;
        done = true;
        cleanup();
        const rt = side ? Math.max(0, ts - onset) : null;
        // An answer after the window closed (an event queued behind the
        // timer) is a timeout, as the server accepts rt_ms only within it.
        resolve(side && rt <= exp.response_seconds * 1000 ? { side, rt } : null);
      };
      const onKey = (e) => {
        if (e.key === "ArrowLeft") { e.preventDefault(); finish("left", e.timeStamp); }
        else if (e.key === "ArrowRight") { e.preventDefault(); finish("right", e.timeStamp); }
      };
      const onLeft = (e) => finish("left", e.timeStamp);
      const onRight = (e) => finish("right", e.timeStamp);
      const timer = setTimeout(() => finish(null), exp.response_seconds * 1000);
      let raf = 0;
      const tick = () => {
        const left = Math.max(0, deadline - performance.now()) / 1000;
        status(left.toFixed(1) + " s", left / exp.response_seconds);
        raf = requestAnimationFrame(tick);
      };
      tick();
      function cleanup() {
        clearTimeout(timer);
        cancelAnimationFrame(raf);
        removeEventListener("keydown", onKey);
        $("choose-left").removeEventListener("click", onLeft);
        $("choose-right").removeEventListener("click", onRight);
      }
      addEventListener("keydown", onKey);
      $("choose-left").addEventListener("click", onLeft);
      $("choose-right").addEventListener("click", onRight);
    });
    $("targets").classList.add("hidden");
    status("", 0);
    if (halted) throw new Halted();
    enqueue({
      trial: n,
      response: choice ? choice.side : null,
      rt_ms: choice ? choice.rt : null,
      onset_unix_ms: Math.round(performance.timeOrigin + t0),
      frames_shown: framesShown,
      frames_dropped: n_frames - framesShown,
      playback_ms: end - t0,
      hidden,
    });
    release(n);
    return info;
  }

  async function breakScreen(t) {
    state.phase = "break";
    const title = t.after_practice ? exp.break_message : "Rest";
    const until = performance.now() + t.break_after * 1000;
    await new Promise((resolve) => {
      show(title, "", []);
      const tick = () => {
        const left = Math.ceil(Math.max(0, until - performance.now()) / 1000);
        if (left > 0) {
          $("message-text").textContent = "The experiment continues in " + left + " s.";
          setTimeout(tick, 250);
        } else {
          state.phase = "break_over";
          show(title, "Continue when you are ready.", [["Continue", resolve, "continue"]]);
        }
      };
      tick();
    });
  }

  async function finish() {
    state.phase = "saving";
    show("Saving your answers…", "Please keep this window open.", []);
    await drained();
    if (halted) return;
    state.phase = "done";
    try { localStorage.removeItem(queueKey()); } catch (_) { /* ignore */ }
    if (document.fullscreenElement) document.exitFullscreen().catch(() => {});
    const c = completion || {};
    show("Done", codeBox("Thank you, you have completed the experiment.", c), []);
    if (c.completion_url) {
      setTimeout(() => location.assign(c.completion_url), c.completion_code ? 3000 : 500);
    }
  }

  async function main() {
    if (!subject) {
      fail("This link has no participant id. Please open the link you were given (it ends in ?PROLIFIC_PID=… or ?subject=…).");
      return;
    }
    const r = await api("GET", "/api/experiment");
    if (r.status !== 200) { fail("The experiment is not available."); return; }
    exp = r.body;
    document.title = "Experiment";
    setupCanvas();
    if (await completedBefore()) return;
    if (exp.consent && exp.consent.trim()) {
      state.phase = "consent";
      await clickOnce("Consent", exp.consent, "I agree", "agree");
    }
    await browserCheck();
    state.phase = "fullscreen";
    await clickOnce("Ready", "The experiment runs in fullscreen. Please keep this window in front until the end.",
      "Continue in fullscreen", "fullscreen");
    try { await document.documentElement.requestFullscreen(); } catch (_) { /* not allowed: continue */ }
    const s = await startSession(false);
    if (!s) return;
    if (s.completed) { await finish(); return; }
    await drained();
    if (halted) return;
    if (completion) { await finish(); return; }
    let n = Math.max(s.next, state.next || 0) + 1;
    if (n > session.total) { await finish(); return; }
    preload(n);
    state.phase = "instructions";
    const intro = s.resumed && n > 1
      ? "Welcome back: you continue at trial " + n + " of " + session.total + ".\n\n" + exp.instructions
      : exp.instructions;
    await clickOnce("Instructions", intro, "Begin", "begin");
    for (; n <= session.total; n++) {
      const t = await runTrial(n);
      if (halted) return;
      if (t.break_after > 0) await breakScreen(t);
    }
    await finish();
  }

  main().catch((e) => { if (!halted) fail(String((e && e.message) || e)); });
})();
