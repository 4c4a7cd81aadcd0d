// pcm serve: the live page. It runs after html_view.js (window.pcmView) and talks to the
// server over a WebSocket at /ws (messages: pcm.app.live). Modes: "ik" (drag the target
// sphere or move the pose sliders; a platform force), "fk" (leg-length sliders) and
// "simulate" (a CSV of lengths or poses against time, played with the time slider).
// Each move is sent when the previous answer has arrived (the newest move wins), so a
// slow answer never queues a backlog. body.dataset.answers counts the answers drawn,
// body.dataset.status is the last answer's status (ok, flagged, unreachable, error, busy).
// The socket presents the token of the page's own URL (?token=..., printed by pcm serve).
(function () {
  "use strict";
  var view = window.pcmView;
  if (!view) return;
  var live = view.scene.live, el = view.el, fmt = view.fmt;
  var panel = document.getElementById("panel");
  var box = el("div"); box.id = "live";
  var status = el("div", "connecting...", ""); status.id = "status";
  var verdict = el("div", "", "hint"); verdict.id = "verdict";
  var cond = el("div", "", "hint"); cond.id = "condition";
  panel.insertBefore(box, document.getElementById("pose"));
  var sliders = {}, answers = 0, inflight = false, queued = null, nextId = 1, mode = null;
  var animation = null;

  function setStatus(text, cls) { status.textContent = text; status.className = cls || ""; }

  function slider(group, key, name, range, value, step, unit) {
    var label = el("label"), input = el("input"), out = el("output");
    label.appendChild(el("span", name, "name"));
    input.type = "range"; input.min = String(range[0]); input.max = String(range[1]);
    input.step = String(step); input.value = String(value); input.id = key;
    out.textContent = fmt(value, 1) + " " + unit;
    input.addEventListener("input", function () {
      out.textContent = fmt(Number(input.value), 1) + " " + unit;
      if (key.indexOf("pos") === 0) placeTarget();
      send();
    });
    label.appendChild(input); label.appendChild(out); group.appendChild(label);
    sliders[key] = input;
  }

  function values(prefix, n) {
    var v = [];
    for (var i = 0; i < n; i++) v.push(Number(sliders[prefix + i].value));
    return v;
  }

  function message() {
    var load = { force_N: values("force", 3), moment_Nmm: [0, 0, 0] };
    if (mode === "ik") {
      return Object.assign({ type: "ik", position_mm: values("pos", 3),
                             rotation_deg: values("rot", 3) }, load);
    }
    return Object.assign({ type: "fk", lengths_mm: values("len", view.scene.rods.length) }, load);
  }

  // --- the socket ---
  var token = new URLSearchParams(location.search).get("token") || "";
  var ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host +
                         "/ws?token=" + encodeURIComponent(token));
  var lastSent = null;
  function post(msg) {
    msg.id = nextId++;
    lastSent = msg;
    inflight = true;
    ws.send(JSON.stringify(msg));
  }
  function send() {
    if (mode !== "ik" && mode !== "fk") return;
    var msg = message();
    if (inflight || ws.readyState !== 1) { queued = msg; return; }
    post(msg);
  }
  ws.addEventListener("open", function () {
    var start = live.start;
    if (start.status === "ok") setStatus("connected: the start state is ok", "");
    else setStatus("connected; the start state is flagged: " + start.flags.join(", "), "flagged");
    verdict.textContent = start.verdict;
    document.body.dataset.connected = "1";
  });
  ws.addEventListener("close", function (ev) {
    if (document.body.dataset.status !== "busy") {
      setStatus("disconnected from the server" + (ev.reason ? ": " + ev.reason : ""), "bad");
    }
  });
  ws.addEventListener("message", function (ev) {
    var msg = JSON.parse(ev.data);
    if (msg.type !== "progress") inflight = false;
    if (msg.type === "state") showState(msg);
    else if (msg.type === "progress") setStatus("simulating: " + Math.round(100 * msg.fraction) + " %", "");
    else if (msg.type === "animation") showAnimation(msg);
    else if (msg.type === "error" || msg.type === "busy") {
      setStatus(msg.error, "bad"); document.body.dataset.status = msg.type;
    }
    answers += 1;
    document.body.dataset.answers = String(answers);
    if (queued && !inflight) { var q = queued; queued = null; post(q); }
  });

  function showState(msg) {
    if (msg.ok) {
      view.show(msg.frame);
      sync(msg.frame.pose);
      setStatus("ok (" + fmt(msg.solve_ms, 1) + " ms)", "");
      target.material.color.set(0x2a9d3a);
    } else if (msg.status === "flagged") {
      setStatus("flagged: " + msg.flags.join(", ") + " (the robot stays at the last good state)", "flagged");
      target.material.color.set(0xe08a00);
    } else {
      setStatus("unreachable (the robot stays at the last good state)", "bad");
      target.material.color.set(0xcc0000);
    }
    verdict.textContent = msg.verdict || "";
    cond.textContent = "Jacobian condition number: " + (msg.jacobian_condition === null ? "inf" : msg.jacobian_condition.toPrecision(4));
    document.body.dataset.status = msg.status;
    view.redraw();
  }

  // the sliders of the other mode follow the state shown
  function sync(p) {
    var set = function (key, v) {
      var s = sliders[key];
      if (!s) return;
      s.value = String(v);
      s.parentNode.querySelector("output").textContent = fmt(v, 1) + " " + (key.indexOf("rot") === 0 ? "deg" : "mm");
    };
    if (mode !== "fk") p.lengths_mm.forEach(function (v, i) { set("len" + i, v); });
    if (mode !== "ik") {
      p.position_mm.forEach(function (v, k) { set("pos" + k, v); });
      p.rotation_deg.forEach(function (v, k) { set("rot" + k, v); });
      placeTarget();
    }
  }

  // --- the target marker (ik mode): a sphere that TransformControls moves ---
  var target = new THREE.Mesh(new THREE.SphereGeometry(0.012 * view.diagonal, 20, 14),
    new THREE.MeshLambertMaterial({ color: 0x2a9d3a, transparent: true, opacity: 0.6 }));
  view.world.add(target);
  var gizmo = new THREE.TransformControls(view.camera, view.renderer.domElement);
  gizmo.setSize(0.8);
  gizmo.attach(target);
  view.world.add(gizmo.getHelper());
  gizmo.addEventListener("dragging-changed", function (ev) { view.controls.enabled = !ev.value; });
  gizmo.addEventListener("change", view.redraw);
  gizmo.addEventListener("objectChange", function () {
    var p = target.position.toArray();
    for (var k = 0; k < 3; k++) {
      sliders["pos" + k].value = String(Math.round(10 * p[k]) / 10);
      sliders["pos" + k].dispatchEvent(new Event("input"));
    }
  });
  function placeTarget() { target.position.fromArray(values("pos", 3)); view.redraw(); }

  // --- the controls of each mode ---
  function fieldset(title) { var f = el("fieldset"); f.appendChild(el("legend", title)); return f; }
  var pose = view.scene.pose, r = live.ranges;
  var modeRow = el("div"), groups = {};
  live.modes.forEach(function (m) {
    var b = el("button", { ik: "drive the pose (IK)", fk: "drive the lengths (FK)", simulate: "simulate" }[m]);
    b.type = "button"; b.id = "mode-" + m;
    b.addEventListener("click", function () { setMode(m); });
    modeRow.appendChild(b);
  });
  box.appendChild(modeRow);
  groups.ik = fieldset("platform target (rotation vector)");
  ["x", "y", "z"].forEach(function (a, k) {
    slider(groups.ik, "pos" + k, a + " (mm)", r.position_mm[k], pose.position_mm[k], 0.1, "mm");
  });
  ["rx", "ry", "rz"].forEach(function (a, k) {
    slider(groups.ik, "rot" + k, a + " (deg)", r.rotation_deg[k], pose.rotation_deg[k], 0.1, "deg");
  });
  groups.fk = fieldset("leg lengths");
  view.scene.rods.forEach(function (rod, i) {
    slider(groups.fk, "len" + i, "L" + rod.leg + " (mm)", r.lengths_mm[i], pose.lengths_mm[i], 0.1, "mm");
  });
  var loads = fieldset("platform force (N, base frame)");
  ["fx", "fy", "fz"].forEach(function (a, k) { slider(loads, "force" + k, a + " (N)", r.force_N[k], 0, 0.01, "N"); });
  groups.simulate = fieldset("simulate (pcm simulate's CSV files)");
  var file = el("input"), kind = el("select"), dt = el("input"), run = el("button", "run");
  file.type = "file"; file.id = "sim-file"; file.accept = ".csv,text/csv";
  ["lengths", "poses"].forEach(function (k) { var o = el("option", k + " file"); o.value = k; kind.appendChild(o); });
  kind.id = "sim-kind";
  dt.type = "number"; dt.id = "sim-dt"; dt.value = "0.008333"; dt.step = "any"; dt.min = "0";
  run.type = "button"; run.id = "sim-run";
  [file, kind, el("span", " dt (s) "), dt, run].forEach(function (e) { groups.simulate.appendChild(e); });
  run.addEventListener("click", function () {
    if (!file.files.length) { setStatus("choose a CSV file first", "bad"); return; }
    file.files[0].text().then(function (csv) { simulate(kind.value, csv, Number(dt.value)); });
  });
  Object.keys(groups).forEach(function (m) { box.appendChild(groups[m]); });
  box.appendChild(loads);
  box.appendChild(status); box.appendChild(verdict); box.appendChild(cond);

  function simulate(kind, csv, dtValue) {
    setStatus("simulating...", "");
    post({ type: "simulate", kind: kind, csv: csv, dt_s: dtValue });
  }

  function showAnimation(msg) {
    if (animation) animation.remove();
    var s = msg.scene;
    animation = view.setupFrames(s.frames, s.frame_dt_s);
    verdict.textContent = "";                // the live state's, not the frames'
    cond.textContent = "";
    setStatus(msg.completed ? "simulated " + s.frames.length + " frames" : msg.message, msg.completed ? "" : "bad");
    document.body.dataset.status = msg.completed ? "ok" : "error";
  }

  function setMode(m) {
    mode = m;
    Object.keys(groups).forEach(function (k) { groups[k].hidden = k !== m; });
    loads.hidden = m === "simulate";
    target.visible = m === "ik"; gizmo.enabled = m === "ik"; gizmo.getHelper().visible = m === "ik";
    if (m !== "simulate" && animation) { animation.remove(); animation = null; }
    live.modes.forEach(function (k) { document.getElementById("mode-" + k).disabled = k === m; });
    document.body.dataset.mode = m;
    view.redraw();
  }
  setMode(live.modes[0]);
  placeTarget();
  window.dispatchEvent(new Event("resize"));     // refit the view beside the grown panel
  window.pcmLive = { send: send, simulate: simulate, setMode: setMode, sliders: sliders,
                     lastSent: function () { return lastSent; } };
})();
