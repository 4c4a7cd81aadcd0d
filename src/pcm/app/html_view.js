// pcm 3-D view: the scene embedded as JSON (#pcm-data) drawn with three.js (the global
// THREE of the vendored bundle, src/pcm/vendor/three.min.js, inlined before this script).
// Coordinates are mm in the base frame, z up. The camera is orthographic and orbits the
// centre of the scene's bounding box; its first view is the PNG's (matplotlib's
// elevation and azimuth, degrees). Rods are tubes (leg colours, or coloured per segment),
// plates translucent polygons, labels and tick values HTML text placed by three's
// CSS2DRenderer. Drag orbits (OrbitControls), the wheel zooms, right-drag pans, "reset
// view" or a double-click returns to the first view.
//
// window.pcmView is the page's handle for other scripts (the live page of pcm serve):
// show(frame) replaces the rods, platform plate, origin and pose ({rods, platform,
// origin, pose} as in pcm.app.html_view.frame_data), setupFrames(frames, dt) adds a time
// slider, world/camera/controls/renderer/redraw give access to the drawing.
(function () {
  "use strict";
  var scene = JSON.parse(document.getElementById("pcm-data").textContent);
  var holder = document.getElementById("view");
  var lo = scene.bounds.lo, hi = scene.bounds.hi;
  var centre = new THREE.Vector3(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2]));
  var diagonal = Math.max(Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]), 1e-9);
  var ROD_RADIUS = 0.005 * diagonal;    // drawn radius (mm): real wires would be hairlines
  var RADIAL = 10;                      // tube facets

  function v3(p) { return new THREE.Vector3(p[0], p[1], p[2]); }

  // v with `digits` decimals; a value that rounds to zero prints as 0, never -0
  function fmt(v, digits) {
    var text = Number(v).toFixed(digits);
    return Number(text) === 0 ? (0).toFixed(digits) : text;
  }

  function vec(v, digits) {
    return "[" + v.map(function (x) { return fmt(x, digits); }).join(", ") + "]";
  }

  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }

  // "rgba(r, g, b, a)" as a THREE.Color and an opacity
  function rgba(css) {
    var m = css.match(/rgba?\(([^)]*)\)/);
    var parts = m ? m[1].split(",").map(Number) : [128, 128, 128, 1];
    return { color: new THREE.Color(parts[0] / 255, parts[1] / 255, parts[2] / 255).convertSRGBToLinear(),
             opacity: parts.length > 3 ? parts[3] : 1 };
  }

  var renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true });
  } catch (e) {
    holder.appendChild(el("p", "This page needs WebGL, which this browser does not offer: " + e.message, "warn"));
    document.body.dataset.rendered = "0";
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  holder.appendChild(renderer.domElement);
  var labels = new THREE.CSS2DRenderer();
  labels.domElement.className = "labels";
  holder.appendChild(labels.domElement);

  var world = new THREE.Scene();
  world.background = new THREE.Color(0xffffff);
  var camera = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.01 * diagonal, 20 * diagonal);
  camera.up.set(0, 0, 1);
  var e0 = scene.view.elev * Math.PI / 180, a0 = scene.view.azim * Math.PI / 180;
  camera.position.copy(centre).add(new THREE.Vector3(Math.cos(e0) * Math.cos(a0),
    Math.cos(e0) * Math.sin(a0), Math.sin(e0)).multiplyScalar(4 * diagonal));
  camera.lookAt(centre);
  world.add(camera);
  world.add(new THREE.AmbientLight(0xffffff, 1.9));
  var sun = new THREE.DirectionalLight(0xffffff, 1.6);   // from over the viewer's shoulder
  sun.position.set(0.5, 1, 1);
  camera.add(sun);
  camera.add(sun.target);
  sun.target.position.set(0, 0, -1);

  var controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.enableDamping = false;
  controls.zoomSpeed = 1.2;
  controls.minZoom = 0.1; controls.maxZoom = 20;
  controls.update();
  controls.saveState();

  function text(label, at, cls) {
    var div = el("div", label, cls);
    var obj = new THREE.CSS2DObject(div);
    obj.position.copy(v3(at));
    return obj;
  }

  // --- the static parts: axes with ticks (mm) along three edges of the bounding box ---
  function axes() {
    var group = new THREE.Group(), pts = [];
    var edges = [
      function (t) { return [t, lo[1], lo[2]]; },
      function (t) { return [hi[0], t, lo[2]]; },
      function (t) { return [lo[0], lo[1], t]; }
    ];
    var tick = 0.015 * diagonal;
    var out = [[0, -1, 0], [1, 0, 0], [-1, -1, 0]];
    edges.forEach(function (at, k) {
      pts.push(v3(at(lo[k])), v3(at(hi[k])));
      var o = v3(out[k]).normalize();
      scene.ticks[k].forEach(function (t) {
        var p = v3(at(t));
        pts.push(p, p.clone().addScaledVector(o, tick));
        group.add(text(String(Math.round(t * 1000) / 1000),
          p.clone().addScaledVector(o, 3 * tick).toArray(), "tick"));
      });
      group.add(text("xyz"[k] + " (" + scene.units + ")",
        v3(at(0.5 * (lo[k] + hi[k]))).addScaledVector(o, 7 * tick).toArray(), "axis"));
    });
    group.add(new THREE.LineSegments(new THREE.BufferGeometry().setFromPoints(pts),
      new THREE.LineBasicMaterial({ color: 0x888888 })));
    return group;
  }
  world.add(axes());
  scene.labels.forEach(function (label) { world.add(text(label.text, label.at, "leg-label")); });

  // --- the parts a frame replaces: rods, plates, origin, labels ---
  function tube(rod) {
    var pts = rod.points.map(v3);
    if (pts.length < 2) return null;
    var segments = 2 * (pts.length - 1);
    var curve = new THREE.CatmullRomCurve3(pts, false, "centripetal");
    var geometry = new THREE.TubeGeometry(curve, segments, ROD_RADIUS, RADIAL, false);
    var material;
    if (rod.segment_colors) {
      var colors = [], rings = segments + 1, n = rod.segment_colors.length;
      for (var j = 0; j < rings; j++) {
        var c = new THREE.Color(rod.segment_colors[Math.min(n - 1, Math.floor(j * n / rings))]);
        for (var r = 0; r <= RADIAL; r++) colors.push(c.r, c.g, c.b);
      }
      geometry.setAttribute("color", new THREE.Float32BufferAttribute(colors, 3));
      material = new THREE.MeshLambertMaterial({ vertexColors: true });
    } else {
      material = new THREE.MeshLambertMaterial({ color: new THREE.Color(rod.color) });
    }
    return new THREE.Mesh(geometry, material);
  }

  function plate(p) {
    var pts = p.points.map(v3), c = new THREE.Vector3();
    pts.forEach(function (q) { c.add(q); });
    c.multiplyScalar(1 / pts.length);
    var pos = [];
    for (var i = 0; i < pts.length; i++) {       // a fan about the centroid
      var a = pts[i], b = pts[(i + 1) % pts.length];
      pos.push(c.x, c.y, c.z, a.x, a.y, a.z, b.x, b.y, b.z);
    }
    var g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
    var fill = rgba(p.fill), edge = rgba(p.edge);
    var group = new THREE.Group();
    group.add(new THREE.Mesh(g, new THREE.MeshBasicMaterial({
      color: fill.color, opacity: fill.opacity, transparent: true, side: THREE.DoubleSide,
      depthWrite: false })));
    var loop = pts.concat([pts[0]]);
    group.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(loop),
      new THREE.LineBasicMaterial({ color: edge.color, opacity: edge.opacity, transparent: true })));
    return group;
  }

  var moving = new THREE.Group();
  world.add(moving);

  function dispose(obj) {
    obj.traverse(function (o) {
      if (o.geometry) o.geometry.dispose();
      if (o.material) o.material.dispose();
      if (o.element && o.element.parentNode) o.element.parentNode.removeChild(o.element);
    });
  }

  // Rebuild the moving parts from scene.rods, scene.plates and scene.origin;
  // returns how many rods were drawn.
  function build() {
    while (moving.children.length) {
      var child = moving.children.pop();
      dispose(child);
    }
    var drawn = 0;
    scene.rods.forEach(function (rod) {
      var mesh = tube(rod);
      if (mesh) { moving.add(mesh); drawn += 1; }
    });
    scene.plates.forEach(function (p) { moving.add(plate(p)); });
    var dot = new THREE.Mesh(new THREE.SphereGeometry(1.6 * ROD_RADIUS, 16, 12),
      new THREE.MeshBasicMaterial({ color: 0x000000 }));
    dot.position.copy(v3(scene.origin));
    moving.add(dot);
    return drawn;
  }

  // The camera's frustum fitted to the holder, the scene centred right of the panel
  // (where it floats) when the window is wide enough.
  function fit() {
    var width = holder.clientWidth || window.innerWidth;
    var height = holder.clientHeight || window.innerHeight;
    var panel = document.getElementById("panel").offsetWidth + 16;
    var left = width >= 2.2 * panel ? panel : 0;
    var half = 0.5 * diagonal / 0.9;                  // mm shown each side of the centre
    var px = Math.min(width - left, height) / (2 * half);   // px per mm at zoom 1
    var shift = left / 2 / px;
    camera.left = -width / 2 / px - shift; camera.right = width / 2 / px - shift;
    camera.top = height / 2 / px; camera.bottom = -height / 2 / px;
    camera.updateProjectionMatrix();
    renderer.setSize(width, height);
    labels.setSize(width, height);
  }

  function render() {
    renderer.render(world, camera);
    labels.render(world, camera);
  }

  var pending = false;
  function redraw() {
    if (pending) return;
    pending = true;
    window.requestAnimationFrame(function () { pending = false; render(); });
  }

  // The pose block and the legs table of scene.pose; each length and tension cell keeps
  // its full value in data-value (mm, N).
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
      [[pose.lengths_mm[i], 3, "length"], [pose.tensions_N[i], 4, "tension"]].forEach(function (c) {
        var cell = el("td", fmt(c[0], c[1]), c[2]);
        cell.dataset.value = String(c[0]);
        row.appendChild(cell);
      });
      table.appendChild(row);
    });
  }

  function fillPanel() {
    document.getElementById("title").textContent = scene.title;
    fillPose();
    if (scene.colorbar) {
      var cb = scene.colorbar, box = document.getElementById("colorbar");
      var bar = el("div", undefined, "bar"), ends = el("div", undefined, "ends");
      bar.style.background = "linear-gradient(to right, " + cb.colors.join(", ") + ")";
      ends.appendChild(el("span", cb.lo.toPrecision(4)));
      ends.appendChild(el("span", cb.hi.toPrecision(4)));
      box.appendChild(el("div", cb.label));
      box.appendChild(bar);
      box.appendChild(ends);
    }
  }

  // Replace the moving parts and the pose by those of `frame` ({rods: [(k, 3)],
  // platform: (m, 3), origin, pose[, labels]}, mm) and redraw.
  function show(frame) {
    scene.rods.forEach(function (rod, i) {
      rod.points = frame.rods[i];
      if (frame.segment_colors) rod.segment_colors = frame.segment_colors[i];
    });
    scene.plates[1].points = frame.platform;
    scene.origin = frame.origin;
    scene.pose = frame.pose;
    fillPose();
    var count = build();
    document.getElementById("rod-count").textContent = String(count);
    redraw();
    return count;
  }

  // An animation (scene.frames): a time slider and a play button; body.dataset.frame
  // says which frame is drawn.
  function setupFrames(frames, dt) {
    var box = el("div", undefined, "frames");
    var label = el("div"), slider = el("input"), play = el("button", "play");
    var timer = null;
    label.id = "frame-time";
    slider.type = "range"; slider.id = "frame"; slider.min = "0";
    slider.max = String(frames.length - 1); slider.value = "0"; slider.step = "1";
    play.type = "button"; play.id = "play";
    box.appendChild(label); box.appendChild(slider); box.appendChild(play);
    document.getElementById("panel").appendChild(box);
    function at(k) {
      var f = frames[k];
      show(f);
      label.textContent = "t = " + fmt(f.t, 4) + " s (frame " + k + " of " + (frames.length - 1) + ")";
      slider.value = String(k);
      document.body.dataset.frame = String(k);
    }
    function stop() { if (timer !== null) { window.clearInterval(timer); timer = null; play.textContent = "play"; } }
    slider.addEventListener("input", function () { stop(); at(Number(slider.value)); });
    play.addEventListener("click", function () {
      if (timer !== null) { stop(); return; }
      var k = Number(slider.value) >= frames.length - 1 ? 0 : Number(slider.value);
      play.textContent = "pause";
      timer = window.setInterval(function () {
        if (k >= frames.length - 1) { stop(); return; }
        k += 1; at(k);
      }, Math.max(1000 * dt, 15));
    });
    at(0);
    return { remove: function () { stop(); box.remove(); } };
  }

  function reset() { controls.reset(); redraw(); }

  controls.addEventListener("change", redraw);
  renderer.domElement.addEventListener("dblclick", reset);
  document.getElementById("reset").addEventListener("click", reset);
  window.addEventListener("resize", function () { fit(); redraw(); });

  fit();
  fillPanel();
  var drawn = build();
  document.getElementById("rod-count").textContent = String(drawn);
  render();
  if (scene.frames) setupFrames(scene.frames, scene.frame_dt_s);
  window.pcmView = { scene: scene, show: show, fillPose: fillPose, setupFrames: setupFrames,
                     redraw: redraw, render: render, world: world, camera: camera,
                     controls: controls, renderer: renderer, v3: v3, el: el, fmt: fmt,
                     diagonal: diagonal };
  document.body.dataset.rendered = "1";
})();
