// uavbench planner: edit the mission on a map (metric missions on Leaflet's CRS.Simple: [y, x]; geographic
// ones in lon/lat over a base map), solve through the server's worker, draw what was solved. The mission
// is versioned on the server: every edit is sent with the version it was made from, a page polls the
// version and the current job, reloads what another tab changed and reattaches to a job after a reload.
// Every number shown is the server's validator's for the routes drawn; what an edit invalidates is greyed
// and labelled stale: a result belongs to the mission's content (its key), so an undo back to the solved
// mission makes it current again. Refused input is never kept: a field the page cannot read is refused
// here, an edit the server refuses is taken back, each with a message.
"use strict";

const $ = (id) => document.getElementById(id);
const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const color = (k) => COLORS[k % COLORS.length];
let map = null, layers = null, origin = null;
let mission = null, version = 0, key = null, lastJSON = null, accepted = null, draft = [];
const undo = [];  // missions before each edit, newest last
let shown = null;  // the solution drawn: {run, version, key}
let charted = null;  // the front or fleet chart: {version, key}
let attached = null, followed = null;  // the job this page follows now, and the last one it took up
let saving = Promise.resolve(), pending = 0, saves = 0;  // mission writes, one at a time
let playing = null, playSeconds = 10;  // Play runs the whole mission in playSeconds
const geoOf = new Map();  // "x,y" -> L.latLng, for a geographic mission
const renderers = {};  // the SVG renderers of the panes above the routes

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
// the server's errors in the page's words: a field named as the page names it
const WORDS = { "map.bounds": "bounds", "fleet.sizes": "fleet sizes", "fleet.speed": "speed", "fleet.altitude": "altitude",
                "map.resolution": "resolution", "map.clearance": "clearance", "depots.start": "start depot", "depots.end": "end depot" };
const words = (err) => {
  const f = err.field || "", w = /^waypoints\[id=(-?\d+)\](\.alt)?$/.exec(f);
  const where = w ? `waypoint ${w[1]}${w[2] ? " altitude" : ""}` : WORDS[f] || f;
  return (where ? where + ": " : "") + (err.reason || err.message);
};
const say = (id, err) => { $(id).textContent = words(err); };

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

// what each field must hold before anything is sent: a typo is refused here, with a message
const NUMBER = (v) => v.trim() !== "" && Number.isFinite(Number(v));
const CHECKS = {
  name: [(v) => v.trim() !== "", "a name is needed"],
  sizes: [(v) => /^\s*\d+(\s*,\s*\d+)*\s*$/.test(v) && v.split(",").every((s) => Number(s) >= 1),
          "fleet sizes are whole numbers of UAVs, at least 1, separated by commas (2 or 2,4,6)"],
  speed: [(v) => NUMBER(v) && Number(v) > 0, "speed is a number of m/s above 0"],
  altitude: [NUMBER, "altitude is a number of metres above home"],
  resolution: [(v) => NUMBER(v) && Number(v) > 0, "resolution is a number of metres above 0"],
  clearance: [(v) => NUMBER(v) && Number(v) >= 0, "clearance is a number of metres, 0 or more"],
};

function refuse(field, why) {
  // a field the page cannot take: the message says what it needs, the field shows the mission again
  const typed = $(field).value;
  missionToForm();
  $("mission-ok").textContent = "";
  $("mission-error").textContent = `${why}; "${typed}" was not kept`;
  return false;
}

function readable(field) {
  const [ok, why] = CHECKS[field] || [() => true, ""];
  return ok($(field).value) || refuse(field, why);
}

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
  showBounds();
  $("uavs").value = $("uavs").value || mission.fleet.sizes[0] || 2;
}

async function showBounds() {
  // to the centimetre: x, y in metres, or on a geographic mission the lon, lat of the south-west and
  // north-east corners (7 decimals); the mission keeps its exact bounds until this field is edited
  const b = mission.map.bounds || [0, 0, 100, 100];
  $("bounds-label").textContent = origin ? "bounds lon, lat" : "bounds m";
  $("bounds").title = origin ? "west longitude, south latitude, east longitude, north latitude"
                             : "xmin, ymin, xmax, ymax in metres";
  if (!origin) { $("bounds").value = b.map((v) => +v.toFixed(2)).join(", "); return; }
  await prepare([[b[0], b[1]], [b[2], b[3]]]);
  const sw = ll(b[0], b[1]), ne = ll(b[2], b[3]);
  $("bounds").value = [sw.lng, sw.lat, ne.lng, ne.lat].map((v) => +v.toFixed(7)).join(", ");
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
  // with the version the previous one returned); resolves to whether the server kept it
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
  const sent = lastJSON, body = { mission: JSON.parse(sent) };
  pending++;
  saving = saving.then(async () => {
    let bad = null, kept = true;
    try {
      const r = await api("PUT", "/api/mission", { ...body, version });
      version = r.version; key = r.key; accepted = sent;
      $("mission-ok").textContent = "valid: " + r.summary;
    } catch (err) {
      if (err.status === 409) { pending--; saves++; await reload("this mission was changed in another tab: reloaded it; the edit made here was not kept"); return false; }
      if (err.version !== undefined) version = err.version;
      kept = false;
      const byId = /waypoints\[id=(-?\d+)\]/.exec(err.field || ""), byIndex = /waypoints\[(\d+)\]/.exec(err.field || "");
      if (byId) bad = Number(byId[1]);
      else if (byIndex && mission.waypoints[Number(byIndex[1])]) bad = mission.waypoints[Number(byIndex[1])].id;
      // refused, so not kept: the page goes back to the mission the server holds; but a mission without
      // waypoints yet has nothing to check: its fields are kept here until the first waypoint goes with them
      const empty = err.field === "waypoints" && !body.mission.waypoints.length;
      if (empty) { pending--; saves++; $("mission-error").textContent = ""; $("mission-ok").textContent = "add waypoints on the map: the mission is checked with the first one"; return true; }
      if (accepted !== null && lastJSON === sent) {
        if (undo.length && undo[undo.length - 1] === accepted) undo.pop();
        mission = JSON.parse(accepted); lastJSON = accepted; missionToForm();
      }
      $("mission-ok").textContent = "";
      $("mission-error").textContent = words(err) + " (not kept: the mission is as it was)";
    }
    pending--; saves++;
    $("undo").disabled = !undo.length;
    markStale();
    await drawMission(bad);
    return kept;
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
  if (JSON.stringify(r.origin) !== JSON.stringify(origin)) { location.reload(); return; }  // another map
  mission = r.mission; version = r.version; key = r.key; lastJSON = accepted = JSON.stringify(mission);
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
    // in their own pane, above the routes: a waypoint stays clickable and draggable after a solve
    const m = L.circleMarker(ll(w.x, w.y), { radius: depot ? 8 : 6, color: depot ? "#000" : "#555", pane: "waypoints",
      renderer: renderers.waypoints, fillColor: depot ? "#ffd700" : "#fff", fillOpacity: 1,
      className: "waypoint" + (w.id === badId ? " bad-marker" : "") });
    m.bindTooltip(text(`${w.id}${depot ? " " + depot : ""}${w.name ? " " + w.name : ""}`),
                  { permanent: true, direction: "right", className: "wp-label" });
    m.on("click", (e) => { L.DomEvent.stop(e); clickWaypoint(w); });
    m.on("mousedown", (e) => { if (tool() === "waypoint") startDrag(w, m, e); });
    m.addTo(layers.waypoints);
  }
  await drawTime();
  items();
  stats();
}

async function items() {
  // the mission items: every waypoint with its coordinates (lon/lat on a geographic mission) and altitude
  const rows = mission.waypoints;
  await prepare(rows.map((w) => [w.x, w.y]));
  const alt = mission.fleet.altitude ?? 0, body = $("items").tBodies[0];
  body.replaceChildren();
  $("items-head").replaceChildren(...(origin ? ["id", "name", "lon", "lat", "alt m", ""] : ["id", "name", "x m", "y m", "alt m", ""])
    .map((h) => { const th = document.createElement("th"); th.textContent = h; return th; }));
  for (const w of rows) {
    const tr = body.insertRow();
    tr.className = "item";
    const role = w.id === mission.depots.start ? "S" : "", end = w.id === mission.depots.end ? "E" : "";
    tr.insertCell().textContent = w.id;
    const name = document.createElement("input");
    name.value = w.name || ""; name.className = "item-name"; name.placeholder = "name"; name.maxLength = 200;
    name.onchange = () => {
      if (name.value.trim()) w.name = name.value.trim(); else delete w.name;
      edited();
    };
    tr.insertCell().appendChild(name);
    const [a, b] = origin ? [ll(w.x, w.y).lng, ll(w.x, w.y).lat] : [w.x, w.y];
    for (const [k, v] of [[0, a], [1, b]]) {
      const input = document.createElement("input");
      input.type = "number"; input.step = "any"; input.value = origin ? v.toFixed(7) : +v.toFixed(3);
      input.className = k ? "item-b" : "item-a";
      input.onchange = async () => {
        const [p, q] = [...tr.querySelectorAll("input.item-a, input.item-b")].map((i) => Number(i.value));
        if (![p, q].every(Number.isFinite) || tr.querySelector("input.item-a").value.trim() === "" || tr.querySelector("input.item-b").value.trim() === "") {
          items(); $("mission-error").textContent = `waypoint ${w.id}: ${origin ? "longitude and latitude are numbers of degrees" : "x and y are numbers of metres"}; not kept`;
          return;
        }
        const [x, y] = (await toLocal([[p, q]]))[0];
        [w.x, w.y] = snap(x, y); grow(w.x, w.y); missionToForm(); edited();
      };
      tr.insertCell().appendChild(input);
    }
    // its own altitude above home, or empty: the fleet's (shown as the placeholder)
    const z = document.createElement("input");
    z.type = "number"; z.step = "any"; z.value = w.alt ?? ""; z.placeholder = alt; z.className = "item-alt";
    z.title = "metres above home; empty: the fleet's altitude";
    z.onchange = () => {
      if (z.value.trim() === "") delete w.alt;
      else if (Number.isFinite(Number(z.value))) w.alt = Number(z.value);
      else { items(); $("mission-error").textContent = `waypoint ${w.id}: an altitude is a number of metres above home; not kept`; return; }
      edited();
    };
    tr.insertCell().appendChild(z);
    tr.insertCell().textContent = role + (role && end ? "/" : "") + end;
  }
}

function startDrag(w, marker, e) {
  // a press that moves the mouse by 3 px or more is a drag; a press without is a click (no edit)
  map.dragging.disable();
  const from = e.containerPoint;
  let moved = false;
  const move = (ev) => { moved = moved || ev.containerPoint.distanceTo(from) >= 3; if (moved) marker.setLatLng(ev.latlng); };
  const up = async (ev) => {
    map.off("mousemove", move); map.off("mouseup", up); map.dragging.enable();
    if (!moved) return;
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
  else if (t === "delete") {
    const rest = mission.waypoints.filter((v) => v !== w);
    if (!rest.length) { $("mission-error").textContent = "the last waypoint stays: a mission needs one (move it, or add another first)"; return; }
    // a depot deleted moves to the first other waypoint, as the hint says
    const moved = [];
    for (const d of ["start", "end"]) if (mission.depots[d] === w.id) { mission.depots[d] = rest[0].id; moved.push(d); }
    mission.waypoints = rest;
    edited().then((kept) => {
      if (kept && moved.length) $("sync").textContent = `waypoint ${w.id} deleted: the ${moved.join(" and ")} depot is now waypoint ${rest[0].id}`;
    });
    return;
  } else return;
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

const KINDS = { solve: "solve", front: "Pareto front", fleet: "fleet advice" };

async function startJob(path, body) {
  $("solve-error").textContent = "";
  await saving;  // the job solves the mission as last written
  if (!mission.waypoints.length) { $("solve-error").textContent = "nothing to solve yet: add waypoints on the map first"; return; }
  try {
    const { job } = await api("POST", path, body);
    follow(job);
  } catch (err) { say("solve-error", err); }
}

function finalWords(j) {
  // the run's own result once it ends (the validator's numbers of what is drawn), not a progress sample
  const run = j.result.runs[0], u = run.unit || "m";
  if (j.kind === "fleet") {
    const ok = j.result.runs.filter((r) => r.f2 !== null);
    return `fleet advice done: ${ok.length} fleet sizes solved`;
  }
  if (j.kind === "front") {
    const n = run.archive.length || (run.routes.length ? 1 : 0);
    return `Pareto front done: ${n} point${n === 1 ? "" : "s"} (drawn in the chart below)`;
  }
  if (!run.routes.length) return `solve ended: ${run.status}${run.message ? ", " + run.message : ""}; no routes`;
  return `solve done: ${run.status}, ${run.valid ? "valid" : "INVALID"} · f1 = ${fmt(run.f1, 1)} ${u}, f2 = ${fmt(run.f2, 1)} ${u}`;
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
      // a sample of the search: its lowest f1 and lowest f2 so far may belong to different solutions
      if (g.iterations) p += ` · iteration ${g.iterations}: lowest f1 so far ${fmt(g.f1, 1)} ${u}, lowest f2 so far ${fmt(g.f2, 1)} ${u}`;
      const what = KINDS[j.kind] || j.kind;
      $("job").textContent = `${what}: ${j.state}${p}, ${j.elapsed.toFixed(1)} s` + (j.reason ? ` · ${j.reason}` : "");
      if (j.state === "running") { await sleep(40); continue; }
      if (j.state === "error") { $("job").textContent = `${what}: failed`; say("solve-error", j.error); }
      if (j.state === "done") {
        await show(j);
        $("job").textContent = `${finalWords(j)} · ${fmt(j.elapsed, 1)} s · shown after ${((performance.now() - t0) / 1000).toFixed(2)} s`;
      }
      break;
    }
  } catch (err) { say("solve-error", err); }
  if (attached === id) attached = null;
}

async function show(j) {
  const res = j.result, run = res.runs[0], at = { version: res.version, key: res.key };
  if (j.kind === "solve") return drawRun(run, at);
  if (j.kind === "front") {
    const pts = run.archive.length ? run.archive : run.routes.length ? [run] : [];
    charted = at;
    $("chart-title").textContent = `Pareto front, N_v = ${run.n_uavs}`;
    const base = { status: run.status, message: run.message, unit: run.unit, n_uavs: run.n_uavs, wall_time: run.wall_time };
    scatter(pts, "f1", "f2", `f1 (${run.unit})`, `f2 (${run.unit})`, (p) => drawRun({ ...base, ...p }, at),
      `${pts.length} points: f1 (x) against f2 (y); click one for its routes` +
      (pts.length === 1 ? " · one point: on this mission the shortest total and the shortest longest route are the same solution" : ""));
    if (!pts.length) drawRun(run, at);
    return;
  }
  const runs = res.runs.filter((r) => r.f2 !== null), u = run.unit;  // fleet advice
  let knee = null;  // the first fleet size after which one more UAV shortens the longest route by < 5 %
  for (let k = 0; k + 1 < runs.length && knee === null; k++) if (runs[k + 1].f2 > 0.95 * runs[k].f2) knee = k;
  charted = at;
  $("chart-title").textContent = "Fleet advice";
  scatter(runs.map((r, k) => ({ ...r, mark: k === knee })), "n_uavs", "f2", "N_v", `f2 (${u})`, (p) => drawRun(p, at),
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
      else key = s.key;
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

async function drawRun(run, at) {
  await prepare([...run.paths.flat(), ...run.uavs.flatMap((v) => v.holds.map((h) => [h[0], h[1]]))]);
  shown = { run, version: at.version, key: at.key };
  layers.routes.clearLayers();
  const u = run.unit || "m";
  run.paths.forEach((path, k) => {
    if (path.length < 2) return;
    const stops = run.uavs[k].stops.map(([id, t]) => `${id} at ${fmt(t, 1)} s`).join(", ");
    L.polyline(path.map((p) => ll(p[0], p[1])), { color: color(k), weight: 3, className: "route" })
      .bindTooltip(text(`UAV ${k + 1}: ${stops}`), { sticky: true }).addTo(layers.routes);
    // each leg: a wide invisible line over the route, for its stats on hover and an insert on click
    (run.uavs[k].legs || []).forEach((leg, j) => {
      if (leg.path.length < 2) return;
      const line = L.polyline(leg.path.map((p) => ll(p[0], p[1])), { color: color(k), weight: 14, opacity: 0, className: "leg" });
      const about = `UAV ${k + 1}, leg ${j + 1}: ${leg.from} → ${leg.to} · ${fmt(leg.length, 1)} m · ${fmt(leg.time, 1)} s`;
      line.on("mouseover", () => { $("stats-leg").textContent = about; });
      line.on("mouseout", () => { $("stats-leg").textContent = ""; });
      line.on("click", (e) => { L.DomEvent.stop(e); insertOnLeg(k, j, e); });
      line.addTo(layers.routes);
    });
    for (const [x, y, t, s] of run.uavs[k].holds) {
      L.circleMarker(ll(x, y), { radius: 4, color: color(k), fillColor: "#fff", fillOpacity: 1, className: "hold" })
        .bindTooltip(text(`UAV ${k + 1} holds ${fmt(s, 1)} s from t = ${fmt(t, 1)} s`)).addTo(layers.routes);
    }
  });
  const out = $("result");
  out.replaceChildren();
  const pre = document.createElement("pre");
  if (run.status === "edited") run.message = run.message || "routes edited on the page, scored by the validator";
  if (!run.routes.length) {
    pre.className = run.status === "timeout" ? "timed-out" : "";
    pre.textContent = run.status === "timeout"
      ? `timed out: ${run.message || "the solver stopped at its limit"} · no routes found`
      : `status ${run.status}: ${run.message || "no routes"}`;
  } else {
    const routes = run.routes.map((r, k) => `UAV ${k + 1}: ${r.join(" ")}`).join("\n");
    pre.textContent = `status ${run.status}${run.status === "timeout" ? " (stopped at its time limit: the best found so far)" : ""}` +
      (run.status === "edited" ? ` (${run.message})` : "") +
      ` · ${run.valid ? "valid" : "INVALID"}\nf1 = ${fmt(run.f1, 4)} ${u}  f2 = ${fmt(run.f2, 4)} ${u}\n` +
      `T_max = ${fmt(run.t_max)} s` + (run.wall_time === null || run.wall_time === undefined ? "" : ` · ${fmt(1000 * run.wall_time, 1)} ms`) + `\n${routes}` +
      (run.violations && run.violations.length ? "\n" + run.violations.join("\n") : "");
  }
  out.appendChild(pre);
  legend(run);
  const horizon = Math.max(1e-9, ...run.uavs.map((v) => v.time), ...mission.obstacles.flatMap((o) =>
    [...(o.active || []).flat(), ...(o.track || []).map((p) => p[0])]));
  $("time").max = horizon; $("time").value = 0;
  await drawTime();
  markStale();
  stats();
}

function stats() {
  // the mission stats bar: the mission, and once solved the distance and time in all and per UAV
  const n = mission.waypoints.length, bits = [`${n} waypoint${n === 1 ? "" : "s"}`];
  if (shown && shown.run.uavs.length) {
    const uavs = shown.run.uavs, dist = uavs.reduce((a, v) => a + v.length, 0), legs = uavs.reduce((a, v) => a + (v.legs || []).length, 0);
    bits.push(`${uavs.length} UAVs`, `distance ${fmt(dist, 0)} m in all, longest ${fmt(Math.max(...uavs.map((v) => v.length)), 0)} m`,
              `flight time ${fmt(Math.max(...uavs.map((v) => v.time)), 1)} s (longest), ${fmt(uavs.reduce((a, v) => a + v.time, 0), 1)} s in all`,
              `${legs} legs (hover one for its distance and time)`);
    if (isStale()) bits.push("stale: solve again");
  } else bits.push("no routes yet: Solve");
  $("stats-mission").textContent = bits.join(" · ");
}

async function insertOnLeg(k, j, e) {
  // a waypoint inserted on UAV k's leg j: added to the mission and to that route between the leg's ends,
  // then the edited routes are scored by the server's validator for the mission as it now stands
  if (tool() !== "waypoint" || !shown || isStale()) return mapClick(e);
  const routes = shown.run.routes.map((r) => [...r]);
  const [px, py] = await fromView(e.latlng);
  const [x, y] = snap(px, py), id = mission.waypoints.reduce((a, w) => Math.max(a, w.id), 0) + 1;
  grow(x, y); missionToForm();
  mission.waypoints.push({ id, x, y });
  if (!(await edited())) return;
  routes[k].splice(j + 1, 0, id);
  try {
    const r = await api("POST", "/api/score", { routes, version });
    await drawRun(r.run, { version: r.version, key: r.key });
    $("job").textContent = `waypoint ${id} inserted on UAV ${k + 1}'s leg ${routes[k][j]} → ${routes[k][j + 2]}: f1 = ${fmt(r.run.f1, 1)}, f2 = ${fmt(r.run.f2, 1)} ${r.run.unit} (solve again for the best routes)`;
  } catch (err) { say("solve-error", err); }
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
    if (p) L.circleMarker(ll(p[0], p[1]), { radius: 6, color: "#000", weight: 1, fillColor: color(k), fillOpacity: 1, className: "uav",
                                            pane: "uavs", renderer: renderers.uavs })
      .bindTooltip(text(`UAV ${k + 1} at t = ${t.toFixed(1)} s`)).addTo(layers.uavs);
  });
}
$("time").oninput = () => drawTime();
$("play").onclick = () => {
  if (playing) { cancelAnimationFrame(playing); playing = null; $("play").textContent = "Play"; return; }
  const slider = $("time"), horizon = Number(slider.max), t0 = performance.now();
  const from = Number(slider.value) >= horizon * (1 - 1e-9) ? 0 : Number(slider.value);
  $("play").textContent = "Pause";
  const step = async (now) => {
    // the time is kept here, not read back from the slider (which rounds it): the last frame is the end
    const t = Math.min(horizon, from + ((now - t0) / (1000 * playSeconds)) * horizon);
    slider.value = t >= horizon ? slider.max : t;
    await drawTime();
    if (t < horizon && playing) playing = requestAnimationFrame(step);
    else { playing = null; $("play").textContent = "Play"; }
  };
  playing = requestAnimationFrame(step);
};

const isStale = () => !!shown && shown.key !== key;

function markStale() {
  // results solved for another mission than the one held are greyed and say so and cannot be exported;
  // an undo back to the solved mission makes them current again (the same content key)
  const old = isStale(), chartOld = charted && charted.key !== key;
  layers.routes.eachLayer((l) => l.getElement() && l.getElement().classList.toggle("stale", !!old));
  $("result").classList.toggle("stale", !!old);
  $("legend").classList.toggle("stale", !!old);
  $("stale-note").textContent = old ? `stale: the mission was edited after this solve (version ${shown.version}, now ${version}); solve again, or undo the edits` : "";
  $("chart").classList.toggle("stale", !!chartOld);
  $("chart-stale").textContent = chartOld ? "stale: solved for an earlier version of the mission" : "";
  $("export").disabled = !!old;
  stats();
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
  // visibly new: the chart is outlined for a moment and brought into view
  svg.classList.add("fresh"); setTimeout(() => svg.classList.remove("fresh"), 1500);
  svg.scrollIntoView({ block: "nearest" });
  markStale();
}

// ------------------------------------------------------------------ keep: save, export, experiment

async function keep(path, body) {
  $("keep").textContent = ""; $("keep-error").textContent = "";
  try {
    const r = await api("POST", path, body);
    if (r.uavs) return exported(r);
    $("keep").textContent = r.path ? `saved ${r.path}` : `wrote ${r.instance}; run: ${r.run}`;
  } catch (err) {
    // the server replaces nothing unless asked: ask the user, then send the same request with overwrite
    if (err.field === "overwrite" && !body.overwrite && window.confirm(err.reason)) return keep(path, { ...body, overwrite: true });
    say("keep-error", err);
  }
}
$("save").onclick = async () => { await saving; keep("/api/save", { path: $("save-path").value || undefined }); };
function exported(r) {
  // which plan goes to which vehicle: one line per UAV, in its route's colour, with its MAVLink system id
  // (QGroundControl loads AutoLoad<sysid>.plan by itself when that vehicle connects)
  const base = (f) => f.split(/[\\/]/).pop();
  const lines = r.uavs.map((v) => {
    const row = document.createElement("div"), sw = document.createElement("span");
    sw.className = "swatch"; sw.style.background = color(v.uav - 1);
    row.className = "export-row";
    row.append(sw, ` UAV ${v.uav} (system id ${v.sysid}): ${base(v.plan)}, ${base(v.waypoints)}`);
    return row;
  });
  const head = document.createElement("div");
  head.textContent = `exported ${r.files.length} files into ${r.folder}:`;
  const tail = document.createElement("div");
  tail.textContent = "every route: routes.geojson, routes.kml";
  $("keep").replaceChildren(head, ...lines, tail);
}

$("export").onclick = async () => {
  await saving;
  $("keep").textContent = ""; $("keep-error").textContent = "";
  if (!shown || !shown.run.routes.length) { $("keep-error").textContent = "nothing to export yet: solve the mission first"; return; }
  if (isStale()) { $("keep-error").textContent = "these routes were solved before the last edits: solve again (or undo the edits) to export"; return; }
  let o = null;
  if (!origin) {
    const v = $("origin").value.trim(), parts = v.split(",").map((t) => (t.trim() === "" ? NaN : Number(t)));
    if (!v || !(parts.length === 2 || parts.length === 3) || !parts.every(Number.isFinite) || Math.abs(parts[0]) > 90 || Math.abs(parts[1]) > 180) {
      $("keep-error").textContent = "this mission is in local metres: give the latitude and longitude of its (0, 0) in the origin field (lat, lon, or lat, lon, altitude AMSL) to export flight plans";
      return;
    }
    o = parts;
  }
  keep("/api/export", { routes: shown.run.routes, origin: o, version: shown.version });
};

$("open-file").onchange = async () => {
  // a mission file from this computer: its text is read by the server as `uavbench plan FILE` reads the
  // file, and replaces the mission (its origin too) only if it checks
  const f = $("open-file").files[0];
  if (!f) return;
  $("mission-error").textContent = ""; $("sync").textContent = `opening ${f.name}…`;
  await saving;
  try {
    await api("POST", "/api/open", { version, name: f.name, text: await f.text() });
    location.reload();  // a new mission, perhaps on another map (metric or lon/lat): the page starts afresh
  } catch (err) {
    $("sync").textContent = "";
    $("mission-error").textContent = `${f.name} was not opened: ${words(err)}`;
    if (err.status === 409) await reload("this mission was changed in another tab: reloaded it");
  }
  $("open-file").value = "";
};
$("experiment").onclick = async () => { await saving; keep("/api/experiment", { name: mission.name }); };
for (const id of FIELDS) $(id).onchange = () => { if (readable(id)) { edited(); fit(); } };
$("bounds").onchange = async () => {
  // four numbers, the lower corner first: metres, or lon, lat on a geographic mission (its corners
  // projected to the mission's plane); anything else is refused here and never sent
  const typed = $("bounds").value, b = typed.split(",").map((v) => (v.trim() === "" ? NaN : Number(v)));
  const need = origin ? "bounds are four numbers: west longitude, south latitude, east longitude, north latitude"
                      : "bounds are four numbers of metres: xmin, ymin, xmax, ymax";
  if (b.length !== 4 || !b.every(Number.isFinite)) return refuse("bounds", need);
  if (!(b[0] < b[2] && b[1] < b[3])) return refuse("bounds", need + ", with the first two below the last two");
  if (origin && !(b[0] >= -180 && b[2] <= 180 && b[1] >= -90 && b[3] <= 90)) return refuse("bounds", need + " (within ±180°, ±90°)");
  if (origin) {
    const [sw, ne] = await toLocal([[b[0], b[1]], [b[2], b[3]]]);
    mission.map.bounds = [sw[0], sw[1], ne[0], ne[1]];
  } else mission.map.bounds = b;
  await edited(); fit();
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
  mission = r.mission; version = r.version; key = r.key; origin = r.origin; lastJSON = accepted = JSON.stringify(mission);
  map = L.map("map", origin ? { minZoom: 1, maxZoom: 22 } : { crs: L.CRS.Simple, minZoom: -6, maxZoom: 6, zoomSnap: 0.25 });
  // panes over the routes (overlayPane, 400): the UAVs, then the waypoints on top, so
  // that a waypoint is always what a click or a drag on it reaches
  for (const [name, z] of [["uavs", 420], ["waypoints", 450]]) map.createPane(name).style.zIndex = z;
  renderers.waypoints = L.svg({ pane: "waypoints" });
  renderers.uavs = L.svg({ pane: "uavs" });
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
