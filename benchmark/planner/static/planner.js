// uavbench planner: edit the mission on a map (metric missions on Leaflet's CRS.Simple: [y, x]; geographic
// ones in lon/lat over a base map), solve through the server's worker, draw what was solved. The mission
// is versioned on the server: every edit is sent with the version it was made from, a page polls the
// version and the current job, reloads what another tab changed and reattaches to a job after a reload.
// Every number shown is the server's validator's for the routes drawn; what an edit invalidates is greyed
// and labelled stale.
"use strict";

const $ = (id) => document.getElementById(id);
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const color = (k) => COLORS[k % COLORS.length];
let map = null, layers = null, origin = null;
let mission = null, version = 0, lastJSON = null, draft = [];
const undo = [];  // missions before each edit, newest last
let shown = null;  // the solution drawn: {run, version}
let charted = null;  // the front or fleet chart: {version}
let attached = null, followed = null;  // the job this page follows now, and the last one it took up
let saving = Promise.resolve(), pending = 0, saves = 0;  // mission writes, one at a time
let playing = null;
const geoOf = new Map();  // "x,y" -> L.latLng, for a geographic mission

const ll = (x, y) => (origin ? geoOf.get(`${x},${y}`) : L.latLng(y, x));
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// mission data is shown as text, never parsed as markup: tooltips get an element with textContent (a
// string given to Leaflet would be innerHTML), and nothing in this file sets innerHTML
const text = (s) => { const e = document.createElement("span"); e.textContent = s; return e; };
const fmt = (v, d = 2) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d));
const isDynamic = (o) => o.active !== undefined || o.track !== undefined;
const missionUnit = () => (mission.obstacles.some(isDynamic) ? "s" : "m");  // f1, f2: times on a dynamic one

// the header token the server put in this page (served only with the cookie): every API request carries it
const HEADERS = { "Content-Type": "application/json",
                  "X-Uavbench-Token": document.querySelector("meta[name=uavbench-token]").content };

async function api(method, path, body) {
  const res = await fetch(path, { method, headers: HEADERS,
                                  body: body === undefined ? undefined : JSON.stringify(body) });
  const data = await res.json();
  if (!res.ok) throw { ...(data.error || { message: res.statusText }), status: res.status, version: data.version };
  return data;
}
const say = (id, err) => { $(id).textContent = (err.field ? err.field + ": " : "") + (err.reason || err.message); };

async function prepare(points) {
  // fetch the lon/lat of every local point not seen yet (one request), so that ll() can stay synchronous
  if (!origin) return;
  const missing = points.filter(([x, y]) => !geoOf.has(`${x},${y}`));
  if (!missing.length) return;
  const r = await api("POST", "/api/project", { to: "geo", points: missing });
  missing.forEach(([x, y], k) => geoOf.set(`${x},${y}`, L.latLng(r.points[k][1], r.points[k][0])));
}

async function toLocal(lonlats) {
  if (!origin) return lonlats;
  return (await api("POST", "/api/project", { to: "local", points: lonlats })).points;
}
const fromView = async (latlng) => (await toLocal([[latlng.lng, latlng.lat]]))[0];

function obstaclePoints(o) {
  if (o.points) return o.points;
  if (o.x_from !== undefined) return [[o.x_from, o.y], [o.x_to, o.y]];
  return [o.from, o.to];
}

function missionPoints() {
  const b = mission.map.bounds || [0, 0, 100, 100];
  const pts = [[b[0], b[1]], [b[2], b[3]], [b[0], b[3]], [b[2], b[1]]];
  for (const w of mission.waypoints) pts.push([w.x, w.y]);
  for (const o of mission.obstacles) pts.push(...obstaclePoints(o));
  return pts;
}
const tool = () => document.querySelector("input[name=tool]:checked").value;

// ------------------------------------------------------------------ the mission: form, edits, versions

const FIELDS = ["name", "sizes", "speed", "altitude", "model", "resolution", "clearance"];

function formToMission() {
  mission.name = $("name").value;
  mission.fleet.sizes = $("sizes").value.split(",").map((s) => Number(s.trim()));
  mission.fleet.speed = Number($("speed").value);
  mission.fleet.altitude = Number($("altitude").value);
  mission.map.model = $("model").value;
  mission.map.resolution = Number($("resolution").value);
  mission.map.clearance = Number($("clearance").value);
}

function missionToForm() {
  $("name").value = mission.name;
  $("sizes").value = mission.fleet.sizes.join(",");
  $("speed").value = mission.fleet.speed ?? 20;
  $("altitude").value = mission.fleet.altitude ?? 0;
  $("model").value = mission.map.model;
  $("resolution").value = mission.map.resolution ?? 1;
  $("clearance").value = mission.map.clearance ?? 0;
  // shown to the centimetre; the mission keeps its exact bounds until this field is edited
  $("bounds").value = (mission.map.bounds || [0, 0, 100, 100]).map((v) => +v.toFixed(2)).join(", ");
  $("uavs").value = $("uavs").value || mission.fleet.sizes[0] || 2;
}

function grow(x, y) {
  // bounds that take in (x, y) with a margin; on a grid map by whole cells, so the lattice stays put
  const m = mission.map, b = m.bounds;
  if (!b || (x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3])) return;
  const r = m.model === "grid" && m.resolution > 0 ? m.resolution : 0.01, pad = Math.max(r, 1);
  const down = (v, v0) => Math.floor(1000 * (v0 - Math.ceil((v0 - v) / r) * r)) / 1000;
  const up = (v, v0) => Math.ceil(1000 * (v0 + Math.ceil((v - v0) / r) * r)) / 1000;
  // only the sides passed move (outward, to the mm); the others keep their exact values
  m.bounds = [x < b[0] ? down(x - pad, b[0]) : b[0], y < b[1] ? down(y - pad, b[1]) : b[1],
              x > b[2] ? up(x + pad, b[0]) : b[2], y > b[3] ? up(y + pad, b[1]) : b[3]];
}

function edited() {
  // an edit made here: keep the one before it for Undo, then send it (writes go one at a time, each
  // with the version the previous one returned)
  formToMission();
  const now = JSON.stringify(mission);
  if (lastJSON !== null && now !== lastJSON) undo.push(lastJSON);
  if (undo.length > 200) undo.shift();
  lastJSON = now;
  return send();
}

function send() {
  $("undo").disabled = !undo.length;
  for (const id of ["mission-error", "mission-ok", "solve-error", "keep-error", "keep"]) $(id).textContent = "";
  const body = { mission: JSON.parse(lastJSON) };
  pending++;
  saving = saving.then(async () => {
    let bad = null;
    try {
      const r = await api("PUT", "/api/mission", { ...body, version });
      version = r.version;
      $("mission-ok").textContent = "valid: " + r.summary;
    } catch (err) {
      if (err.status === 409) { pending--; saves++; await reload("this mission was changed in another tab: reloaded it; the edit made here was not kept"); return; }
      if (err.version !== undefined) version = err.version;
      say("mission-error", err);
      const byId = /waypoints\[id=(\d+)\]/.exec(err.field || ""), byIndex = /waypoints\[(\d+)\]/.exec(err.field || "");
      if (byId) bad = Number(byId[1]);
      else if (byIndex && mission.waypoints[Number(byIndex[1])]) bad = mission.waypoints[Number(byIndex[1])].id;
    }
    pending--; saves++;
    markStale();
    await drawMission(bad);
  });
  return saving;
}

function showCheck(check) {
  // the server's verdict on the mission as it stands (what `uavbench check` says of it)
  $("mission-ok").textContent = check.ok ? "valid: " + check.summary : "";
  $("mission-error").textContent = "";
  if (!check.ok && mission.waypoints.length) say("mission-error", check.error);
}

async function reload(note) {
  const r = await api("GET", "/api/mission");
  mission = r.mission; version = r.version; lastJSON = JSON.stringify(mission);
  missionToForm();
  showCheck(r.check);
  $("sync").textContent = note || "";
  markStale();
  await drawMission(null);
}

$("undo").onclick = () => {
  if (!undo.length) return;
  mission = JSON.parse(undo.pop()); lastJSON = JSON.stringify(mission);
  missionToForm(); fit(); send();
};
document.addEventListener("keydown", (e) => {
  if ((e.ctrlKey || e.metaKey) && e.key === "z" && !["INPUT", "SELECT"].includes(document.activeElement.tagName)) {
    e.preventDefault(); $("undo").click();
  }
});

// ------------------------------------------------------------------ drawing the mission

async function fit() {
  await prepare(missionPoints());
  const b = mission.map.bounds || [0, 0, 100, 100];
  map.fitBounds([ll(b[0], b[1]), ll(b[2], b[3])]);
}

function obstacleAt(o, t) {
  // a dynamic obstacle at time t: present during its windows, translated along its track (clamped)
  const on = !o.active || o.active.some(([a, b]) => a <= t && t <= b);
  let dx = 0, dy = 0;
  if (o.track && o.track.length) {
    const tr = o.track, k = tr.findIndex((p) => p[0] > t);
    if (k === -1) [, dx, dy] = tr[tr.length - 1];
    else if (k === 0) [, dx, dy] = tr[0];
    else {
      const [t0, x0, y0] = tr[k - 1], [t1, x1, y1] = tr[k], s = (t - t0) / (t1 - t0);
      dx = x0 + s * (x1 - x0); dy = y0 + s * (y1 - y0);
    }
  }
  return { on, points: obstaclePoints(o).map(([x, y]) => [x + dx, y + dy]) };
}

function shapeOf(o, pts, style) {
  return o.points ? L.polygon(pts.map((p) => ll(...p)), style) : L.polyline(pts.map((p) => ll(...p)), { ...style, weight: 4 });
}

async function drawMission(badId) {
  await prepare(missionPoints());
  layers.waypoints.clearLayers();
  layers.obstacles.clearLayers();
  const b = mission.map.bounds;
  if (b) L.rectangle([ll(b[0], b[1]), ll(b[2], b[3])], { color: "#999", weight: 1, fill: false, interactive: false }).addTo(layers.obstacles);
  mission.obstacles.forEach((o, k) => {
    if (isDynamic(o)) return;  // drawn at the slider's time (drawTime)
    const shape = shapeOf(o, obstaclePoints(o), { color: "#444", className: "obstacle" });
    shape.on("click", (e) => { if (tool() === "delete") { L.DomEvent.stop(e); mission.obstacles.splice(k, 1); edited(); } });
    shape.addTo(layers.obstacles);
  });
  for (const w of mission.waypoints) {
    const depot = w.id === mission.depots.start ? (w.id === mission.depots.end ? "S/E" : "S") : w.id === mission.depots.end ? "E" : "";
    const m = L.circleMarker(ll(w.x, w.y), { radius: depot ? 8 : 6, color: depot ? "#000" : "#555",
      fillColor: depot ? "#ffd700" : "#fff", fillOpacity: 1, className: "waypoint" + (w.id === badId ? " bad-marker" : "") });
    m.bindTooltip(text(`${w.id}${depot ? " " + depot : ""}`), { permanent: true, direction: "right", className: "wp-label" });
    m.on("click", (e) => { L.DomEvent.stop(e); clickWaypoint(w); });
    m.on("mousedown", (e) => { if (tool() === "waypoint") startDrag(w, m, e); });
    m.addTo(layers.waypoints);
  }
  await drawTime();
  items();
}

async function items() {
  // the mission items: every waypoint with its coordinates (lon/lat on a geographic mission) and altitude
  const rows = mission.waypoints;
  await prepare(rows.map((w) => [w.x, w.y]));
  const alt = mission.fleet.altitude ?? 0, body = $("items").tBodies[0];
  body.replaceChildren();
  $("items-head").replaceChildren(...(origin ? ["id", "lon", "lat", "alt m", ""] : ["id", "x m", "y m", "alt m", ""])
    .map((h) => { const th = document.createElement("th"); th.textContent = h; return th; }));
  for (const w of rows) {
    const tr = body.insertRow();
    tr.className = "item";
    const role = w.id === mission.depots.start ? "S" : "", end = w.id === mission.depots.end ? "E" : "";
    tr.insertCell().textContent = w.id;
    const [a, b] = origin ? [ll(w.x, w.y).lng, ll(w.x, w.y).lat] : [w.x, w.y];
    for (const [k, v] of [[0, a], [1, b]]) {
      const input = document.createElement("input");
      input.type = "number"; input.step = "any"; input.value = origin ? v.toFixed(7) : +v.toFixed(3);
      input.className = k ? "item-b" : "item-a";
      input.onchange = async () => {
        const [p, q] = [...tr.querySelectorAll("input")].map((i) => Number(i.value));
        const [x, y] = (await toLocal([[p, q]]))[0];
        [w.x, w.y] = snap(x, y); grow(w.x, w.y); missionToForm(); edited();
      };
      tr.insertCell().appendChild(input);
    }
    const z = document.createElement("input");
    z.type = "number"; z.step = "any"; z.value = alt; z.className = "item-alt"; z.title = "the fleet's altitude (one for every item)";
    z.onchange = () => { $("altitude").value = z.value; edited(); };
    tr.insertCell().appendChild(z);
    tr.insertCell().textContent = role + (role && end ? "/" : "") + end;
  }
}

function startDrag(w, marker, e) {
  map.dragging.disable();
  const move = (ev) => marker.setLatLng(ev.latlng);
  const up = async (ev) => {
    map.off("mousemove", move); map.off("mouseup", up); map.dragging.enable();
    const [px, py] = await fromView(ev.latlng);
    const [x, y] = snap(px, py);
    if (x !== w.x || y !== w.y) { w.x = x; w.y = y; grow(x, y); missionToForm(); edited(); }
  };
  map.on("mousemove", move); map.on("mouseup", up);
  L.DomEvent.stop(e);
}

const round = (v) => Math.round(v * 1000) / 1000;

function clickWaypoint(w) {
  const t = tool();
  if (t === "start") mission.depots.start = w.id;
  else if (t === "end") mission.depots.end = w.id;
  else if (t === "delete") mission.waypoints = mission.waypoints.filter((v) => v !== w);
  else return;
  edited();
}

function snap(x, y) {
  // on a grid map a click lands on the nearest grid node (waypoints sit on nodes there)
  const m = mission.map;
  if (m.model !== "grid" || !(m.resolution > 0) || !m.bounds) return [round(x), round(y)];
  const r = m.resolution, [x0, y0] = m.bounds;
  return [round(x0 + Math.round((x - x0) / r) * r), round(y0 + Math.round((y - y0) / r) * r)];
}

async function mapClick(e) {
  const [px, py] = await fromView(e.latlng);
  const [x, y] = snap(px, py), t = tool();
  if (t === "waypoint") {
    const id = mission.waypoints.reduce((a, w) => Math.max(a, w.id), 0) + 1;
    grow(x, y); missionToForm();
    mission.waypoints.push({ id, x, y });
    if (mission.waypoints.length === 1) mission.depots = { start: id, end: id };
    edited();
  } else if (t === "wall" || t === "polygon") {
    draft.push([x, y]);
    await prepare([[x, y]]);
    L.circleMarker(ll(x, y), { radius: 3, color: "#444" }).addTo(layers.draft);
    if (t === "wall" && draft.length === 2) {
      for (const p of draft) grow(...p);
      missionToForm();
      mission.obstacles.push({ from: draft[0], to: draft[1] });
      draft = []; layers.draft.clearLayers(); edited();
    }
  }
}

$("close-polygon").onclick = () => {
  if (draft.length >= 3) { for (const p of draft) grow(...p); missionToForm(); mission.obstacles.push({ points: draft }); }
  draft = []; layers.draft.clearLayers(); edited();
};

// ------------------------------------------------------------------ jobs: start, follow, reattach

function solveBody() {
  const body = { solver: $("solver").value, n_uavs: Number($("uavs").value), objective: $("objective").value };
  if ($("time-limit").value) body.time_limit = Number($("time-limit").value);
  if ($("iterations").value) body.iterations = Number($("iterations").value);
  return body;
}

async function startJob(path, body) {
  $("solve-error").textContent = "";
  await saving;  // the job solves the mission as last written
  try {
    const { job } = await api("POST", path, body);
    follow(job);
  } catch (err) { say("solve-error", err); }
}

async function follow(id) {
  // poll a job until it ends and show its result; another job (from this or another tab) takes over
  attached = followed = id;
  const t0 = performance.now();
  try {
    for (;;) {
      const j = await api("GET", `/api/jobs/${id}`);
      if (attached !== id) return;
      const g = j.progress || {}, u = missionUnit();
      let p = g.steps > 1 ? ` (N_v ${g.n_uavs}, ${g.step}/${g.steps})` : "";
      if (g.iterations) p += ` · iteration ${g.iterations}, best f1 ${fmt(g.f1)} ${u}, f2 ${fmt(g.f2)} ${u}`;
      $("job").textContent = `${j.kind}: ${j.state}${p}, ${j.elapsed.toFixed(1)} s` + (j.reason ? ` · ${j.reason}` : "");
      if (j.state === "running") { await sleep(40); continue; }
      if (j.state === "error") say("solve-error", j.error);
      if (j.state === "done") {
        await show(j);
        $("job").textContent += ` · shown after ${((performance.now() - t0) / 1000).toFixed(2)} s`;
      }
      break;
    }
  } catch (err) { say("solve-error", err); }
  if (attached === id) attached = null;
}

async function show(j) {
  const res = j.result, run = res.runs[0];
  if (j.kind === "solve") return drawRun(run, res.version);
  if (j.kind === "front") {
    const pts = run.archive.length ? run.archive : run.routes.length ? [run] : [];
    charted = { version: res.version };
    const base = { status: run.status, message: run.message, unit: run.unit, n_uavs: run.n_uavs, wall_time: run.wall_time };
    scatter(pts, "f1", "f2", `f1 (${run.unit})`, `f2 (${run.unit})`, (p) => drawRun({ ...base, ...p }, res.version),
      `${pts.length} points: f1 (x) against f2 (y); click one for its routes`);
    if (!pts.length) drawRun(run, res.version);
    return;
  }
  const runs = res.runs.filter((r) => r.f2 !== null), u = run.unit;  // fleet advice
  let knee = null;  // the first fleet size after which one more UAV shortens the longest route by < 5 %
  for (let k = 0; k + 1 < runs.length && knee === null; k++) if (runs[k + 1].f2 > 0.95 * runs[k].f2) knee = k;
  charted = { version: res.version };
  scatter(runs.map((r, k) => ({ ...r, mark: k === knee })), "n_uavs", "f2", "N_v", `f2 (${u})`, (p) => drawRun(p, res.version),
    `f2 (longest ${u === "s" ? "flight" : "route"}) against N_v; f1: ` + runs.map((r) => `${r.n_uavs}: ${fmt(r.f1, 1)} ${u}`).join(", ") +
    (knee !== null ? ` · beyond N_v = ${runs[knee].n_uavs} another UAV gains < 5 % on f2 (red)` : ""));
}

async function poll() {
  // what other tabs did: a newer mission version is reloaded, a job started elsewhere is followed
  for (;;) {
    await sleep(700);
    if (pending) continue;
    const before = saves;
    try {
      const s = await api("GET", "/api/state");
      if (pending || saves !== before) continue;
      if (s.version !== version) await reload(`reloaded version ${s.version}: the mission was changed in another tab`);
      // the server's current job, once, even when it ended between two polls (its result is shown)
      if (s.job && s.job.job !== followed) follow(s.job.job);
    } catch (err) { $("sync").textContent = "server unreachable: " + (err.reason || err.message); }
  }
}

$("solve").onclick = () => startJob("/api/solve", solveBody());
$("cancel").onclick = () => { if (attached) api("POST", `/api/jobs/${attached}/cancel`, {}); };
$("front").onclick = () => startJob("/api/front", solveBody());
$("fleet").onclick = () => startJob("/api/fleet", { ...solveBody(), max_uavs: Math.max(2, Number($("uavs").value) + 2) });

// ------------------------------------------------------------------ results: routes, legend, time

async function drawRun(run, ver) {
  await prepare([...run.paths.flat(), ...run.uavs.flatMap((v) => v.holds.map((h) => [h[0], h[1]]))]);
  shown = { run, version: ver };
  layers.routes.clearLayers();
  const u = run.unit || "m";
  run.paths.forEach((path, k) => {
    if (path.length < 2) return;
    const stops = run.uavs[k].stops.map(([id, t]) => `${id} at ${fmt(t, 1)} s`).join(", ");
    L.polyline(path.map((p) => ll(p[0], p[1])), { color: color(k), weight: 3, className: "route" })
      .bindTooltip(text(`UAV ${k + 1}: ${stops}`), { sticky: true }).addTo(layers.routes);
    for (const [x, y, t, s] of run.uavs[k].holds) {
      L.circleMarker(ll(x, y), { radius: 4, color: color(k), fillColor: "#fff", fillOpacity: 1, className: "hold" })
        .bindTooltip(text(`UAV ${k + 1} holds ${fmt(s, 1)} s from t = ${fmt(t, 1)} s`)).addTo(layers.routes);
    }
  });
  const out = $("result");
  out.replaceChildren();
  const pre = document.createElement("pre");
  if (!run.routes.length) {
    pre.className = run.status === "timeout" ? "timed-out" : "";
    pre.textContent = run.status === "timeout"
      ? `timed out: ${run.message || "the solver stopped at its limit"} · no routes found`
      : `status ${run.status}: ${run.message || "no routes"}`;
  } else {
    const routes = run.routes.map((r, k) => `UAV ${k + 1}: ${r.join(" ")}`).join("\n");
    pre.textContent = `status ${run.status}${run.status === "timeout" ? " (stopped at its time limit: the best found so far)" : ""}` +
      ` · ${run.valid ? "valid" : "INVALID"}\nf1 = ${fmt(run.f1, 4)} ${u}  f2 = ${fmt(run.f2, 4)} ${u}\n` +
      `T_max = ${fmt(run.t_max)} s · ${fmt(1000 * run.wall_time, 1)} ms\n${routes}` +
      (run.violations && run.violations.length ? "\n" + run.violations.join("\n") : "");
  }
  out.appendChild(pre);
  legend(run);
  const horizon = Math.max(1e-9, ...run.uavs.map((v) => v.time), ...mission.obstacles.flatMap((o) =>
    [...(o.active || []).flat(), ...(o.track || []).map((p) => p[0])]));
  $("time").max = horizon; $("time").value = 0;
  await drawTime();
  markStale();
}

function legend(run) {
  const body = $("legend").tBodies[0];
  body.replaceChildren();
  run.uavs.forEach((v, k) => {
    const tr = body.insertRow();
    tr.className = "legend-row";
    const sw = document.createElement("span");
    sw.className = "swatch"; sw.style.background = color(k);
    tr.insertCell().append(sw, ` UAV ${k + 1}`);
    for (const value of [fmt(v.length, 1), fmt(v.time, 1), fmt(v.hover, 1), fmt(v.energy, 2)]) tr.insertCell().textContent = value;
    tr.title = "arrivals: " + v.stops.map(([id, t]) => `${id} ${fmt(t, 1)} s`).join(", ");
  });
  $("legend").hidden = !run.uavs.length;
}

function positionAt(rows, t) {
  // the (x, y) of a timed path at t: before the start at its first point, after the end at its last
  if (!rows.length) return null;
  if (t <= rows[0][2]) return rows[0];
  let lo = 0, hi = rows.length - 1;
  if (t >= rows[hi][2]) return rows[hi];
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (rows[mid][2] <= t) lo = mid; else hi = mid; }
  const [x0, y0, t0] = rows[lo], [x1, y1, t1] = rows[hi], s = t1 > t0 ? (t - t0) / (t1 - t0) : 1;
  return [x0 + s * (x1 - x0), y0 + s * (y1 - y0)];
}

async function drawTime() {
  // the dynamic obstacles and every UAV at the slider's time
  const t = Number($("time").value) || 0;
  $("time-label").textContent = `t = ${t.toFixed(1)} s`;
  const dyn = mission.obstacles.filter(isDynamic).map((o) => [o, obstacleAt(o, t)]);
  const uavs = shown ? shown.run.uavs.map((v) => positionAt(v.timed, t)) : [];
  await prepare([...dyn.flatMap(([, d]) => d.points), ...uavs.filter(Boolean).map((p) => [p[0], p[1]])]);
  layers.dynamic.clearLayers();
  for (const [o, d] of dyn) {
    const shape = shapeOf(o, d.points, { color: "#d62728", dashArray: "6 4", opacity: d.on ? 1 : 0.25, fillOpacity: d.on ? 0.35 : 0.03,
                                         className: "obstacle dynamic" + (d.on ? "" : " inactive") });
    shape.bindTooltip(text(`dynamic: ${d.on ? "present" : "absent"} at t = ${t.toFixed(1)} s; active ${JSON.stringify(o.active || "always")}` +
      (o.track ? `, track ${JSON.stringify(o.track)}` : "")));
    shape.addTo(layers.dynamic);
  }
  layers.uavs.clearLayers();
  uavs.forEach((p, k) => {
    if (p) L.circleMarker(ll(p[0], p[1]), { radius: 6, color: "#000", weight: 1, fillColor: color(k), fillOpacity: 1, className: "uav" })
      .bindTooltip(text(`UAV ${k + 1} at t = ${t.toFixed(1)} s`)).addTo(layers.uavs);
  });
}
$("time").oninput = () => drawTime();
$("play").onclick = () => {
  if (playing) { cancelAnimationFrame(playing); playing = null; $("play").textContent = "Play"; return; }
  const slider = $("time"), horizon = Number(slider.max), t0 = performance.now(), from = Number(slider.value) >= horizon ? 0 : Number(slider.value);
  $("play").textContent = "Pause";
  const step = async (now) => {
    slider.value = Math.min(horizon, from + ((now - t0) / 10000) * horizon);  // the whole mission in 10 s
    await drawTime();
    if (Number(slider.value) < horizon && playing) playing = requestAnimationFrame(step);
    else { playing = null; $("play").textContent = "Play"; }
  };
  playing = requestAnimationFrame(step);
};

function markStale() {
  // results solved for an older version of the mission are greyed and say so; they cannot be exported
  const old = shown && shown.version !== version, chartOld = charted && charted.version !== version;
  layers.routes.eachLayer((l) => l.getElement() && l.getElement().classList.toggle("stale", !!old));
  $("result").classList.toggle("stale", !!old);
  $("legend").classList.toggle("stale", !!old);
  $("stale-note").textContent = old ? `stale: the mission was edited after this solve (version ${shown.version}, now ${version}); solve again` : "";
  $("chart").classList.toggle("stale", !!chartOld);
  $("chart-stale").textContent = chartOld ? "stale: solved for an earlier version of the mission" : "";
  $("export").disabled = !!old;
}

function scatter(points, xKey, yKey, xLabel, yLabel, onClick, caption) {
  const svg = $("chart"), W = 300, H = 210, L0 = 52, B = 36, T = 8, R = 12;
  svg.replaceChildren();
  const xs = points.map((p) => p[xKey]), ys = points.map((p) => p[yKey]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const sx = (v) => L0 + (x1 > x0 ? (v - x0) / (x1 - x0) : 0.5) * (W - L0 - R);
  const sy = (v) => H - B - (y1 > y0 ? (v - y0) / (y1 - y0) : 0.5) * (H - B - T);
  const ns = "http://www.w3.org/2000/svg";
  const add = (tag, attrs, text) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    svg.appendChild(e); return e;
  };
  add("path", { d: `M${L0},${T} V${H - B} H${W - R}`, stroke: "#888", fill: "none", class: "axis" });
  if (points.length) {
    const ticks = (lo, hi) => (hi > lo ? [lo, (lo + hi) / 2, hi] : [lo]);
    const label = (v) => (Math.abs(v) >= 1000 ? v.toFixed(0) : +v.toPrecision(5));
    for (const v of ticks(x0, x1)) add("text", { x: sx(v), y: H - B + 13, "text-anchor": "middle", class: "tick x-tick" }, label(v));
    for (const v of ticks(y0, y1)) add("text", { x: L0 - 4, y: sy(v) + 4, "text-anchor": "end", class: "tick y-tick" }, label(v));
  }
  add("text", { x: (L0 + W - R) / 2, y: H - 4, "text-anchor": "middle", class: "axis-title" }, xLabel);
  add("text", { x: 12, y: (T + H - B) / 2, "text-anchor": "middle", transform: `rotate(-90 12 ${(T + H - B) / 2})`, class: "axis-title" }, yLabel);
  points.forEach((p, k) => {
    const c = add("circle", { cx: sx(p[xKey]), cy: sy(p[yKey]), r: 5, fill: p.mark ? "#d62728" : "#1f77b4", class: "front-point" });
    c.addEventListener("click", () => { svg.querySelectorAll(".chosen").forEach((e) => e.classList.remove("chosen")); c.classList.add("chosen"); onClick(p, k); });
    const title = document.createElementNS(ns, "title"); title.textContent = `${xLabel} ${p[xKey]}, ${yLabel} ${Number(p[yKey]).toFixed(3)}`;
    c.appendChild(title);
  });
  $("chart-caption").textContent = caption;
  markStale();
}

// ------------------------------------------------------------------ keep: save, export, experiment

async function keep(path, body) {
  $("keep").textContent = ""; $("keep-error").textContent = "";
  try {
    const r = await api("POST", path, body);
    $("keep").textContent = r.path ? `saved ${r.path}` : r.files ? `exported ${r.files.length} files` : `wrote ${r.instance}; run: ${r.run}`;
  } catch (err) {
    // the server replaces nothing unless asked: ask the user, then send the same request with overwrite
    if (err.field === "overwrite" && !body.overwrite && window.confirm(err.reason)) return keep(path, { ...body, overwrite: true });
    say("keep-error", err);
  }
}
$("save").onclick = async () => { await saving; keep("/api/save", { path: $("save-path").value || undefined }); };
$("export").onclick = async () => {
  await saving;
  const o = $("origin").value ? $("origin").value.split(",").map(Number) : null;
  keep("/api/export", { routes: shown ? shown.run.routes : [], origin: o, version: shown ? shown.version : version });
};
$("experiment").onclick = async () => { await saving; keep("/api/experiment", { name: mission.name }); };
for (const id of FIELDS) $(id).onchange = () => { edited(); fit(); };
$("bounds").onchange = () => {
  const b = $("bounds").value.split(",").map(Number);
  if (b.length === 4 && b.every(Number.isFinite)) mission.map.bounds = b;
  else mission.map.bounds = $("bounds").value;  // sent as typed: the server names what is wrong
  edited(); fit();
};

// ------------------------------------------------------------------ the map

const BlankGrid = L.GridLayer.extend({
  // the offline base: a light grid, one line per tile edge
  createTile() {
    const c = document.createElement("canvas"), s = this.getTileSize();
    c.width = s.x; c.height = s.y;
    const g = c.getContext("2d");
    g.strokeStyle = "#dcdcd4"; g.strokeRect(0, 0, s.x, s.y);
    return c;
  },
});

function baseMap(tiles, attribution) {
  const grid = () => new BlankGrid({ className: "blank-grid" }).addTo(map);
  if (!origin || !tiles) { grid(); $("tiles-note").textContent = origin ? "base map: none (--tiles none)" : ""; return; }
  const layer = L.tileLayer(tiles, { attribution, maxZoom: 19, className: "base-tiles" }).addTo(map);
  let failed = false;
  layer.on("tileerror", () => {
    if (failed) return;
    failed = true; map.removeLayer(layer); grid();
    $("tiles-note").textContent = "base map unreachable (offline?): a blank grid instead";
  });
}

(async () => {
  const r = await api("GET", "/api/mission");
  mission = r.mission; version = r.version; origin = r.origin; lastJSON = JSON.stringify(mission);
  map = L.map("map", origin ? { minZoom: 1, maxZoom: 22 } : { crs: L.CRS.Simple, minZoom: -6, maxZoom: 6, zoomSnap: 0.25 });
  layers = { obstacles: L.layerGroup().addTo(map), dynamic: L.layerGroup().addTo(map), routes: L.layerGroup().addTo(map),
             waypoints: L.layerGroup().addTo(map), uavs: L.layerGroup().addTo(map), draft: L.layerGroup().addTo(map) };
  baseMap(r.tiles, r.attribution);
  L.control.scale({ imperial: false }).addTo(map);
  map.on("click", mapClick);
  map.on("mousemove", (e) => {
    $("cursor").textContent = origin ? `lon ${e.latlng.lng.toFixed(6)}, lat ${e.latlng.lat.toFixed(6)}`
                                     : `x ${e.latlng.lng.toFixed(2)} m, y ${e.latlng.lat.toFixed(2)} m`;
  });
  for (const s of r.solvers) { const o = document.createElement("option"); o.textContent = s; $("solver").appendChild(o); }
  $("solver").value = "aco";
  if (origin) $("origin").value = origin.join(",");
  missionToForm(); showCheck(r.check); await fit(); await drawMission(null);
  const s = await api("GET", "/api/state");
  if (s.job) follow(s.job.job);  // a reload mid-solve reattaches (and a finished job's result is shown)
  poll();
})();
