// The operator page: the shared views (app.js) plus the command controls: token entry
// (rosbridge auth), route selection and start, plug-in activation switches, the engage
// button and instruction acknowledgements.  Without the operator role every control is
// disabled and says why; the server refuses commands from observers anyway.

import { App, el, $, hashParams, stampSeconds } from "./app.js";

const NEED_TOKEN = "Commands need the operator token: enter it above (it is printed where the platform was started).";

class OperatorApp extends App {
  constructor() {
    super("operator");
    this.isOperator = false;
    this.routeStateStaleUntil = -Infinity;  // route states stamped up to this are older than the last selection
  }

  async start() {
    $("#auth-form").addEventListener("submit", (e) => {
      e.preventDefault();
      this.authenticate($("#token").value.trim());
    });
    $("#engage").addEventListener("click", () => this.toggleEngage());
    $("#speed-limit-form").addEventListener("submit", (e) => {
      e.preventDefault();
      this.setSpeedLimit(Number($("#speed-limit-input").value));
    });
    $("#speed-limit-clear").addEventListener("click", () => this.clearSpeedLimit());
    $("#route-select").addEventListener("change", () => { this.routeTouched = true; });
    $("#route-select-btn").addEventListener("click", () => this.selectRoute());
    $("#route-start").addEventListener("click", () => this.startRoute());
    $("#route-abort").addEventListener("click", () => this.abortRoute());
    $("#plugins").addEventListener("change", (e) => {
      const input = e.target.closest("input.plugin-toggle");
      if (input) this.setPlugin(input.dataset.plugin, input.checked, input);
    });
    $("#instructions").addEventListener("click", (e) => {
      const button = e.target.closest("button.ack");
      if (button) this.acknowledge(Number(button.dataset.index));
    });
    const params = hashParams();
    const token = params.get("token");
    if (token) {  // from the printed address: used once, then taken out of the address bar
      params.delete("token");
      history.replaceState(null, "", params.toString() ? `#${params.toString()}` : location.pathname);
      $("#token").value = token;
      this.ros.addEventListener("connection", (e) => {
        if (e.detail.connected && !this.isOperator) this.authenticate(token);
      }, { once: true });
    }
    await super.start();
    this.applyRole();
  }

  onRole(role) {
    super.onRole(role);
    this.isOperator = role === "operator";
    this.applyRole();
  }

  applyRole() {
    const on = this.isOperator;
    for (const node of document.querySelectorAll(".command")) {
      node.disabled = !on || node.dataset.blocked === "1";
      node.title = on ? "" : NEED_TOKEN;
    }
    for (const note of document.querySelectorAll(".command-note")) {
      note.textContent = on ? "" : NEED_TOKEN;
      note.hidden = on;
    }
    if ($("#auth-status") && !on && !this.authError) $("#auth-status").textContent = "observer: read-only";
    this.renderPlugins();
    this.renderInstructions();
  }

  async authenticate(token) {
    const status = $("#auth-status");
    if (!token) {
      status.textContent = "enter the operator token";
      return;
    }
    status.textContent = "authenticating…";
    try {
      await this.ros.authenticate(token);
      this.authError = "";
      status.textContent = "operator: commands enabled";
      this.log("ui", "authenticated as the operator", 20);
    } catch (e) {
      this.authError = e.message;
      this.ros.forgetToken();
      status.textContent = `refused: ${e.message}`;
      this.log("ui", `auth refused: ${e.message}`, 40);
    }
  }

  async command(what, service, args) {
    const out = $("#command-result");
    try {
      const values = await this.ros.callService(service, args);
      const ok = values.success !== undefined ? values.success : (values.error_status === undefined || values.error_status === 0);
      const text = `${what}: ${ok ? "done" : "refused"}${values.message ? ` (${values.message})` : ""}`;
      out.textContent = text;
      out.className = ok ? "ok-text" : "bad-text";
      this.log("operator", text, ok ? 20 : 30);
      return ok;
    } catch (e) {
      out.textContent = `${what}: ${e.message}`;
      out.className = "bad-text";
      this.log("operator", `${what}: ${e.message}`, 40);
      return false;
    }
  }

  // ------------------------------------------------------------------ engage
  onGuidanceChanged(m) {
    const button = $("#engage");
    const engaged = m.state_name === "ENGAGED";
    button.textContent = engaged ? "Disengage guidance" : "Engage CAV guidance";
    button.classList.toggle("engaged", engaged);
    button.dataset.blocked = !engaged && m.engage_blocker ? "1" : "0";
    button.disabled = !this.isOperator || button.dataset.blocked === "1";
  }

  toggleEngage() {
    const engaged = this.guidance && this.guidance.state_name === "ENGAGED";
    this.command(engaged ? "disengage" : "engage", `/${this.vehicle}/guidance/engage`, { engage: !engaged });
  }

  // ------------------------------------------------------------------ operator speed limit
  setSpeedLimit(speed) {
    const out = $("#command-result");
    if (!Number.isFinite(speed) || speed < 0 || $("#speed-limit-input").value === "") {
      out.textContent = "speed limit: give a speed in m/s (0 or more)";
      out.className = "bad-text";
      return;
    }
    this.publishLimit({ active: true, speed_mps: speed }, `speed limit ${speed.toFixed(1)} m/s`);
  }

  clearSpeedLimit() {
    this.publishLimit({ active: false, speed_mps: 0 }, "speed limit cleared");
  }

  publishLimit(fields, what) {
    const msg = { ...fields, accel_mps2: 0, decel_mps2: 0, source: `/${this.vehicle}/ui/operator_page` };
    const sent = this.ros.publish(`/${this.vehicle}/ui/speed_limit`, "carma_msgs/msg/OperatorSpeedLimit", msg);
    const out = $("#command-result");
    out.textContent = sent ? `${what}: sent (guidance plans within it from its next trajectory)` : `${what}: not connected`;
    out.className = sent ? "ok-text" : "bad-text";
    this.log("operator", `${what}${sent ? "" : " (not connected)"}`, sent ? 20 : 40);
  }

  // ------------------------------------------------------------------ routes
  onRouteState(m) {
    super.onRouteState(m);
    // each route control is enabled only in the route states that accept it
    const block = (sel, blocked, why) => {
      const node = $(sel);
      node.dataset.blocked = blocked ? "1" : "0";
      node.disabled = !this.isOperator || blocked;
      if (this.isOperator) node.title = blocked ? why : "";
    };
    block("#route-select-btn", !(m.state === 1 || m.state === 2), "a route is being followed: abort it first");
    // after a selection, only a route state computed after it shows the host on the new route
    // (the route node publishes one per host state, the bridge throttles it to 5 Hz)
    const fresh = stampSeconds(m.header) > this.routeStateStaleUntil;
    block("#route-start", !(m.state === 2 && m.position_valid && fresh),
      m.state === 2 ? "waiting for the host position on the route" : "select a route first");
    block("#route-abort", !(m.state === 2 || m.state === 3), "no active route");
    const select = $("#route-select");
    if (!this.routeTouched && m.route_name && select.value !== m.route_name
        && [...select.options].some((o) => o.value === m.route_name)) select.value = m.route_name;
  }

  renderRoutes() {
    const select = $("#route-select");
    const current = (this.routeTouched && select.value) || (this.routeState && this.routeState.route_name) || "";
    select.replaceChildren(...this.routes.map((r) => el("option", { value: r.name, text: `${r.name} (${(r.length_m / 1000).toFixed(2)} km)` })));
    if (!this.routes.length) select.append(el("option", { value: "", text: "no routes available" }));
    if (current) select.value = current;
  }

  async selectRoute() {
    const name = $("#route-select").value;
    this.routeTouched = false;  // from now on the selector follows the route state again
    if (!name) return;
    this.routeStateStaleUntil = Infinity;  // no start until the node has placed the host on it
    $("#route-start").disabled = true;
    const ok = await this.command(`select route ${name}`, `/${this.vehicle}/environment/set_active_route`, { route_name: name });
    const seen = Number.isFinite(this.view.t_s) ? this.view.t_s : -Infinity;
    this.routeStateStaleUntil = ok ? seen + 0.25 : -Infinity;
  }

  startRoute() {
    this.command("start route", `/${this.vehicle}/environment/start_active_route`, {});
  }

  abortRoute() {
    this.command("abort route", `/${this.vehicle}/environment/abort_active_route`, {});
  }

  // ------------------------------------------------------------------ plug-ins
  pluginControl(p) {
    const reason = !this.isOperator ? "NEED" : p.required ? "required plug-ins stay on" : "";
    return el("label", { class: "switch", title: reason === "NEED" ? "needs the operator token" : reason },
      el("input", { type: "checkbox", class: "plugin-toggle command", "data-plugin": p.name,
                    checked: p.activated, disabled: reason !== "", "data-blocked": p.required ? "1" : "0",
                    "aria-label": `activate ${p.name}` }),
      el("span", { class: "slider" }));
  }

  async setPlugin(name, on, input) {
    input.disabled = true;
    const ok = await this.command(`${on ? "activate" : "deactivate"} ${name}`, `/${this.vehicle}/guidance/set_plugin_activation`, { name, activated: on });
    if (!ok) input.checked = !on;
    await this.refreshPlugins();
  }

  // ------------------------------------------------------------------ instructions
  ackControl(item) {
    if (item.type !== "ACK_REQUIRED" || item.acked) return null;
    const index = this.instructions.indexOf(item);
    return el("button", { class: "ack command", "data-index": index, disabled: !this.isOperator,
                          title: this.isOperator ? "" : "needs the operator token", text: "Acknowledge" });
  }

  async acknowledge(index) {
    const item = this.instructions[index];
    if (!item || !this.isOperator) return;
    if (item.id && item.service) {
      // the platform's answer decides (guidance/acknowledge_instruction): an expired or
      // already answered instruction is refused and stays unacknowledged here
      const ok = await this.command("acknowledge", item.service, { id: item.id, accepted: true });
      if (!ok) return;
    } else {
      this.log("operator", `acknowledged on this page only (no response service): ${item.msg}`, 20);
    }
    item.acked = true;
    this.renderInstructions();
  }
}

new OperatorApp().start();
