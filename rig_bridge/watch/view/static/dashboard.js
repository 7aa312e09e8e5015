// The rig dashboard: live over the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1:
// serverInfo/advertise as JSON text, subscribe, binary message data: opcode 1, uint32
// subscription id, uint64 time, JSON payload) or the review of a log (/data.json).
// Display units: mm, mm/s, kN, s; the stream and the log are SI (m, m/s, N, s).
"use strict";

const TOPICS = {
  setpoint: "/rig/setpoint", measurement: "/rig/measurement",
  prediction: "/twin/prediction", event: "/bridge/event", status: "/bridge/status",
};
const MM = 1e3, KN = 1e-3;
const C = { meas: "#0b5cad", twin: "#d2461e", sp: "#777", W: "#2a7d2a", later: "#9bb8d8" };
const LIVE_WINDOW_S = 30;    // time plots: the last 30 s
const LIVE_LOOP_POINTS = 2000; // hysteresis: the last 2000 ticks of the stream
const plots = [];

function $(id) { return document.getElementById(id); }
function setStatus(text, cls) {
  const el = $("status");
  el.textContent = text;
  el.className = "status " + (cls || "");
}
function plot(parent, opts) {
  const p = new Plot($(parent), opts);
  plots.push(p);
  return p;
}
const REDRAW_MS = 100; // at most 10 frames/s: the page may share the PC with the bridge
let lastDraw = 0;
function redraw(now) {
  if (!(now - lastDraw < REDRAW_MS)) {
    lastDraw = now;
    for (const p of plots) if (p.dirty) p.draw();
  }
  requestAnimationFrame(redraw);
}
function addEvent(e, t) {
  const body = $("events-body");
  const tr = document.createElement("tr");
  tr.className = "ev-" + (e.level || "info");
  for (const v of [t === null || t === undefined ? "" : t.toFixed(3), e.level, e.kind,
                   e.message]) {
    const td = document.createElement("td");
    td.textContent = v === undefined ? "" : String(v);
    tr.appendChild(td);
  }
  body.insertBefore(tr, body.firstChild);
  $("events").setAttribute("data-count", String(body.children.length));
}
function setProgress(frac, text) {
  $("progress-bar").style.width = (100 * Math.max(0, Math.min(1, frac))).toFixed(1) + "%";
  $("progress-text").textContent = text;
}

// -- live ---------------------------------------------------------------------------------------
function live(url) {
  document.body.classList.add("live");
  $("title").textContent = "Rig test, live";
  $("source").textContent = url;
  const loop = plot("p-loop", { title: "Hysteresis: Fx against ux", xlabel: "ux [mm]",
                                ylabel: "Fx [kN]" });
  const loopM = loop.add("measured", C.meas, { max: LIVE_LOOP_POINTS });
  const loopT = loop.add("twin", C.twin, { max: LIVE_LOOP_POINTS, dash: [6, 4] });
  const fx = plot("p-fx", { title: "Force against time", xlabel: "t [s]", ylabel: "Fx [kN]",
                            xwindow: LIVE_WINDOW_S });
  const fxM = fx.add("measured", C.meas), fxT = fx.add("twin", C.twin, { dash: [6, 4] });
  const ux = plot("p-ux", { title: "Displacement against time", xlabel: "t [s]",
                            ylabel: "ux [mm]", xwindow: LIVE_WINDOW_S });
  const uxM = ux.add("measured", C.meas), uxS = ux.add("setpoint", C.sp, { dash: [3, 3] });
  const w = plot("p-w", { title: "Vertical load against time", xlabel: "t [s]",
                          ylabel: "W [kN] (compression +)", xwindow: LIVE_WINDOW_S });
  const wM = w.add("measured", C.W);
  const mu = plot("p-mu", { title: "Apparent friction against velocity", xlabel: "vx [mm/s]",
                            ylabel: "Fx / W (the restoring force W ux / R included) [-]" });
  const muT = mu.add("twin", C.twin, { points: true, max: LIVE_LOOP_POINTS });
  const muM = mu.add("measured", C.meas, { points: true, max: LIVE_LOOP_POINTS });
  const recent = new Map(); // seq -> measurement, for the twin's points
  let lastT = 0;
  let ended = false;

  function onMessage(topic, m) {
    if (topic === TOPICS.measurement) {
      lastT = m.t_rig !== undefined ? m.t_rig : m.t;
      recent.set(m.seq, m);
      if (recent.size > 500) recent.delete(recent.keys().next().value);
      loopM.push(m.ux * MM, m.Fx * KN);
      fxM.push(lastT, m.Fx * KN);
      uxM.push(lastT, m.ux * MM);
      wM.push(lastT, m.W * KN);
      if (m.W > 0) muM.push(m.vx * MM, m.Fx / m.W);
      for (const s of [fxM, fxT, uxM, uxS, wM]) s.trimBefore(lastT - LIVE_WINDOW_S);
      loop.dirty = fx.dirty = ux.dirty = w.dirty = mu.dirty = true;
    } else if (topic === TOPICS.prediction) {
      const meas = recent.get(m.seq); // the measurement of the same tick: its ux, vx, W
      const f = m.Fx_total !== undefined && m.Fx_total !== null ? m.Fx_total : m.Fx;
      if (meas) {
        loopT.push(meas.ux * MM, f * KN);
        fxT.push(meas.t_rig !== undefined ? meas.t_rig : meas.t, f * KN);
        if (meas.W > 0) muT.push(meas.vx * MM, f / meas.W);
      }
    } else if (topic === TOPICS.setpoint) {
      uxS.push(m.t, m.ux * MM);
    } else if (topic === TOPICS.event) {
      addEvent(m, lastT);
    } else if (topic === TOPICS.status) {
      const pct = (100 * m.progress).toFixed(1);
      setProgress(m.progress, `${pct} %  cycle ${m.cycle}/${m.n_cycles}  ${m.mode}` +
                  `  t ${(m.t || 0).toFixed(1)} / ${(m.duration_s || 0).toFixed(1)} s` +
                  (m.state === "ended" ? `  ended: ${m.end_reason}` : ""));
      $("source").textContent = `${url}  protocol ${m.protocol}, ${m.rate_Hz} Hz` +
        ` (shown: ${m.live_rate_Hz} messages/s per topic)`;
      if (m.state === "ended") ended = true;
    }
  }
  let retry = 0;
  function connect() {
    setStatus(`connecting to ${url} ...`, "wait");
    let ws;
    try {
      ws = new WebSocket(url, ["foxglove.sdk.v1"]);
    } catch (err) {
      setStatus(`cannot connect to ${url}: ${err.message}`, "bad");
      return;
    }
    ws.binaryType = "arraybuffer";
    const subs = new Map(); // subscription id -> topic
    const dec = new TextDecoder();
    let opened = false;
    ws.onopen = () => { opened = true; retry = 0; setStatus(`connected to ${url}`, "ok"); };
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") {
        const msg = JSON.parse(ev.data);
        if (msg.op === "advertise") {
          const want = [];
          for (const ch of msg.channels) {
            if (Object.values(TOPICS).includes(ch.topic) && ch.encoding === "json") {
              subs.set(ch.id, ch.topic);
              want.push({ id: ch.id, channelId: ch.id });
            }
          }
          if (want.length) ws.send(JSON.stringify({ op: "subscribe", subscriptions: want }));
        }
        return;
      }
      const view = new DataView(ev.data);
      if (view.getUint8(0) !== 1) return; // message data
      const topic = subs.get(view.getUint32(1, true));
      if (!topic) return;
      onMessage(topic, JSON.parse(dec.decode(new Uint8Array(ev.data, 13))));
    };
    ws.onclose = (ev) => {
      if (ended) {
        setStatus(`stream closed by the server: the run ended (${url})`, "done");
        return;
      }
      const why = opened ? `stream closed (code ${ev.code})` : `nothing serves ${url}`;
      retry = Math.min(retry + 1, 10);
      setStatus(`${why}; retrying in ${retry} s (is vfs replay --live running?)`, "bad");
      setTimeout(connect, 1000 * retry);
    };
  }
  connect();
}

// -- review -------------------------------------------------------------------------------------
// the panels a review draws into, emptied when the whole log replaces its preview
const REVIEW_PANELS = ["p-loop", "p-fx", "p-ux", "p-w", "p-mu", "p-extra"];
function clearReview() {
  for (const id of REVIEW_PANELS) $(id).replaceChildren();
  plots.length = 0;
  $("cycle-select").replaceChildren();
  $("events-body").replaceChildren();
  $("events").setAttribute("data-count", "0");
}
// the time plots (force and displacement, vertical load) from an envelope of the log
// (data.series or a window's): few thousand points whatever the test's length
function timePlots(f, wl, S, t0, t1) {
  for (const s of f.series.concat(wl.series)) s.clear();
  f.series[0].set(S.t, S.Fx.map((v) => v * KN));
  f.series[1].set(S.t, S.Fx_twin.map((v) => (v === null ? null : v * KN)));
  f.series[2].set(S.t, S.ux.map((v) => v * MM));
  wl.series[0].set(S.t, S.W.map((v) => v * KN));
  const span = t0 === undefined ? "" : `, ${t0} to ${t1} s`;
  const n = S.n >= 1e6 ? `${(S.n / 1e6).toFixed(1)} M` : S.n.toLocaleString("en");
  const lod = S.full ? `${n} samples` : `envelope of ${n} samples`;
  f.opts.title = `Force and displacement${span} (${lod})`;
  wl.opts.title = `Vertical load${span} (${lod})`;
  f.dirty = wl.dirty = true;
}
function review(data) {
  document.body.classList.add("review");
  clearReview();
  const m = data.meta;
  $("title").textContent = "Rig test, review";
  $("source").textContent = `${m.path}: ${m.protocol || "protocol ?"}, bearing ` +
    `${m.bearing || "?"}, ${m.n} samples, ${m.duration_s.toFixed(1)} s` +
    (m.truncated ? " (truncated: recorder killed, shown up to the last complete chunk)" : "");
  const err = m.rms_over_peak === null ? "no twin" :
    `twin RMS error ${(100 * m.rms_over_peak).toFixed(2)} % of peak`;
  if (m.complete === false) {
    setProgress(0.05, m.error ? `preview only: ${m.error}` : m.preview);
    setStatus(m.error ? "the whole log could not be read" : "preview, reading the log ...",
              m.error ? "bad" : "wait");
  } else {
    setProgress(1, `${m.n_cycles} cycles, ${err}, end: ${m.end_reason || "?"}`);
    setStatus("log loaded", "ok");
  }
  const cyc = data.cycles;
  // loops per cycle: the first in colour, the later ones light
  const all = plot("p-loop", { title: "Loops per cycle: the first against the later ones",
                               xlabel: "ux [mm]", ylabel: "Fx measured [kN]" });
  cyc.forEach((c, i) => {
    const s = i === 0 ? null : all.add(i === 1 ? "later cycles" : "", C.later, { width: 1.5 });
    if (s) s.set(c.ux.map((v) => v * MM), c.Fx.map((v) => v * KN));
  });
  if (cyc.length) {
    all.add(`cycle ${cyc[0].cycle} (first)`, C.meas, { width: 2.5 })
      .set(cyc[0].ux.map((v) => v * MM), cyc[0].Fx.map((v) => v * KN));
  }
  // one cycle: measured against the twin (selectable)
  const one = plot("p-fx", { title: "One cycle: measured against the twin", xlabel: "ux [mm]",
                             ylabel: "Fx [kN]" });
  const oneM = one.add("measured", C.meas), oneT = one.add("twin", C.twin, { dash: [6, 4] });
  const sel = $("cycle-select");
  cyc.forEach((c, i) => {
    const o = document.createElement("option");
    o.value = String(i);
    o.textContent = `cycle ${c.cycle}`;
    sel.appendChild(o);
  });
  const show = (i) => {
    const c = cyc[i];
    if (!c) return;
    oneM.set(c.ux.map((v) => v * MM), c.Fx.map((v) => v * KN));
    oneT.set(c.ux.map((v) => v * MM), c.Fx_twin.map((v) => (v === null ? null : v * KN)));
    one.opts.title = `Cycle ${c.cycle}, measured and twin` +
      (c.rms_over_peak === null ? "" : `: RMS error ${(100 * c.rms_over_peak).toFixed(2)} %`);
    one.dirty = true;
  };
  sel.onchange = () => show(Number(sel.value));
  show(0);
  $("cycle-pick").hidden = cyc.length === 0;
  // the twin's error per cycle
  const e = plot("p-ux", { title: "Twin error per cycle", xlabel: "cycle [-]",
                           ylabel: "RMS(Fx twin - measured) / peak [%]", zeroY: true });
  const eS = e.add("", C.twin, { width: 2 }), eP = e.add("", C.twin, { points: true, size: 9 });
  for (const c of cyc) {
    if (c.rms_over_peak !== null) {
      eS.push(c.cycle, 100 * c.rms_over_peak);
      eP.push(c.cycle, 100 * c.rms_over_peak);
    }
  }
  // time series and friction
  const T = data.time;
  const f = plot("p-w", { title: "Force and displacement against time", xlabel: "t [s]",
                          ylabel: "Fx [kN], ux [mm]" });
  f.add("Fx measured [kN]", C.meas);
  f.add("Fx twin [kN]", C.twin, { dash: [6, 4] });
  f.add("ux [mm]", C.sp);
  const R = data.meta.R_m;
  const mu = plot("p-mu", { title: "Mobilised friction against velocity", xlabel: "vx [mm/s]",
                            ylabel: R ? `\u03bc along the motion = (Fx \u2212 W ux / R) / W, R ${R} m [-]`
                                      : "\u03bc along the motion = Fx / W (flat or unknown R) [-]" });
  mu.add("twin \u03bc", C.twin, { points: true }).set(T.vx.map((v) => v * MM), T.mu_twin);
  mu.add("measured", C.meas, { points: true }).set(T.vx.map((v) => v * MM), T.mu);
  const wl = plot("p-extra", { title: "Vertical load against time", xlabel: "t [s]",
                               ylabel: "W [kN] (compression +)" });
  wl.add("measured", C.W);
  const S = data.series || T;
  timePlots(f, wl, S);
  for (const ev of data.events) addEvent(ev, ev.t);
  // zoom: the whole log's samples of a window, from the server (never the log in the page)
  const t0In = $("zoom-t0"), t1In = $("zoom-t1");
  const tFirst = S.t.length ? S.t[0] : 0, tLast = S.t.length ? S.t[S.t.length - 1] : 0;
  t0In.value = String(tFirst);
  t1In.value = String(tLast);
  $("zoom").hidden = false;
  const zoom = async (t0, t1) => {
    const r = await fetch(`window.json?t0=${t0}&t1=${t1}`);
    const w = await r.json();
    if (!r.ok) {
      setStatus(`zoom: ${w.error}`, r.status === 503 ? "wait" : "bad");
      return;
    }
    timePlots(f, wl, w.series, t0, t1);
  };
  $("zoom-go").onclick = () => zoom(Number(t0In.value), Number(t1In.value));
  $("zoom-all").onclick = () => { t0In.value = String(tFirst); t1In.value = String(tLast);
                                  timePlots(f, wl, S); };
  $("zoom-cycle").onclick = () => {
    const c = cyc[Number(sel.value)];
    if (!c) return;
    t0In.value = String(c.t0);
    t1In.value = String(c.t1);
    zoom(c.t0, c.t1);
  };
  $("zoom-cycle").hidden = cyc.length === 0;
}

// a long log: its preview first, then the whole of it once the server has read it
async function reviewLog() {
  let data = await (await fetch("data.json")).json();
  review(data);
  while (data.meta.complete === false && !data.meta.error) {
    await new Promise((ok) => setTimeout(ok, 1000));
    const next = await (await fetch("data.json")).json();
    if (next.meta.complete !== false || next.meta.error) {
      data = next;
      review(data);
    }
  }
}

async function main() {
  requestAnimationFrame(redraw);
  const cfg = await (await fetch("config.json")).json();
  if (cfg.mode === "live") {
    live(cfg.ws);
  } else {
    setStatus("loading the log ...", "wait");
    await reviewLog();
  }
}

main().catch((err) => {
  setStatus(`error: ${err.message}`, "bad");
  console.error(err);
});
