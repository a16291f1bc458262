// The views the operator and observer pages share, read-only: vehicle picker, driver view,
// route, plug-ins, plan view, system status, log.  The operator page (operator.js) adds the
// command controls on top of this class; the observer page never loads them, so its DOM has
// none.  Everything arrives over rosbridge (rosbridge.js) from the platform's topics and
// read-only services.

import { Rosbridge, sameOriginBridgeUrl } from "./rosbridge.js";
import { PlanView } from "./planview.js";

export const TYPES = {
  HostState: "carma_msgs/msg/HostState",
  RouteState: "carma_msgs/msg/RouteState",
  SpeedAccel: "carma_msgs/msg/SpeedAccel",
  GuidanceState: "carma_msgs/msg/GuidanceState",
  TrajectoryPlan: "carma_msgs/msg/TrajectoryPlan",
  RoadwayObstacleList: "carma_msgs/msg/RoadwayObstacleList",
  UiInstruction: "carma_msgs/msg/UiInstruction",
  SystemAlert: "carma_msgs/msg/SystemAlert",
  DriverStatus: "carma_msgs/msg/DriverStatus",
  SystemCapability: "carma_msgs/msg/SystemCapability",
  PlatooningInfo: "carma_msgs/msg/PlatooningInfo",
  OperatorSpeedLimit: "carma_msgs/msg/OperatorSpeedLimit",
  Log: "carma_msgs/msg/Log",
  SimWorldState: "carma_msgs/msg/SimWorldState",
  SimSignalState: "carma_msgs/msg/SimSignalState",
};

export const GUIDANCE_STATES = ["STARTUP", "DRIVERS_READY", "ACTIVE", "ENGAGED", "INACTIVE", "SHUTDOWN"];
const ROUTE_STATES = ["LOADING_ROUTES", "ROUTE_SELECTION", "WAITING_TO_START", "FOLLOWING_ROUTE"];
const ALERT_TYPES = { 1: "CAUTION", 2: "WARNING", 3: "FATAL", 4: "NOT_READY", 5: "DRIVERS_READY", 6: "SHUTDOWN" };
const DRIVER_STATUS = ["OFF", "OPERATIONAL", "DEGRADED", "FAULT"];
const INSTRUCTION_TYPES = ["INFO", "ACK_REQUIRED", "NO_ACK_REQUIRED"];
const LOG_LEVELS = { 10: "DEBUG", 20: "INFO", 30: "WARN", 40: "ERROR", 50: "FATAL" };
const PLATOON_STATES = ["STANDBY", "LEADER", "LEADER_WAITING", "CANDIDATE_FOLLOWER", "FOLLOWER"];
const MPS_TO_MPH = 2.2369362920544;
const LOG_LINES = 300;
const PROMPT_SHOWN_S = 8;

/** document.createElement with attributes and children (strings become text). */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "class") node.className = value;
    else if (key === "text") node.textContent = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

export const $ = (sel) => document.querySelector(sel);

function setText(sel, text) {
  const node = typeof sel === "string" ? $(sel) : sel;
  if (node && node.textContent !== text) node.textContent = text;
}

function fmt(value, digits = 1, unit = "") {
  if (value === null || value === undefined || Number.isNaN(value) || !Number.isFinite(value)) return "–";
  return `${value.toFixed(digits)}${unit}`;
}

/** A uint8[] field as rosbridge sends it (base64 text) or as a plain array -> Uint8Array. */
export function bytesOf(value) {
  if (typeof value === "string") return Uint8Array.from(atob(value), (c) => c.charCodeAt(0));
  return Uint8Array.from(value || []);
}

export function stampSeconds(header) {
  const s = header && header.stamp;
  return s ? s.sec + s.nanosec * 1e-9 : NaN;
}

/** The page's hash as key=value pairs (#token=...&vehicle=veh1). */
export function hashParams() {
  const out = new URLSearchParams(location.hash.replace(/^#/, ""));
  return out;
}

export class App {
  constructor(mode) {
    this.mode = mode;  // "operator" or "observer"
    this.ros = new Rosbridge(sameOriginBridgeUrl());
    this.config = {};
    this.vehicles = [];
    this.vehicle = null;
    this.vehicleSubs = [];
    this.topics = {};  // name -> type, from rosapi
    this.view = {};    // the latest shown values (read by the browser tests)
    this.drivers = new Map();
    this.instructions = [];
    this.alerts = [];
    this.plugins = [];
    this.routes = [];
    this.plan = null;
    this.routeState = null;
    this.planView = null;
    this.logFilter = { vehicleOnly: true, minLevel: 20 };
    window.carma = this;
  }

  async start() {
    try {
      const response = await fetch("config.json", { cache: "no-store" });
      if (response.ok) this.config = await response.json();
    } catch (e) {
      this.config = {};
    }
    const title = [this.config.scenario || this.config.title || "CARMA", this.config.source === "recording" ? "(recording)" : ""];
    setText("#page-title", title.join(" ").trim());
    setText("#pacing", this.config.pacing ? `pacing: ${this.config.pacing}` : "");
    const canvas = $("#plan-canvas");
    if (canvas) this.planView = new PlanView(canvas);
    $("#vehicle-picker").addEventListener("change", (e) => this.selectVehicle(e.target.value));
    const vehicleOnly = $("#log-vehicle-only");
    if (vehicleOnly) vehicleOnly.addEventListener("change", (e) => { this.logFilter.vehicleOnly = e.target.checked; });
    const level = $("#log-level");
    if (level) level.addEventListener("change", (e) => { this.logFilter.minLevel = Number(e.target.value); });
    this.ros.addEventListener("connection", (e) => this.onConnection(e.detail.connected));
    this.ros.addEventListener("status", (e) => this.bridgeStatus(e.detail));
    this.ros.addEventListener("role", (e) => this.onRole(e.detail.role));
    this.ros.subscribe("/rosout", TYPES.Log, (m) => this.onLog(m), { queue_length: 50 });
    this.ros.connect();
    setInterval(() => this.refreshVehicles(), 3000);
    setInterval(() => this.refreshPlugins(), 2000);
    setInterval(() => this.tick(), 500);
    this.onRole("observer");
  }

  // ------------------------------------------------------------------ connection
  onConnection(connected) {
    const badge = $("#connection");
    badge.textContent = connected ? "connected" : "disconnected: reconnecting…";
    badge.className = `badge ${connected ? "ok" : "bad"}`;
    this.log("ui", connected ? `connected to ${this.ros.url}` : "connection lost", connected ? 20 : 40);
    if (connected) this.refreshVehicles();
  }

  onRole(role) {
    const badge = $("#role");
    if (badge) {
      badge.textContent = role;
      badge.className = `badge ${role === "operator" ? "ok" : "muted"}`;
    }
  }

  bridgeStatus(status) {
    this.log("rosbridge", status.msg, status.level === "error" ? 40 : status.level === "warning" ? 30 : 20);
  }

  // ------------------------------------------------------------------ vehicles
  async refreshVehicles() {
    if (!this.ros.connected) return;
    let answer;
    try {
      answer = await this.ros.callService("/rosapi/topics", {});
    } catch (e) {
      return;
    }
    const topics = {};
    answer.topics.forEach((t, i) => { topics[t] = answer.types[i]; });
    this.topics = topics;
    const found = new Set();
    for (const name of answer.topics) {
      const m = /^\/([^/]+)\/guidance\/state$/.exec(name);
      if (m) found.add(m[1]);
    }
    for (const id of this.worldCarmaIds ? this.worldCarmaIds() : []) found.add(id);
    const vehicles = [...found].sort();
    if (vehicles.join() !== this.vehicles.join()) {
      this.vehicles = vehicles;
      const picker = $("#vehicle-picker");
      picker.replaceChildren(...vehicles.map((v) => el("option", { value: v, text: v })));
      if (!vehicles.length) picker.append(el("option", { value: "", text: "no CARMA vehicle yet" }));
      setText("#vehicle-count", vehicles.length > 1 ? `${vehicles.length} vehicles` : "");
    }
    const wanted = hashParams().get("vehicle");
    if (!this.vehicle && vehicles.length) this.selectVehicle(vehicles.includes(wanted) ? wanted : vehicles[0]);
    else if (this.vehicle) $("#vehicle-picker").value = this.vehicle;
  }

  selectVehicle(id) {
    if (!id || id === this.vehicle) return;
    for (const off of this.vehicleSubs) off();
    this.vehicleSubs = [];
    this.vehicle = id;
    this.view = { vehicle: id };
    this.drivers.clear();
    this.instructions = [];
    this.alerts = [];
    this.plan = null;
    this.routeState = null;
    this.plugins = [];
    this.routes = [];
    this.routeTouched = false;
    $("#vehicle-picker").value = id;
    const params = hashParams();
    params.set("vehicle", id);
    history.replaceState(null, "", `#${params.toString()}`);
    const v = `/${id}`;
    const sub = (topic, type, cb, options) => this.vehicleSubs.push(this.ros.subscribe(topic, type, cb, options));
    sub(`${v}/environment/host_state`, TYPES.HostState, (m) => this.onHostState(m), { throttle_rate: 100 });
    sub(`${v}/environment/route_state`, TYPES.RouteState, (m) => this.onRouteState(m), { throttle_rate: 200 });
    sub(`${v}/drivers/controller/cmd`, TYPES.SpeedAccel, (m) => this.onCommand(m), { throttle_rate: 200 });
    sub(`${v}/guidance/state`, TYPES.GuidanceState, (m) => this.onGuidanceState(m), { queue_length: 5 });
    sub(`${v}/guidance/plan`, TYPES.TrajectoryPlan, (m) => this.onPlan(m), { throttle_rate: 200 });
    sub(`${v}/environment/roadway_obstacles`, TYPES.RoadwayObstacleList, (m) => this.onObstacles(m), { throttle_rate: 200 });
    sub(`${v}/ui/instructions`, TYPES.UiInstruction, (m) => this.onInstruction(m), { queue_length: 20 });
    sub(`${v}/system_alert`, TYPES.SystemAlert, (m) => this.onAlert(m), { queue_length: 20 });
    sub(`${v}/drivers/discovery`, TYPES.DriverStatus, (m) => this.onDriverStatus(m), { queue_length: 20 });
    sub(`${v}/interface_manager/capabilities`, TYPES.SystemCapability, (m) => this.onCapabilities(m), { throttle_rate: 500 });
    sub(`${v}/guidance/platooning/info`, TYPES.PlatooningInfo, (m) => this.onPlatooning(m), { throttle_rate: 500 });
    sub(`${v}/ui/speed_limit`, TYPES.OperatorSpeedLimit, (m) => this.onOperatorLimit(m), { queue_length: 5 });
    setText("#operator-limit", "none heard");
    for (const sel of ["#speed", "#speed-mph", "#limit", "#cmd-speed", "#guidance-state", "#lon-plugin", "#lat-plugin"]) setText(sel, "–");
    this.renderInstructions();
    this.renderAlerts();
    this.renderDrivers();
    this.refreshPlugins();
    this.refreshRoutes();
    this.log("ui", `showing ${id}`, 20);
    this.onVehicleSelected(id);
  }

  onVehicleSelected(id) {}  // the pages add their own (the observer highlights it)

  // ------------------------------------------------------------------ driver view
  onHostState(m) {
    this.view.speed_mps = m.speed_mps;
    this.view.t_s = stampSeconds(m.header);
    setText("#speed", fmt(m.speed_mps, 1));
    setText("#speed-mph", `${fmt(m.speed_mps * MPS_TO_MPH, 0)} mph`);
    setText("#accel", `${fmt(m.accel_mps2, 2)} m/s²`);
    const clock = this.config.clock === "simulated" ? `t ${fmt(this.view.t_s, 1)} s (simulated)`
      : Number.isFinite(this.view.t_s) ? new Date(this.view.t_s * 1000).toLocaleTimeString() : "";
    setText("#clock", clock);
  }

  onRouteState(m) {
    this.routeState = m;
    this.view.speed_limit_mps = m.speed_limit_mps;
    this.view.route_state = ROUTE_STATES[m.state] || String(m.state);
    this.view.route_name = m.route_name;
    setText("#limit", m.route_name ? fmt(m.speed_limit_mps, 1) : "–");
    setText("#limit-mph", m.route_name ? `${fmt(m.speed_limit_mps * MPS_TO_MPH, 0)} mph` : "");
    setText("#route-name", m.route_name || "no route selected");
    setText("#route-state", this.view.route_state);
    $("#route-state").className = `badge ${m.state === 3 ? "ok" : m.state === 2 ? "warn" : "muted"}`;
    const progress = m.route_length_m > 0 ? Math.max(0, Math.min(1, m.downtrack_m / m.route_length_m)) : 0;
    $("#route-progress").style.width = `${(progress * 100).toFixed(1)}%`;
    setText("#route-downtrack", m.route_name ? `${fmt(m.downtrack_m, 0)} / ${fmt(m.route_length_m, 0)} m` : "");
    const lane = m.lane_index >= 0 ? `lane ${m.lane_index + 1} of ${m.lane_count} (from the right)` : "off the lanes";
    setText("#route-lane", m.route_name ? `${lane}${m.required_lane >= 0 ? `, lane ${m.required_lane + 1} required` : ""}` : "");
    setText("#route-extra", m.disabled_algorithms.length ? `disabled here: ${m.disabled_algorithms.join(", ")}` : "");
    if (this.planView) this.planView.setRouteState(m);
  }

  onCommand(m) {
    this.view.cmd_speed_mps = m.speed_mps;
    setText("#cmd-speed", fmt(m.speed_mps, 1));
    const flags = [m.acc_active ? "ACC following" : "", m.safety_override ? "collision guard" : ""].filter(Boolean);
    setText("#cmd-flags", flags.join(", "));
  }

  /** The operator's speed limit (the latest holds; active false clears it). */
  onOperatorLimit(m) {
    this.view.operator_limit_mps = m.active ? m.speed_mps : null;
    setText("#operator-limit", m.active ? `${fmt(m.speed_mps, 1)} m/s (${fmt(m.speed_mps * MPS_TO_MPH, 0)} mph) from ${m.source || "?"}`
      : "none (the route's limits)");
  }

  onGuidanceState(m) {
    this.guidance = m;
    this.view.guidance_state = m.state_name;
    const badge = $("#guidance-state");
    badge.textContent = m.state_name;
    badge.className = `state state-${m.state_name}`;
    setText("#arbitrator", m.arbitrator_state ? `arbitrator ${m.arbitrator_state}` : "");
    setText("#guidance-message", m.message || "");
    setText("#engage-blocker", m.engage_blocker ? `cannot engage: ${m.engage_blocker}` : "");
    const takeover = $("#takeover");
    if (takeover) takeover.hidden = !m.takeover_requested;
    this.updateControllers();
    this.onGuidanceChanged(m);
  }

  onGuidanceChanged(m) {}  // the operator page updates its engage button

  onPlan(m) {
    this.plan = m;
    this.updateControllers();
    if (this.planView) this.planView.setPlan(m);
  }

  onObstacles(m) {
    if (this.planView) this.planView.setObstacles(m);
  }

  /** Which plug-in plans the maneuver executing now, per dimension. */
  updateControllers() {
    const g = this.guidance;
    const at = this.routeState ? this.routeState.downtrack_m : NaN;
    const pick = (dims) => {
      const maneuvers = this.plan ? this.plan.maneuvers.filter((x) => dims.includes(x.dimension)) : [];
      const now = maneuvers.find((x) => x.start_dist_m <= at && at < x.end_dist_m) || maneuvers[0];
      return now ? `${now.planner} (${now.kind})` : "";
    };
    const engaged = g && g.state_name === "ENGAGED";
    const unplanned = (kind) => kind || "";  // no plan heard yet (a page that joined late): the kind only
    const lon = engaged ? pick([0, 2]) || unplanned(g.longitudinal_maneuver) : "none (not engaged)";
    const lat = engaged ? pick([1, 2]) || unplanned(g.lateral_maneuver) : "none (not engaged)";
    this.view.lon_plugin = lon;
    this.view.lat_plugin = lat;
    setText("#lon-plugin", lon || "–");
    setText("#lat-plugin", lat || "–");
  }

  // ------------------------------------------------------------------ instructions
  onInstruction(m) {
    const now = performance.now() / 1000;
    if (m.action === 1 || m.action === 2) {  // a lane change prompt (the fake steering driver)
      this.prompt = { text: m.msg, action: m.action, shown: now };
      this.renderPrompt();
    } else if (m.source.endsWith("/steering") && m.msg === "keep lane") {
      this.prompt = null;
      this.renderPrompt();
    }
    const item = { msg: m.msg, type: INSTRUCTION_TYPES[m.type] || String(m.type), action: m.action,
                   source: m.source, t_s: stampSeconds(m.header), acked: false, arrived: now,
                   id: m.id || 0, service: m.response_service || "" };
    const last = this.instructions[0];
    if (last && last.msg === item.msg && last.source === item.source && !last.acked && !item.id) {
      last.t_s = item.t_s;  // a repeated instruction (the steering driver repeats every few s)
      last.arrived = now;
      last.count = (last.count || 1) + 1;
    } else {
      this.instructions.unshift(item);
      this.instructions.length = Math.min(this.instructions.length, 20);
    }
    this.log(m.source, `instruction (${item.type}): ${m.msg}`, item.type === "ACK_REQUIRED" ? 30 : 20);
    this.renderInstructions();
  }

  renderPrompt() {
    const box = $("#prompt");
    const p = this.prompt;
    box.hidden = !p;
    this.view.prompt = p ? p.text : "";
    if (!p) return;
    box.replaceChildren(el("span", { class: "arrow", text: p.action === 1 ? "◀" : "▶" }), el("span", { text: p.text }));
  }

  ackControl(item) {
    return item.type === "ACK_REQUIRED" && !item.acked ? el("span", { class: "muted", text: "awaits the operator" }) : null;
  }

  renderInstructions() {
    const list = $("#instructions");
    const now = performance.now() / 1000;
    const shown = this.instructions.filter((i) => i.type === "ACK_REQUIRED" ? !i.acked || now - i.arrived < 30 : now - i.arrived < 30);
    list.replaceChildren(...(shown.length ? shown.map((item) => el("li", { class: `instr instr-${item.type}${item.acked ? " acked" : ""}` },
      el("span", { class: "instr-type", text: item.type.replace("_", " ").toLowerCase() }),
      el("span", { class: "instr-msg", text: item.msg + (item.count > 1 ? ` (×${item.count})` : "") }),
      el("span", { class: "instr-src", text: item.source.split("/").pop() }),
      item.acked ? el("span", { class: "ok-text", text: "acknowledged" }) : this.ackControl(item),
    )) : [el("li", { class: "muted", text: "no instructions" })]));
  }

  // ------------------------------------------------------------------ status
  onAlert(m) {
    const type = ALERT_TYPES[m.type] || String(m.type);
    const last = this.alerts[0];
    if (last && last.type === type && last.source === m.source && last.description === m.description) {
      last.count = (last.count || 1) + 1;  // a repeated alert (DRIVERS_READY comes every second)
      last.t_s = stampSeconds(m.header);
      this.renderAlerts();
      return;
    }
    this.alerts.unshift({ type, source: m.source, description: m.description, t_s: stampSeconds(m.header) });
    this.alerts.length = Math.min(this.alerts.length, 30);
    this.log(m.source, `alert ${type}: ${m.description}`, m.type === 3 ? 50 : m.type === 2 ? 40 : m.type === 1 ? 30 : 20);
    this.renderAlerts();
  }

  renderAlerts() {
    const list = $("#alerts");
    list.replaceChildren(...(this.alerts.length ? this.alerts.slice(0, 12).map((a) => el("li", { class: `alert alert-${a.type}` },
      el("span", { class: "badge", text: a.type }), el("span", { text: ` ${a.description}${a.count > 1 ? ` (×${a.count})` : ""}` }),
      el("span", { class: "muted", text: ` ${a.source} ${this.timeText(a.t_s)}` }))) : [el("li", { class: "muted", text: "no alerts" })]));
  }

  onDriverStatus(m) {
    this.drivers.set(m.name, { ...m, seen: performance.now() / 1000 });
    this.renderDrivers();
  }

  renderDrivers() {
    const body = $("#drivers");
    const now = performance.now() / 1000;
    const rows = [...this.drivers.values()].sort((a, b) => a.name.localeCompare(b.name)).map((d) => {
      const stale = now - d.seen > 3.5;
      const status = stale ? "SILENT" : DRIVER_STATUS[d.status] || String(d.status);
      return el("tr", {},
        el("td", { text: d.name.split("/").pop() }),
        el("td", {}, el("span", { class: `badge drv-${status}`, text: status })),
        el("td", { text: d.capabilities.join(", ") }),
        el("td", { class: "muted", text: stale ? `no status for ${(now - d.seen).toFixed(0)} s` : d.message }));
    });
    body.replaceChildren(...(rows.length ? rows : [el("tr", {}, el("td", { colspan: 4, class: "muted", text: "waiting for driver status (1 Hz)" }))]));
    this.view.drivers = this.drivers.size;
  }

  onCapabilities(m) {
    const names = ["position", "forward_sensing", "lon_control", "lat_control", "v2x", "cellular"];
    $("#capabilities").replaceChildren(...names.map((n) => el("span", { class: `chip ${m[n] ? "ok" : "bad"}`, text: n.replace("_", " ") })));
    setText("#capability-reasons", m.reasons.join("; "));
  }

  onPlatooning(m) {
    const state = PLATOON_STATES[m.state] || String(m.state);
    const box = $("#platoon");
    if (!box) return;
    box.hidden = false;
    const parts = [`${m.size} member${m.size === 1 ? "" : "s"}`, `position ${m.host_position + 1}`,
      Number.isFinite(m.actual_gap_m) ? `gap ${fmt(m.actual_gap_m, 1)} m (policy ${fmt(m.desired_gap_m, 1)} m)` : "",
      m.cacc_active ? "CACC" : "", m.fallback ? "ACC fallback" : ""].filter(Boolean);
    setText("#platoon-text", m.platoon_id ? `${state} in platoon ${m.platoon_id.slice(0, 8)}: ${parts.join(", ")}` : state);
  }

  // ------------------------------------------------------------------ plug-ins and routes
  async refreshPlugins() {
    if (!this.vehicle || !this.ros.connected) return;
    try {
      const answer = await this.ros.callService(`/${this.vehicle}/guidance/get_plugins`, {});
      this.plugins = answer.plugins;
      this.renderPlugins();
    } catch (e) {
      setText("#plugins-note", `plug-ins unknown: ${e.message}`);
    }
  }

  pluginControl(p) {
    return el("span", { class: p.activated ? "ok-text" : "muted", text: p.activated ? "on" : "off" });
  }

  renderPlugins() {
    const body = $("#plugins");
    body.replaceChildren(...this.plugins.map((p) => el("tr", { "data-plugin": p.name },
      el("td", { title: p.description }, el("strong", { text: p.name }),
        el("div", { class: "muted small", text: [p.strategic ? "strategic" : "", p.tactical ? "tactical" : "", p.state,
                                                  p.version ? `v${p.version}` : ""].filter(Boolean).join(" · ") })),
      el("td", {}, el("span", { class: `badge ${p.available ? "ok" : "bad"}`, text: p.available ? "available" : "unavailable" }),
        p.fault ? el("div", { class: "muted small", text: p.fault }) : null),
      el("td", { class: "plugin-switch" }, this.pluginControl(p), p.required ? el("div", { class: "muted small", text: "required" }) : null))));
    setText("#plugins-note", this.plugins.length ? "" : "no plug-ins reported");
    this.view.plugins = Object.fromEntries(this.plugins.map((p) => [p.name, p.activated]));
  }

  async refreshRoutes() {
    if (!this.vehicle || !this.ros.connected) return;
    try {
      const answer = await this.ros.callService(`/${this.vehicle}/environment/get_available_routes`, {});
      this.routes = answer.routes;
      this.renderRoutes();
    } catch (e) {
      this.log("ui", `routes unknown: ${e.message}`, 30);
    }
  }

  renderRoutes() {}  // the operator page shows the route selector

  // ------------------------------------------------------------------ log
  onLog(m) {
    this.log(m.name, m.msg, m.level, stampSeconds({ stamp: m.stamp }));
  }

  log(source, text, level = 20, t_s = NaN) {
    const pane = $("#log");
    if (!pane) return;
    if (level < this.logFilter.minLevel) return;
    if (this.logFilter.vehicleOnly && this.vehicle && source.startsWith("/")) {
      const first = source.split("/")[1];
      if (this.vehicles.includes(first) && first !== this.vehicle) return;
    }
    const line = el("div", { class: `log-line lvl-${LOG_LEVELS[level] || "INFO"}` },
      el("span", { class: "log-t", text: Number.isFinite(t_s) ? this.timeText(t_s) : new Date().toLocaleTimeString() }),
      el("span", { class: "log-src", text: source }), el("span", { text: text }));
    const atBottom = pane.scrollTop + pane.clientHeight >= pane.scrollHeight - 4;
    pane.append(line);
    while (pane.childElementCount > LOG_LINES) pane.firstElementChild.remove();
    if (atBottom) pane.scrollTop = pane.scrollHeight;
  }

  timeText(t_s) {
    if (!Number.isFinite(t_s)) return "";
    return this.config.clock === "simulated" ? `${t_s.toFixed(1)} s` : new Date(t_s * 1000).toLocaleTimeString();
  }

  tick() {
    const now = performance.now() / 1000;
    if (this.prompt && now - this.prompt.shown > PROMPT_SHOWN_S) {
      this.prompt = null;
      this.renderPrompt();
    }
    this.renderDrivers();
    setText("#frames", `${this.ros.received} messages`);
  }
}
