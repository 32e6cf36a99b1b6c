// The voxpose run report: a canvas renderer of the voxels and skeletons (orthographic projection
// of points and line segments), a player, the camera images with the skeletons projected into
// them, and the error per joint over time. Data: the JSON in #report-data (voxpose_eval.report).
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("report-data").textContent);
  const frames = data.frames;
  const state = { frame: 0, playing: false, yaw: -0.75, pitch: 0.3, zoom: 1.0 };
  const views = [];  // redraw functions, called on every frame change

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function rgb(c) { return "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"; }
  const UNLABELLED = [150, 150, 150];
  function partColour(label) { return label < data.part_colours.length ? data.part_colours[label] : UNLABELLED; }

  // ---- the numbers ----
  function numbersTable() {
    const table = document.getElementById("numbers");
    const head = el("tr");
    ["figure", "value", "verdict", "target"].forEach(function (h) { head.appendChild(el("th", {}, h)); });
    table.appendChild(head);
    data.numbers.forEach(function (n) {
      const tr = el("tr");
      tr.appendChild(el("td", {}, n.label));
      tr.appendChild(el("td", {}, n.value));
      tr.appendChild(el("td", { class: n.verdict }, n.verdict));
      tr.appendChild(el("td", {}, n.target));
      table.appendChild(tr);
    });
    const overall = document.getElementById("overall");
    const word = data.overall.split(":")[0];
    overall.appendChild(el("span", { class: word }, word));
    overall.appendChild(document.createTextNode(data.overall.slice(word.length)));
  }

  // ---- the 3D view ----
  function worldPoints(f) {
    const out = [];
    const v = f.voxels, s = data.voxel_size, o = data.origin;
    for (let i = 0; i + 3 < v.length; i += 4) {
      out.push([o[0] + (v[i] + 0.5) * s, o[1] + (v[i + 1] + 0.5) * s, o[2] + (v[i + 2] + 0.5) * s, v[i + 3]]);
    }
    return out;
  }
  function bounds() {
    const lo = [Infinity, Infinity, 0], hi = [-Infinity, -Infinity, -Infinity];
    function grow(p) {
      for (let k = 0; k < 3; k++) {
        if (p[k] === null) return;
      }
      for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); }
    }
    frames.forEach(function (f) {
      worldPoints(f).forEach(grow);
      (f.fit || []).forEach(grow);
      (f.truth || []).forEach(grow);
    });
    if (!isFinite(hi[0])) { return { lo: [-1, -1, 0], hi: [1, 1, 2] }; }
    return { lo: lo, hi: hi };
  }
  const box = bounds();
  const centre = [0, 1, 2].map(function (k) { return 0.5 * (box.lo[k] + box.hi[k]); });
  const radius = Math.max(0.5, 0.5 * Math.hypot(box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]));

  function project(p, w, h) {  // world -> [screen x, screen y, depth] (orthographic, larger depth = farther)
    const x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
    const c = Math.cos(state.yaw), s = Math.sin(state.yaw);
    const x1 = c * x - s * y, y1 = s * x + c * y;
    const cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    const scale = state.zoom * 0.46 * Math.min(w, h) / radius;
    return [w / 2 + scale * x1, h / 2 - scale * (y1 * sp + z * cp), y1 * cp - z * sp, scale];
  }
  function drawSkeleton(ctx, joints, colour, width, dash, toScreen) {
    if (!joints) return;
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = width;
    ctx.lineCap = "round";
    ctx.setLineDash(dash);
    data.skeleton.forEach(function (bone) {
      const a = joints[bone[0]], b = joints[bone[1]];
      if (!a || !b || a[0] === null || b[0] === null) return;
      const pa = toScreen(a), pb = toScreen(b);
      if (!pa || !pb) return;
      ctx.beginPath();
      ctx.moveTo(pa[0], pa[1]);
      ctx.lineTo(pb[0], pb[1]);
      ctx.stroke();
    });
    ctx.setLineDash([]);
    ctx.fillStyle = colour;
    joints.forEach(function (j) {
      const p = j && j[0] !== null ? toScreen(j) : null;
      if (p) { ctx.beginPath(); ctx.arc(p[0], p[1], width + 0.5, 0, 2 * Math.PI); ctx.fill(); }
    });
    ctx.restore();
  }
  function drawFloor(ctx, w, h) {
    ctx.save();
    ctx.strokeStyle = "rgba(200,200,210,0.25)";
    ctx.lineWidth = 1;
    const step = 0.5;
    const x0 = Math.floor(box.lo[0] / step) * step - step, x1 = Math.ceil(box.hi[0] / step) * step + step;
    const y0 = Math.floor(box.lo[1] / step) * step - step, y1 = Math.ceil(box.hi[1] / step) * step + step;
    for (let x = x0; x <= x1 + 1e-9; x += step) { line(ctx, project([x, y0, 0], w, h), project([x, y1, 0], w, h)); }
    for (let y = y0; y <= y1 + 1e-9; y += step) { line(ctx, project([x0, y, 0], w, h), project([x1, y, 0], w, h)); }
    const axes = [[[0.4, 0, 0], "#ff6b6b", "x"], [[0, 0.4, 0], "#6bb8ff", "y"], [[0, 0, 0.4], "#dddddd", "z"]];
    const o = project([x0, y0, 0], w, h);
    axes.forEach(function (a) {
      const p = project([x0 + a[0][0], y0 + a[0][1], a[0][2]], w, h);
      ctx.strokeStyle = a[1];
      ctx.lineWidth = 2;
      line(ctx, o, p);
      ctx.fillStyle = a[1];
      ctx.fillText(a[2], p[0] + 3, p[1] - 3);
    });
    ctx.restore();
  }
  function line(ctx, a, b) { ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke(); }

  function sceneView() {
    const canvas = document.getElementById("scene");
    const ctx = canvas.getContext("2d");
    function draw() {
      const w = canvas.width, h = canvas.height, f = frames[state.frame];
      ctx.clearRect(0, 0, w, h);
      ctx.font = "12px sans-serif";
      drawFloor(ctx, w, h);
      const pts = worldPoints(f).map(function (p) { return [project(p, w, h), p[3]]; });
      pts.sort(function (a, b) { return b[0][2] - a[0][2]; });
      pts.forEach(function (q) {
        const p = q[0], size = Math.max(2, data.voxel_size * p[3]);
        const shade = 0.75 + 0.25 * Math.max(-1, Math.min(1, -p[2] / radius));  // nearer: brighter
        const c = partColour(q[1]);
        ctx.fillStyle = rgb([c[0] * shade, c[1] * shade, c[2] * shade].map(Math.round));
        ctx.fillRect(p[0] - size / 2, p[1] - size / 2, size, size);
        ctx.strokeStyle = "rgba(0,0,0,0.35)";
        ctx.strokeRect(p[0] - size / 2, p[1] - size / 2, size, size);
      });
      const toScreen = function (j) { return project(j, w, h); };
      drawSkeleton(ctx, f.truth, data.truth_colour, 2, [6, 4], toScreen);
      drawSkeleton(ctx, f.fit, data.fit_colour, 3, [], toScreen);
      ctx.fillStyle = "#e8eaed";
      ctx.fillText("t = " + f.t.toFixed(2) + " s, " + f.state, 10, 18);
    }
    let drag = null;
    canvas.addEventListener("pointerdown", function (e) { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointerup", function () { drag = null; });
    canvas.addEventListener("pointermove", function (e) {
      if (!drag) return;
      state.yaw += 0.01 * (e.clientX - drag[0]);
      state.pitch = Math.max(-1.5, Math.min(1.5, state.pitch + 0.01 * (e.clientY - drag[1])));
      drag = [e.clientX, e.clientY];
      draw();
    });
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault();
      state.zoom = Math.max(0.3, Math.min(6, state.zoom * (e.deltaY < 0 ? 1.1 : 1 / 1.1)));
      draw();
    }, { passive: false });
    views.push(draw);
  }

  function legend() {
    const box = document.getElementById("legend");
    function entry(html) { const d = el("div"); d.innerHTML = html; box.appendChild(d); }
    entry('<span class="line" style="border-color:' + data.fit_colour + '"></span>fitted skeleton');
    if (data.truth_kind) {
      entry('<span class="line" style="border-color:#888;border-top-style:dashed"></span>' + data.truth_kind +
            " (white, dashed)");
    }
    const used = new Set();
    frames.forEach(function (f) { for (let i = 3; i < f.voxels.length; i += 4) used.add(f.voxels[i]); });
    Array.from(used).sort(function (a, b) { return a - b; }).forEach(function (label) {
      const name = label < data.parts.length ? data.parts[label] : "unlabelled";
      entry('<span class="swatch" style="background:' + rgb(partColour(label)) + '"></span>' + name);
    });
  }

  // ---- the player ----
  function player() {
    const slider = document.getElementById("slider"), button = document.getElementById("play");
    const label = document.getElementById("frame-label");
    slider.max = String(frames.length - 1);
    const dts = [];
    for (let i = 1; i < frames.length; i++) dts.push(frames[i].t - frames[i - 1].t);
    dts.sort(function (a, b) { return a - b; });
    const period = Math.max(0.02, dts.length ? dts[Math.floor(dts.length / 2)] : 0.066) * 1000;
    let last = 0;
    function tick(now) {
      if (!state.playing) return;
      if (now - last >= period) {
        last = now;
        show((state.frame + 1) % frames.length);
      }
      requestAnimationFrame(tick);
    }
    button.addEventListener("click", function () {
      state.playing = !state.playing;
      button.textContent = state.playing ? "Pause" : "Play";
      if (state.playing) requestAnimationFrame(tick);
    });
    slider.addEventListener("input", function () { show(parseInt(slider.value, 10)); });
    views.push(function () {
      slider.value = String(state.frame);
      label.textContent = "frame " + (state.frame + 1) + " of " + frames.length + ", t = " +
        frames[state.frame].t.toFixed(2) + " s";
    });
  }
  function show(i) {
    state.frame = i;
    views.forEach(function (draw) { draw(); });
  }

  // ---- the camera images ----
  function cameraViews() {
    const row = document.getElementById("cameras");
    if (!data.images.length) { row.appendChild(el("p", { class: "sub" }, "no camera images (no input bag given)")); return; }
    const caption = document.getElementById("camera-caption");
    data.cameras.forEach(function (cam) {
      const box = el("div", { class: "camera" });
      const title = el("div", {}, cam.name);
      const scale = Math.min(1, 320 / cam.width);
      const canvas = el("canvas", { width: Math.round(cam.width * scale), height: Math.round(cam.height * scale) });
      box.appendChild(title);
      box.appendChild(canvas);
      row.appendChild(box);
      const ctx = canvas.getContext("2d");
      const pictures = data.images.map(function (img) {
        const im = new Image();
        im.onload = function () { draw(); };
        im.src = img.src[cam.name] || "";
        return im;
      });
      function nearest() {
        let best = 0;
        data.images.forEach(function (img, k) {
          if (Math.abs(img.frame - state.frame) < Math.abs(data.images[best].frame - state.frame)) best = k;
        });
        return best;
      }
      function draw() {
        const k = nearest(), img = data.images[k], im = pictures[k];
        ctx.clearRect(0, 0, canvas.width, canvas.height);
        if (im.complete && im.naturalWidth) ctx.drawImage(im, 0, 0, canvas.width, canvas.height);
        const sx = canvas.width / cam.width, sy = canvas.height / cam.height;
        const toScreen = function (uv) { return [uv[0] * sx, uv[1] * sy]; };
        drawSkeleton(ctx, img.truth[cam.name], data.truth_colour, 1.5, [5, 3], toScreen);
        drawSkeleton(ctx, img.fit[cam.name], data.fit_colour, 2, [], toScreen);
        caption.textContent = "images at t = " + frames[img.frame].t.toFixed(2) + " s (the image frame " +
          "nearest the player's; " + data.images.length + " frames have images)";
      }
      views.push(draw);
    });
  }

  // ---- the error per joint over time ----
  const RAMP = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  function ramp(x) {
    const t = Math.max(0, Math.min(1, x)) * (RAMP.length - 1), i = Math.min(RAMP.length - 2, Math.floor(t));
    const a = RAMP[i], b = RAMP[i + 1], u = t - i;
    return [0, 1, 2].map(function (k) { return Math.round(a[k] + u * (b[k] - a[k])); });
  }
  function nice(v) {  // the least of 10, 20, 25, 50 x 10^k at or above v (an axis' top)
    const p = Math.pow(10, Math.floor(Math.log10(Math.max(v, 1))));
    for (const m of [1, 2, 2.5, 5, 10]) { if (m * p >= v) return m * p; }
    return 10 * p;
  }
  function errorView() {
    const box = document.getElementById("errors");
    if (!data.errors) { box.appendChild(el("p", { class: "sub" }, "no ground truth or reference: no error to show")); return; }
    const e = data.errors, n = e.per_frame.length, rows = e.joints.length;
    const canvas = el("canvas", { width: 900, height: 150 + 16 * rows });
    box.appendChild(el("p", { class: "sub" }, e.what + "; top: the mean over the joints, below: each joint " +
      "(colour scale right; grey: not estimated); click to go to a frame"));
    box.appendChild(canvas);
    const ctx = canvas.getContext("2d");
    const left = 120, right = 70, top = 10, chartH = 110, w = canvas.width - left - right;
    const values = [];
    e.per_frame.forEach(function (r) { r.forEach(function (v) { if (v !== null) values.push(v); }); });
    values.sort(function (a, b) { return a - b; });
    const vmax = Math.max(10, values.length ? values[Math.floor(0.98 * (values.length - 1))] : 10);
    const meanMax = nice(Math.max.apply(null, e.mean.map(function (m) { return m[0] === null ? 0 : m[0]; })));
    const x = function (i) { return left + (n > 1 ? i / (n - 1) : 0.5) * w; };
    function draw() {
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      ctx.font = "11px sans-serif";
      ctx.fillStyle = "#e8eaed";
      ctx.strokeStyle = "rgba(255,255,255,0.15)";
      for (let k = 0; k <= 4; k++) {  // y ticks of the mean
        const v = meanMax * k / 4, y = top + chartH - chartH * k / 4;
        line(ctx, [left, y], [left + w, y]);
        ctx.fillText(v.toFixed(0) + " mm", left - 48, y + 4);
      }
      ctx.strokeStyle = data.fit_colour;
      ctx.lineWidth = 2;
      ctx.beginPath();
      let pen = false;
      e.mean.forEach(function (m, i) {
        if (m[0] === null) { pen = false; return; }
        const y = top + chartH - chartH * m[0] / meanMax;
        if (pen) ctx.lineTo(x(i), y); else ctx.moveTo(x(i), y);
        pen = true;
      });
      ctx.stroke();
      ctx.lineWidth = 1;
      ctx.fillText("mean", 8, top + chartH / 2);
      const y0 = top + chartH + 14, cellW = Math.max(1, w / Math.max(1, n));
      for (let j = 0; j < rows; j++) {
        ctx.fillStyle = "#e8eaed";
        ctx.fillText(e.joints[j], 8, y0 + 16 * j + 12);
        for (let i = 0; i < n; i++) {
          const v = e.per_frame[i][j];
          ctx.fillStyle = v === null ? "#555" : rgb(ramp(v / vmax));
          ctx.fillRect(left + i * w / n, y0 + 16 * j, cellW + 0.5, 15);
        }
      }
      const barH = 16 * rows, barX = left + w + 10;  // the colour scale, 0 at the bottom
      for (let py = 0; py < barH; py++) {
        ctx.fillStyle = rgb(ramp(1 - py / barH));
        ctx.fillRect(barX, y0 + py, 12, 1);
      }
      ctx.fillStyle = "#e8eaed";
      for (let k = 0; k <= 4; k++) {
        ctx.fillText((vmax * k / 4).toFixed(0) + " mm", barX + 16, y0 + barH * (1 - k / 4) + 4);
      }
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 1.5;
      const cx = left + (state.frame + 0.5) * w / n;
      line(ctx, [cx, top], [cx, y0 + 16 * rows]);
      ctx.lineWidth = 1;
      ctx.fillStyle = "#e8eaed";
      ctx.fillText("time (s): " + frames[0].t.toFixed(1) + " to " + frames[n - 1].t.toFixed(1), left, y0 + 16 * rows + 16);
    }
    canvas.addEventListener("click", function (ev) {
      const r = canvas.getBoundingClientRect(), px = (ev.clientX - r.left) * canvas.width / r.width;
      if (px >= left && px <= left + w) show(Math.min(n - 1, Math.floor((px - left) / w * n)));
    });
    views.push(draw);
  }

  numbersTable();
  sceneView();
  legend();
  player();
  cameraViews();
  errorView();
  const start = frames.findIndex(function (f) { return f.fit; });
  show(start >= 0 ? start : 0);
  const r = document.getElementById("scene").getBoundingClientRect();
  document.body.dataset.scene = [Math.round(r.left), Math.round(r.top), Math.round(r.width), Math.round(r.height)].join(",");
  document.body.dataset.ready = "1";
})();
