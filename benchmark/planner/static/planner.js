// uavbench planner: edit the mission on a plain metric plane (Leaflet CRS.Simple: [y, x]), solve through
// the server's worker, draw the real paths. Every edit is sent to the server, which checks it with the
// same schema as the files and keeps it.
"use strict";

const $ = (id) => document.getElementById(id);
// A geographic mission (one with an origin) is shown in longitude/latitude on Leaflet's usual CRS, without
// tiles; the server projects between lon/lat and the mission's metres (pyproj), cached here per point.
let map = null, layers = null;
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
let mission = null, draft = [], currentJob = null, shown = null, origin = null;
const geoOf = new Map();  // "x,y" -> L.latLng, for a geographic mission

const ll = (x, y) => (origin ? geoOf.get(`${x},${y}`) : L.latLng(y, x));

async function prepare(points) {
  // fetch the lon/lat of every local point not seen yet (one request), so that ll() can stay synchronous
  if (!origin) return;
  const missing = points.filter(([x, y]) => !geoOf.has(`${x},${y}`));
  if (!missing.length) return;
  const r = await api("POST", "/api/project", { to: "geo", points: missing });
  missing.forEach(([x, y], k) => geoOf.set(`${x},${y}`, L.latLng(r.points[k][1], r.points[k][0])));
}

async function fromView(latlng) {
  // a clicked position in the mission's metres
  if (!origin) return [latlng.lng, latlng.lat];
  const r = await api("POST", "/api/project", { to: "local", points: [[latlng.lng, latlng.lat]] });
  return r.points[0];
}

function missionPoints() {
  const b = mission.map.bounds || [0, 0, 100, 100];
  const pts = [[b[0], b[1]], [b[2], b[3]]];
  for (const w of mission.waypoints) pts.push([w.x, w.y]);
  for (const o of mission.obstacles) {
    if (o.points) pts.push(...o.points);
    else if (o.x_from !== undefined) pts.push([o.x_from, o.y], [o.x_to, o.y]);
    else pts.push(o.from, o.to);
  }
  return pts;
}
const tool = () => document.querySelector("input[name=tool]:checked").value;

// the per-run token the server put in this page: every API request carries it (README, "The planner")
const HEADERS = { "Content-Type": "application/json",
                  "X-Uavbench-Token": document.querySelector("meta[name=uavbench-token]").content };

async function api(method, path, body) {
  const res = await fetch(path, { method, headers: HEADERS,
                                  body: body === undefined ? undefined : JSON.stringify(body) });
  const data = await res.json();
  if (!res.ok) throw data.error || { message: res.statusText };
  return data;
}

function formToMission() {
  mission.name = $("name").value;
  const sizes = $("sizes").value.split(",").map((s) => Number(s.trim()));
  mission.fleet.sizes = sizes;
  mission.fleet.speed = Number($("speed").value);
  mission.map.model = $("model").value;
  mission.map.resolution = Number($("resolution").value);
  mission.map.clearance = Number($("clearance").value);
  mission.map.bounds = $("bounds").value.split(",").map(Number);
}

function missionToForm() {
  $("name").value = mission.name;
  $("sizes").value = mission.fleet.sizes.join(",");
  $("speed").value = mission.fleet.speed ?? 20;
  $("model").value = mission.map.model;
  $("resolution").value = mission.map.resolution ?? 1;
  $("clearance").value = mission.map.clearance ?? 0;
  $("bounds").value = (mission.map.bounds || [0, 0, 100, 100]).join(",");
  $("uavs").value = mission.fleet.sizes[0] || 2;
}

async function fit() {
  await prepare(missionPoints());
  const b = mission.map.bounds || [0, 0, 100, 100];
  map.fitBounds([ll(b[0], b[1]), ll(b[2], b[3])]);
}

async function drawMission(badId) {
  await prepare(missionPoints());
  layers.waypoints.clearLayers();
  layers.obstacles.clearLayers();
  const b = mission.map.bounds;
  if (b) L.rectangle([ll(b[0], b[1]), ll(b[2], b[3])], { color: "#999", weight: 1, fill: false, interactive: false }).addTo(layers.obstacles);
  mission.obstacles.forEach((o, k) => {
    let shape;
    const dynamic = o.active !== undefined || o.track !== undefined; // drawn where the file puts it, dashed red
    const color = dynamic ? "#d62728" : "#444", dashArray = dynamic ? "6 4" : null;
    if (o.points) shape = L.polygon(o.points.map((p) => ll(p[0], p[1])), { color, dashArray, className: "obstacle" });
    else if (o.x_from !== undefined) shape = L.polyline([ll(o.x_from, o.y), ll(o.x_to, o.y)], { color, dashArray, weight: 4, className: "obstacle" });
    else shape = L.polyline([ll(o.from[0], o.from[1]), ll(o.to[0], o.to[1])], { color, dashArray, weight: 4, className: "obstacle" });
    if (dynamic) shape.bindTooltip(`dynamic: active ${JSON.stringify(o.active || "always")}` + (o.track ? `, track ${JSON.stringify(o.track)}` : ""));
    shape.on("click", (e) => { if (tool() === "delete") { L.DomEvent.stop(e); mission.obstacles.splice(k, 1); edited(); } });
    shape.addTo(layers.obstacles);
  });
  for (const w of mission.waypoints) {
    const depot = w.id === mission.depots.start ? (w.id === mission.depots.end ? "S/E" : "S") : w.id === mission.depots.end ? "E" : "";
    const m = L.circleMarker(ll(w.x, w.y), { radius: depot ? 8 : 6, color: depot ? "#000" : "#555",
      fillColor: depot ? "#ffd700" : "#fff", fillOpacity: 1, className: "waypoint" + (w.id === badId ? " bad-marker" : "") });
    m.bindTooltip(`${w.id}${depot ? " " + depot : ""}`, { permanent: true, direction: "right", className: "wp-label" });
    m.on("click", (e) => { L.DomEvent.stop(e); clickWaypoint(w); });
    m.on("mousedown", (e) => { if (tool() === "waypoint") startDrag(w, m, e); });
    m.addTo(layers.waypoints);
  }
}

function startDrag(w, marker, e) {
  map.dragging.disable();
  const move = (ev) => marker.setLatLng(ev.latlng);
  const up = async (ev) => {
    map.off("mousemove", move); map.off("mouseup", up); map.dragging.enable();
    const [px, py] = await fromView(ev.latlng);
    const [x, y] = snap(px, py);
    if (x !== w.x || y !== w.y) { w.x = x; w.y = y; edited(); }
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
    mission.waypoints.push({ id, x, y });
    if (mission.waypoints.length === 1) mission.depots = { start: id, end: id };
    edited();
  } else if (t === "wall" || t === "polygon") {
    draft.push([x, y]);
    await prepare([[x, y]]);
    L.circleMarker(ll(x, y), { radius: 3, color: "#444" }).addTo(layers.draft);
    if (t === "wall" && draft.length === 2) {
      mission.obstacles.push({ from: draft[0], to: draft[1] });
      draft = []; layers.draft.clearLayers(); edited();
    }
  }
}

$("close-polygon").onclick = () => {
  if (draft.length >= 3) mission.obstacles.push({ points: draft });
  draft = []; layers.draft.clearLayers(); edited();
};

async function edited() {
  formToMission();
  $("mission-error").textContent = ""; $("mission-ok").textContent = "";
  let bad = null;
  try {
    const r = await api("PUT", "/api/mission", mission);
    $("mission-ok").textContent = "valid: " + r.summary;
  } catch (err) {
    $("mission-error").textContent = (err.field ? err.field + ": " : "") + (err.reason || err.message);
    const byId = /waypoints\[id=(\d+)\]/.exec(err.field || ""), byIndex = /waypoints\[(\d+)\]/.exec(err.field || "");
    if (byId) bad = Number(byId[1]);
    else if (byIndex && mission.waypoints[Number(byIndex[1])]) bad = mission.waypoints[Number(byIndex[1])].id;
  }
  await drawMission(bad);
}

function solveBody() {
  const body = { solver: $("solver").value, n_uavs: Number($("uavs").value), objective: $("objective").value };
  if ($("time-limit").value) body.time_limit = Number($("time-limit").value);
  if ($("iterations").value) body.iterations = Number($("iterations").value);
  return body;
}

async function runJob(path, body, done) {
  $("solve-error").textContent = "";
  try {
    const { job } = await api("POST", path, body);
    currentJob = job;
    const t0 = performance.now();
    for (;;) {
      const j = await api("GET", `/api/jobs/${job}`);
      const g = j.progress || {};
      let p = g.steps > 1 ? ` (N_v ${g.n_uavs}, ${g.step}/${g.steps})` : "";
      if (g.iterations) p += ` · iteration ${g.iterations}, best f1 ${g.f1 === null ? "–" : g.f1.toFixed(2)}, f2 ${g.f2 === null ? "–" : g.f2.toFixed(2)}`;
      $("job").textContent = `${j.kind}: ${j.state}${p}, ${j.elapsed.toFixed(1)} s`;
      if (j.state === "error") { $("solve-error").textContent = j.error.reason; break; }
      if (j.state !== "running") {
        if (j.state === "done") { await done(j.result); $("job").textContent += ` · shown after ${((performance.now() - t0) / 1000).toFixed(2)} s`; }
        break;
      }
      await new Promise((r) => setTimeout(r, 25));
    }
  } catch (err) {
    $("solve-error").textContent = (err.field ? err.field + ": " : "") + (err.reason || err.message);
  }
  currentJob = null;
}

async function drawRoutes(run) {
  await prepare(run.paths.flat());
  layers.routes.clearLayers();
  shown = run;
  run.paths.forEach((path, k) => {
    if (path.length < 2) return;
    L.polyline(path.map((p) => ll(p[0], p[1])), { color: COLORS[k % COLORS.length], weight: 3, className: "route" }).addTo(layers.routes);
  });
  const fmt = (v) => (v === null || v === undefined ? "–" : v.toFixed(4));
  const routes = run.routes.map((r, k) => `UAV ${k + 1}: ${r.join(" ")}`).join("\n");
  $("result").innerHTML = "";
  const pre = document.createElement("pre");
  pre.textContent = `status ${run.status} · ${run.valid ? "valid" : "INVALID"}\nf1 = ${fmt(run.f1)} m  f2 = ${fmt(run.f2)} m\n` +
    `T_max = ${run.t_max === null ? "–" : run.t_max.toFixed(2)} s · ${(1000 * run.wall_time).toFixed(1)} ms\n${routes}` +
    (run.violations && run.violations.length ? "\n" + run.violations.join("\n") : "");
  $("result").appendChild(pre);
}

function scatter(points, xKey, yKey, onClick, caption) {
  const svg = $("chart"), W = 300, H = 200, P = 30;
  svg.innerHTML = "";
  const xs = points.map((p) => p[xKey]), ys = points.map((p) => p[yKey]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const sx = (v) => P + (x1 > x0 ? (v - x0) / (x1 - x0) : 0.5) * (W - 2 * P);
  const sy = (v) => H - P - (y1 > y0 ? (v - y0) / (y1 - y0) : 0.5) * (H - 2 * P);
  const ns = "http://www.w3.org/2000/svg";
  const axis = document.createElementNS(ns, "path");
  axis.setAttribute("d", `M${P},${P / 2} V${H - P} H${W - P / 2}`); axis.setAttribute("stroke", "#888"); axis.setAttribute("fill", "none");
  svg.appendChild(axis);
  points.forEach((p, k) => {
    const c = document.createElementNS(ns, "circle");
    c.setAttribute("cx", sx(p[xKey])); c.setAttribute("cy", sy(p[yKey])); c.setAttribute("r", 5);
    c.setAttribute("fill", p.mark ? "#d62728" : "#1f77b4"); c.setAttribute("class", "front-point");
    c.addEventListener("click", () => { svg.querySelectorAll(".chosen").forEach((e) => e.classList.remove("chosen")); c.classList.add("chosen"); onClick(p, k); });
    const title = document.createElementNS(ns, "title"); title.textContent = `${xKey} ${p[xKey]}, ${yKey} ${p[yKey].toFixed(3)}`;
    c.appendChild(title); svg.appendChild(c);
  });
  $("chart-caption").textContent = caption;
}

$("solve").onclick = () => runJob("/api/solve", solveBody(), (res) => drawRoutes(res.runs[0]));
$("cancel").onclick = () => { if (currentJob) api("POST", `/api/jobs/${currentJob}/cancel`); };
$("front").onclick = () => runJob("/api/front", solveBody(), async (res) => {
  const run = res.runs[0];
  const pts = run.archive.length ? run.archive : [run];
  scatter(pts, "f1", "f2", (p) => drawRoutes({ ...run, ...p, status: run.status, valid: run.valid }),
    `${pts.length} points: f1 (x) against f2 (y); click one for its routes`);
});
$("fleet").onclick = () => runJob("/api/fleet", { ...solveBody(), max_uavs: Math.max(2, Number($("uavs").value) + 2) }, (res) => {
  const runs = res.runs.filter((r) => r.f2 !== null);
  let knee = null;  // the first fleet size after which one more UAV shortens the longest route by < 5 %
  for (let k = 0; k + 1 < runs.length && knee === null; k++) if (runs[k + 1].f2 > 0.95 * runs[k].f2) knee = k;
  const pts = runs.map((r, k) => ({ ...r, mark: k === knee }));
  scatter(pts, "n_uavs", "f2", (p) => drawRoutes(p),
    "f2 (longest route) against N_v; f1: " + runs.map((r) => `${r.n_uavs}: ${r.f1.toFixed(1)}`).join(", ") +
    (knee !== null ? ` · beyond N_v = ${runs[knee].n_uavs} another UAV gains < 5 % on f2 (red)` : ""));
});

async function keep(path, body) {
  $("keep").textContent = ""; $("keep-error").textContent = "";
  try {
    const r = await api("POST", path, body);
    $("keep").textContent = r.path ? `saved ${r.path}` : r.files ? `exported ${r.files.length} files` : `wrote ${r.instance}; run: ${r.run}`;
  } catch (err) {
    // the server replaces nothing unless asked: ask the user, then send the same request with overwrite
    if (err.field === "overwrite" && !body.overwrite && window.confirm(err.reason)) return keep(path, { ...body, overwrite: true });
    $("keep-error").textContent = (err.field ? err.field + ": " : "") + (err.reason || err.message);
  }
}
$("save").onclick = () => keep("/api/save", { path: $("save-path").value || undefined });
$("export").onclick = () => {
  const o = $("origin").value ? $("origin").value.split(",").map(Number) : null;
  keep("/api/export", { routes: shown ? shown.routes : [], origin: o });
};
$("experiment").onclick = () => keep("/api/experiment", { name: mission.name });
for (const id of ["name", "sizes", "speed", "model", "resolution", "clearance", "bounds"]) $(id).onchange = () => { edited(); fit(); };
window.addEventListener("beforeunload", () => {
  if (currentJob) fetch(`/api/jobs/${currentJob}/cancel`, { method: "POST", headers: HEADERS, body: "{}", keepalive: true });
});

(async () => {
  const r = await api("GET", "/api/mission");
  mission = r.mission; origin = r.origin;
  map = L.map("map", origin ? { minZoom: 1, maxZoom: 22 } : { crs: L.CRS.Simple, minZoom: -6, maxZoom: 6, zoomSnap: 0.25 });
  layers = { waypoints: L.layerGroup().addTo(map), obstacles: L.layerGroup().addTo(map),
             routes: L.layerGroup().addTo(map), draft: L.layerGroup().addTo(map) };
  map.on("click", mapClick);
  for (const s of r.solvers) { const o = document.createElement("option"); o.textContent = s; $("solver").appendChild(o); }
  $("solver").value = "aco";
  if (origin) $("origin").value = origin.join(",");
  missionToForm(); await fit(); await drawMission(null);
  if (mission.waypoints.length) edited();
})();
