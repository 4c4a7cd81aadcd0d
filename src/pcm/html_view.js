// pcm interactive view: a Canvas 2D renderer of the scene embedded as JSON (#pcm-data).
// Coordinates are mm in the base frame, z up. The view is an orthographic orbit about
// the centre of the scene's bounding box: azimuth about z and elevation (degrees) as in
// matplotlib's view_init, so the first view matches the PNG. Items are depth-sorted and
// drawn far to near (painter's algorithm); a plate is drawn behind all rods when the
// eye is on the rods' side of it, in front of them otherwise.
(function () {
  "use strict";
  var scene = JSON.parse(document.getElementById("pcm-data").textContent);
  var canvas = document.getElementById("view");
  var ctx = canvas.getContext("2d");
  var lo = scene.bounds.lo, hi = scene.bounds.hi;
  var centre = [0, 1, 2].map(function (k) { return 0.5 * (lo[k] + hi[k]); });
  var diagonal = Math.max(Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]), 1e-9);
  var view = { elev: scene.view.elev, azim: scene.view.azim, zoom: 1 };
  var ROD_PX = 4;          // rod line width at zoom 1 (CSS pixels)
  var FOG = 0.35;          // the farthest rod parts are mixed this much with white

  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

  // Camera basis for the current view: right, up (screen) and eye (towards the viewer).
  function basis() {
    var e = view.elev * Math.PI / 180, a = view.azim * Math.PI / 180;
    return {
      eye: [Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)],
      right: [-Math.sin(a), Math.cos(a), 0],
      up: [-Math.sin(e) * Math.cos(a), -Math.sin(e) * Math.sin(a), Math.cos(e)]
    };
  }

  // Screen position (CSS px) and depth of a point (mm); the scene is fitted into the
  // canvas right of the first `left` pixels (where the panel floats).
  function projector(width, height, left) {
    var b = basis();
    var scale = view.zoom * 0.9 * Math.min(width - left, height) / diagonal;   // px per mm
    return function (p) {
      var d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
      return { x: left + (width - left) / 2 + scale * dot(d, b.right),
               y: height / 2 - scale * dot(d, b.up),
               depth: dot(d, b.eye) };       // larger = nearer the viewer
    };
  }

  function hexToRgb(hex) {
    var n = parseInt(hex.slice(1), 16);
    return [(n >> 16) & 255, (n >> 8) & 255, n & 255];
  }

  // Colour `hex` mixed with white by `f` (0..1), as a CSS rgb() string.
  function fogged(hex, f) {
    var c = hexToRgb(hex).map(function (v) { return Math.round(v + (255 - v) * f); });
    return "rgb(" + c.join(",") + ")";
  }

  // v with `digits` decimals; a value that rounds to zero prints as 0, never -0
  function fmt(v, digits) {
    var text = Number(v).toFixed(digits);
    return Number(text) === 0 ? (0).toFixed(digits) : text;
  }

  function vec(v, digits) {
    return "[" + v.map(function (x) { return fmt(x, digits); }).join(", ") + "]";
  }

  // The three axes with ticks (mm) on box edges: x and y along the floor edges nearest
  // the viewer, z on the floor corner leftmost on screen (as matplotlib places them).
  function axisItems(project, b) {
    var items = [];
    var near = [b.eye[0] >= 0 ? hi[0] : lo[0], b.eye[1] >= 0 ? hi[1] : lo[1]];
    var left = [b.right[0] >= 0 ? lo[0] : hi[0], b.right[1] >= 0 ? lo[1] : hi[1]];
    var edges = [
      { axis: 0, at: function (t) { return [t, near[1], lo[2]]; } },
      { axis: 1, at: function (t) { return [near[0], t, lo[2]]; } },
      { axis: 2, at: function (t) { return [left[0], left[1], t]; } }
    ];
    var mid = project(centre);
    edges.forEach(function (edge) {
      var k = edge.axis;
      var a = project(edge.at(lo[k])), c = project(edge.at(hi[k]));
      items.push(function () {
        ctx.strokeStyle = "#888"; ctx.lineWidth = 1;
        ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(c.x, c.y); ctx.stroke();
        ctx.fillStyle = "#444"; ctx.font = "11px sans-serif";
        ctx.textAlign = "center"; ctx.textBaseline = "middle";
        // labels sit outward from the scene centre; the vertical axis's straight sideways
        var out = function (q, px) {
          var dx = q.x - mid.x, dy = k === 2 ? 0 : q.y - mid.y, n = Math.hypot(dx, dy) || 1;
          return { x: q.x + px * dx / n, y: q.y + px * dy / n };
        };
        scene.ticks[k].forEach(function (t) {
          var q = project(edge.at(t));
          var o = out(q, 5), l = out(q, 18);
          ctx.beginPath(); ctx.moveTo(q.x, q.y); ctx.lineTo(o.x, o.y); ctx.stroke();
          ctx.fillText(String(Math.round(t * 1000) / 1000), l.x, l.y);
        });
        var m = out(project(edge.at(0.5 * (lo[k] + hi[k]))), 38);
        ctx.font = "bold 12px sans-serif";
        ctx.fillText("xyz"[k] + " (" + scene.units + ")", m.x, m.y);
      });
    });
    return items;
  }

  function plateDraw(plate, project) {
    var pts = plate.points.map(project);
    return function () {
      ctx.beginPath();
      pts.forEach(function (q, i) { if (i) ctx.lineTo(q.x, q.y); else ctx.moveTo(q.x, q.y); });
      ctx.closePath();
      ctx.fillStyle = plate.fill; ctx.fill();
      ctx.strokeStyle = plate.edge; ctx.lineWidth = 1; ctx.stroke();
    };
  }

  function draw() {
    var dpr = window.devicePixelRatio || 1;
    var width = canvas.clientWidth || window.innerWidth;
    var height = canvas.clientHeight || window.innerHeight;
    if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
      canvas.width = Math.round(width * dpr);
      canvas.height = Math.round(height * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, width, height);
    var panel = document.getElementById("panel").offsetWidth + 16;
    var project = projector(width, height, width >= 2.2 * panel ? panel : 0), b = basis();
    var back = [], front = [], segments = [];
    scene.plates.forEach(function (plate) {
      var c = [0, 1, 2].map(function (k) {
        var sum = plate.points.reduce(function (acc, p) { return acc + p[k]; }, 0);
        return sum / plate.points.length;
      });
      var item = { depth: project(c).depth, draw: plateDraw(plate, project) };
      (dot(b.eye, plate.toward_rods) >= 0 ? back : front).push(item);
    });
    var dmin = Infinity, dmax = -Infinity, drawn = 0;
    scene.rods.forEach(function (rod) {
      var q = rod.points.map(project);
      for (var i = 0; i + 1 < q.length; i++) {
        var depth = 0.5 * (q[i].depth + q[i + 1].depth);
        dmin = Math.min(dmin, depth); dmax = Math.max(dmax, depth);
        segments.push({ a: q[i], b: q[i + 1], depth: depth,
                        color: rod.segment_colors ? rod.segment_colors[i] : rod.color });
      }
      if (q.length > 1) drawn += 1;
    });
    var byDepth = function (u, v) { return u.depth - v.depth; };
    back.sort(byDepth); front.sort(byDepth); segments.sort(byDepth);
    axisItems(project, b).forEach(function (f) { f(); });
    back.forEach(function (it) { it.draw(); });
    var width_px = ROD_PX * Math.sqrt(view.zoom), span = (dmax - dmin) || 1;
    ctx.lineCap = "round"; ctx.lineWidth = width_px;
    segments.forEach(function (s) {
      ctx.strokeStyle = fogged(s.color, FOG * (dmax - s.depth) / span);
      ctx.beginPath(); ctx.moveTo(s.a.x, s.a.y); ctx.lineTo(s.b.x, s.b.y); ctx.stroke();
    });
    front.forEach(function (it) { it.draw(); });
    var o = project(scene.origin);
    ctx.fillStyle = "#000";
    ctx.beginPath(); ctx.arc(o.x, o.y, 3, 0, 2 * Math.PI); ctx.fill();
    ctx.font = "bold 13px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
    ctx.lineWidth = 3; ctx.strokeStyle = "rgba(255,255,255,0.9)"; ctx.fillStyle = "#000";
    scene.labels.forEach(function (label) {
      var q = project(label.at);
      ctx.strokeText(label.text, q.x, q.y); ctx.fillText(label.text, q.x, q.y);
    });
    return drawn;
  }

  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }

  // The pose block and the legs table of scene.pose (redrawn for each animation frame).
  function fillPose() {
    var pose = scene.pose;
    var box = document.getElementById("pose");
    var table = document.getElementById("legs"), head = el("tr");
    box.textContent = "";
    table.textContent = "";
    if (!pose.converged) box.appendChild(el("div", "NOT CONVERGED", "warn"));
    if (pose.flags && pose.flags.length) box.appendChild(el("div", "flags: " + pose.flags.join(", "), "warn"));
    box.appendChild(el("div", "position (mm): " + vec(pose.position_mm, 3)));
    box.appendChild(el("div", "rotation vector (deg): " + vec(pose.rotation_deg, 3)));
    ["leg", "length (mm)", "tension (N)"].forEach(function (h) { head.appendChild(el("th", h)); });
    table.appendChild(head);
    scene.rods.forEach(function (rod, i) {
      var row = el("tr"), leg = el("td"), swatch = el("span", undefined, "swatch");
      swatch.style.background = rod.color;
      leg.appendChild(swatch); leg.appendChild(document.createTextNode(String(rod.leg)));
      row.appendChild(leg);
      row.appendChild(el("td", fmt(pose.lengths_mm[i], 3)));
      row.appendChild(el("td", fmt(pose.tensions_N[i], 4)));
      table.appendChild(row);
    });
  }

  function fillPanel() {
    document.getElementById("title").textContent = scene.title;
    fillPose();
    if (scene.colorbar) {
      var cb = scene.colorbar, holder = document.getElementById("colorbar");
      var bar = el("div", undefined, "bar"), ends = el("div", undefined, "ends");
      bar.style.background = "linear-gradient(to right, " + cb.colors.join(", ") + ")";
      ends.appendChild(el("span", cb.lo.toPrecision(4)));
      ends.appendChild(el("span", cb.hi.toPrecision(4)));
      holder.appendChild(el("div", cb.label));
      holder.appendChild(bar);
      holder.appendChild(ends);
    }
  }

  // An animation (scene.frames): a time slider and a play button; frame k replaces the
  // rods, the platform plate, the origin and the pose. body.dataset.frame says which
  // frame is drawn.
  function setupFrames() {
    var frames = scene.frames, holder = el("div", undefined, "frames");
    var label = el("div"), slider = el("input"), play = el("button", "play");
    var timer = null;
    label.id = "frame-time";
    slider.type = "range"; slider.id = "frame"; slider.min = "0";
    slider.max = String(frames.length - 1); slider.value = "0"; slider.step = "1";
    play.type = "button"; play.id = "play";
    holder.appendChild(label); holder.appendChild(slider); holder.appendChild(play);
    document.getElementById("panel").appendChild(holder);
    function show(k) {
      var f = frames[k];
      scene.rods.forEach(function (rod, i) { rod.points = f.rods[i]; });
      scene.plates[1].points = f.platform;
      scene.origin = f.origin;
      scene.pose = f.pose;
      fillPose();
      label.textContent = "t = " + fmt(f.t, 4) + " s (frame " + k + " of " + (frames.length - 1) + ")";
      slider.value = String(k);
      document.body.dataset.frame = String(k);
      redraw();
    }
    function stop() { if (timer !== null) { window.clearInterval(timer); timer = null; play.textContent = "play"; } }
    slider.addEventListener("input", function () { stop(); show(Number(slider.value)); });
    play.addEventListener("click", function () {
      if (timer !== null) { stop(); return; }
      var k = Number(slider.value) >= frames.length - 1 ? 0 : Number(slider.value);
      play.textContent = "pause";
      timer = window.setInterval(function () {
        if (k >= frames.length - 1) { stop(); return; }
        k += 1; show(k);
      }, Math.max(1000 * scene.frame_dt_s, 15));
    });
    show(0);
  }

  var pending = false;
  function redraw() {
    if (pending) return;
    pending = true;
    window.requestAnimationFrame(function () { pending = false; draw(); });
  }

  function reset() {
    view.elev = scene.view.elev; view.azim = scene.view.azim; view.zoom = 1;
    redraw();
  }

  var drag = null;
  canvas.addEventListener("pointerdown", function (ev) {
    drag = { x: ev.clientX, y: ev.clientY };
    canvas.setPointerCapture(ev.pointerId);
    canvas.classList.add("dragging");
  });
  canvas.addEventListener("pointermove", function (ev) {
    if (!drag) return;
    view.azim -= 0.5 * (ev.clientX - drag.x);
    view.elev = Math.max(-89, Math.min(89, view.elev + 0.5 * (ev.clientY - drag.y)));
    drag = { x: ev.clientX, y: ev.clientY };
    redraw();
  });
  ["pointerup", "pointercancel"].forEach(function (type) {
    canvas.addEventListener(type, function () {
      drag = null;
      canvas.classList.remove("dragging");
    });
  });
  canvas.addEventListener("wheel", function (ev) {
    ev.preventDefault();
    view.zoom = Math.max(0.1, Math.min(20, view.zoom * Math.exp(-0.0015 * ev.deltaY)));
    redraw();
  }, { passive: false });
  canvas.addEventListener("dblclick", reset);
  document.getElementById("reset").addEventListener("click", reset);
  window.addEventListener("resize", redraw);

  fillPanel();
  document.getElementById("rod-count").textContent = String(draw());
  if (scene.frames) setupFrames();
  document.body.dataset.rendered = "1";
})();
