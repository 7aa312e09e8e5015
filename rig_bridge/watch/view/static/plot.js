// A small canvas plot for the rig dashboard: lines or points, axes with units, a legend.
// No dependencies. Each plot's canvas carries data-points (the points it holds), so that
// tests can read from the DOM that data arrived.
"use strict";

const FONT = "15px system-ui, sans-serif";

function niceStep(span, target) {
  const raw = span / Math.max(1, target);
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 2.5, 5, 10]) {
    if (raw <= m * mag) return m * mag;
  }
  return 10 * mag;
}

function fmt(v, step) { // as many decimals as the tick step has (0.025 -> 3)
  let d = 0;
  while (d < 6 && Math.abs(step * 10 ** d - Math.round(step * 10 ** d)) > 1e-6 * step * 10 ** d) d++;
  return (Math.abs(v) < 1e-9 * step ? 0 : v).toFixed(d);
}

// the largest font (at most `size` px, at least 10) in which `text` fits in `width` px
function fit(g, text, width, size, bold) {
  for (; size > 10; size--) {
    g.font = `${bold ? "bold " : ""}${size}px system-ui, sans-serif`;
    if (g.measureText(text).width <= width) return;
  }
}

class Series {
  constructor(name, color, opts = {}) {
    this.name = name;
    this.color = color;
    this.width = opts.width || 2;
    this.dash = opts.dash || [];
    this.points = !!opts.points;
    this.size = opts.size || 3; // of a point [px]
    this.max = opts.max || 0; // keep at most this many points (0: all)
    this.x = [];
    this.y = [];
  }
  push(x, y) {
    if (x === null || y === null || !isFinite(x) || !isFinite(y)) return;
    this.x.push(x);
    this.y.push(y);
    if (this.max && this.x.length > this.max * 1.25) {
      const cut = this.x.length - this.max;
      this.x.splice(0, cut);
      this.y.splice(0, cut);
    }
  }
  set(xs, ys) {
    this.x = [];
    this.y = [];
    for (let i = 0; i < xs.length; i++) this.push(xs[i], ys[i]);
  }
  clear() { this.x = []; this.y = []; }
  trimBefore(x0) { // drop points with x < x0 (a sliding time window)
    let i = 0;
    while (i < this.x.length && this.x[i] < x0) i++;
    if (i > 0) { this.x.splice(0, i); this.y.splice(0, i); }
  }
}

class Plot {
  // opts: title, xlabel, ylabel (with units), xwindow (sliding window of this x span), zeroY
  constructor(container, opts) {
    this.opts = opts;
    this.series = [];
    this.box = document.createElement("div");
    this.box.className = "plot";
    this.canvas = document.createElement("canvas");
    this.canvas.setAttribute("data-points", "0");
    this.canvas.setAttribute("aria-label", opts.title);
    this.box.appendChild(this.canvas);
    container.appendChild(this.box);
    this.dirty = true;
    new ResizeObserver(() => { this.dirty = true; }).observe(this.box);
  }
  add(name, color, opts) {
    const s = new Series(name, color, opts);
    this.series.push(s);
    return s;
  }
  count() { return this.series.reduce((n, s) => n + s.x.length, 0); }
  bounds() {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const s of this.series) {
      for (let i = 0; i < s.x.length; i++) {
        const x = s.x[i], y = s.y[i];
        if (x < x0) x0 = x; if (x > x1) x1 = x;
        if (y < y0) y0 = y; if (y > y1) y1 = y;
      }
    }
    if (!isFinite(x0)) { x0 = 0; x1 = 1; y0 = 0; y1 = 1; }
    if (this.opts.xwindow && x1 - x0 < this.opts.xwindow) x1 = x0 + this.opts.xwindow;
    if (this.opts.zeroY) { y0 = Math.min(y0, 0); y1 = Math.max(y1, 0); }
    if (x1 - x0 < 1e-12) { x0 -= 0.5; x1 += 0.5; }
    if (y1 - y0 < 1e-12) { const m = Math.abs(y0) * 0.05 || 0.5; y0 -= m; y1 += m; }
    const py = 0.05 * (y1 - y0);
    return [x0, x1, y0 - py, y1 + py];
  }
  draw() {
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const w = Math.max(200, this.box.clientWidth), h = Math.max(150, this.box.clientHeight);
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
      c.style.width = w + "px";
      c.style.height = h + "px";
    }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const L = 78, R = 16, T = 58, B = 56;
    const pw = w - L - R, ph = h - T - B;
    const [x0, x1, y0, y1] = this.bounds();
    const sx = (x) => L + (x - x0) / (x1 - x0) * pw;
    const sy = (y) => T + (1 - (y - y0) / (y1 - y0)) * ph;
    g.fillStyle = "#111";
    g.textAlign = "left";
    g.textBaseline = "top";
    fit(g, this.opts.title, w - L - 4, 17, true);
    g.fillText(this.opts.title, L, 8);
    // grid and ticks
    g.font = FONT;
    g.strokeStyle = "#ddd";
    g.lineWidth = 1;
    const xs = niceStep(x1 - x0, pw / 90), ys = niceStep(y1 - y0, ph / 50);
    g.textAlign = "center";
    g.textBaseline = "top";
    for (let v = Math.ceil(x0 / xs) * xs; v <= x1 + 1e-9 * xs; v += xs) {
      const X = sx(v);
      g.beginPath(); g.moveTo(X, T); g.lineTo(X, T + ph); g.stroke();
      g.fillText(fmt(v, xs), X, T + ph + 6);
    }
    g.textAlign = "right";
    g.textBaseline = "middle";
    for (let v = Math.ceil(y0 / ys) * ys; v <= y1 + 1e-9 * ys; v += ys) {
      const Y = sy(v);
      g.beginPath(); g.moveTo(L, Y); g.lineTo(L + pw, Y); g.stroke();
      g.fillText(fmt(v, ys), L - 6, Y);
    }
    g.strokeStyle = "#444";
    g.strokeRect(L, T, pw, ph);
    // axis labels
    g.fillStyle = "#111";
    g.textAlign = "center";
    g.textBaseline = "bottom";
    g.fillText(this.opts.xlabel, L + pw / 2, h - 4);
    g.save();
    g.translate(16, T + ph / 2);
    g.rotate(-Math.PI / 2);
    g.textBaseline = "middle";
    g.fillText(this.opts.ylabel, 0, 0);
    g.restore();
    // data
    g.save();
    g.beginPath(); g.rect(L, T, pw, ph); g.clip();
    for (const s of this.series) {
      g.strokeStyle = s.color;
      g.fillStyle = s.color;
      g.lineWidth = s.width;
      g.setLineDash(s.dash);
      if (s.points) {
        const r = s.size / 2;
        for (let i = 0; i < s.x.length; i++) g.fillRect(sx(s.x[i]) - r, sy(s.y[i]) - r, s.size, s.size);
      } else if (s.x.length) {
        g.beginPath();
        g.moveTo(sx(s.x[0]), sy(s.y[0]));
        for (let i = 1; i < s.x.length; i++) g.lineTo(sx(s.x[i]), sy(s.y[i]));
        g.stroke();
      }
    }
    g.restore();
    g.setLineDash([]);
    // legend
    g.textAlign = "left";
    g.textBaseline = "middle";
    const named = this.series.filter((q) => q.name);
    let size = 15;
    for (; size > 10; size--) { // the legend in one row: entries of line, name and a gap
      g.font = `${size}px system-ui, sans-serif`;
      const wsum = named.reduce((n, q) => n + g.measureText(q.name).width, 0);
      if (wsum + named.length * (1.6 * size + 26) <= w - L - 4) break;
    }
    const gap = 1.6 * size + 26;
    let lx = L;
    for (const s of named) { // one row under the title
      g.strokeStyle = s.color; g.lineWidth = 3; g.setLineDash(s.points ? [2, 3] : s.dash);
      g.beginPath(); g.moveTo(lx, 42); g.lineTo(lx + 22, 42); g.stroke();
      g.setLineDash([]);
      g.fillStyle = "#111";
      g.fillText(s.name, lx + 26, 42);
      lx += g.measureText(s.name).width + gap;
    }
    this.canvas.setAttribute("data-points", String(this.count()));
    this.canvas.setAttribute("aria-label", this.opts.title);
    this.dirty = false;
  }
}

window.Plot = Plot;
