// The bird's-eye view of the whole world: road and lanes (from /scene.json), every vehicle
// of /sim/world_state coloured by kind and, for CARMA vehicles, guidance state; platoons
// (members linked, one colour per platoon), RSUs and signal states (/sim/signals).
// Pan with a drag (mouse or one finger), zoom with the wheel or a pinch; "fit" shows the
// whole road, "follow" keeps the selected vehicle in the middle.

const EARTH_RADIUS_M = 6378137.0;
const KIND_TRAFFIC = 0, KIND_HUMAN = 1, KIND_CARMA = 2;
export const STATE_COLOURS = {
  ENGAGED: "#22c55e", ACTIVE: "#f59e0b", DRIVERS_READY: "#38bdf8", STARTUP: "#a78bfa",
  INACTIVE: "#f97316", SHUTDOWN: "#ef4444", "": "#e5e7eb",
};
const TRAFFIC_COLOUR = "#6b7280";
const HUMAN_COLOUR = "#60a5fa";
const SIGNAL_COLOURS = { 1: "#374151", 3: "#ef4444", 6: "#22c55e", 8: "#facc15" };
const PLATOON_COLOURS = ["#f472b6", "#c084fc", "#2dd4bf", "#fb923c", "#a3e635", "#fde047"];

export class BirdsEye {
  constructor(canvas, { onPick } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.onPick = onPick;
    this.scene = null;
    this.world = null;
    this.signals = new Map();     // intersection id -> SimSignalState
    this.info = new Map();        // vehicle id -> {state, platoon_id, members}
    this.origin = null;           // [lat, lon] of the local frame
    this.view = { cx: 0, cy: 0, scale: 1 };  // metres at the centre, pixels per metre
    this.fitted = false;
    this.follow = null;
    this.selected = null;
    this.dirty = true;
    this.vehiclesDrawn = 0;       // read by the browser tests
    this.frames = 0;
    this.pointers = new Map();
    this.bindInput();
    const loop = () => {
      if (this.dirty) this.draw();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
    new ResizeObserver(() => { this.dirty = true; }).observe(canvas);
  }

  // ------------------------------------------------------------------ data
  setScene(scene) {
    this.scene = scene;
    if (scene && scene.origin) this.origin = scene.origin;
    this.fitted = false;
    this.dirty = true;
  }

  setWorld(m) {
    this.world = m;
    if (!this.origin && m.vehicles.length) this.origin = [m.vehicles[0].latitude_deg, m.vehicles[0].longitude_deg];
    this.dirty = true;
  }

  setSignals(m) {
    this.signals.set(m.intersection_id, m);
    this.dirty = true;
  }

  setInfo(id, patch) {
    this.info.set(id, { ...(this.info.get(id) || {}), ...patch });
    this.dirty = true;
  }

  xy(lat, lon) {
    const [lat0, lon0] = this.origin;
    const k = Math.PI / 180 * EARTH_RADIUS_M;
    return [(lon - lon0) * k * Math.cos(lat0 * Math.PI / 180), (lat - lat0) * k];
  }

  // ------------------------------------------------------------------ view
  toScreen(x, y) {
    const { cx, cy, scale } = this.view;
    return [this.w / 2 + (x - cx) * scale, this.h / 2 - (y - cy) * scale];
  }

  toWorld(px, py) {
    const { cx, cy, scale } = this.view;
    return [cx + (px - this.w / 2) / scale, cy - (py - this.h / 2) / scale];
  }

  fit() {
    const points = [];
    if (this.scene) for (const lane of this.scene.lanes) for (const p of [...lane.left, ...lane.right]) points.push(this.xy(p[0], p[1]));
    else if (this.world) for (const v of this.world.vehicles) points.push(this.xy(v.latitude_deg, v.longitude_deg));
    if (!points.length || !this.w) return false;
    const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
    const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    this.view.cx = (x0 + x1) / 2;
    this.view.cy = (y0 + y1) / 2;
    this.view.scale = Math.min(this.w / Math.max(20, (x1 - x0) * 1.05), this.h / Math.max(20, (y1 - y0) * 1.1));
    this.follow = null;
    this.fitted = true;
    this.dirty = true;
    return true;
  }

  zoomAt(px, py, factor) {
    const [wx, wy] = this.toWorld(px, py);
    this.view.scale = Math.max(0.005, Math.min(200, this.view.scale * factor));
    const [nx, ny] = this.toWorld(px, py);
    this.view.cx += wx - nx;
    this.view.cy += wy - ny;
    this.dirty = true;
  }

  bindInput() {
    const c = this.canvas;
    c.style.touchAction = "none";
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      this.zoomAt(e.clientX - r.left, e.clientY - r.top, Math.exp(-e.deltaY * 0.0015));
    }, { passive: false });
    c.addEventListener("pointerdown", (e) => {
      c.setPointerCapture(e.pointerId);
      this.pointers.set(e.pointerId, { x: e.clientX, y: e.clientY, x0: e.clientX, y0: e.clientY });
    });
    c.addEventListener("pointermove", (e) => {
      const p = this.pointers.get(e.pointerId);
      if (!p) return;
      if (this.pointers.size === 1) {
        this.view.cx -= (e.clientX - p.x) / this.view.scale;
        this.view.cy += (e.clientY - p.y) / this.view.scale;
        if (Math.hypot(e.clientX - p.x0, e.clientY - p.y0) > 4) this.follow = null;
      } else if (this.pointers.size === 2) {  // pinch: zoom by the change of the finger distance
        const [a, b] = [...this.pointers.values()];
        const other = a === p ? b : a;
        const before = Math.hypot(p.x - other.x, p.y - other.y);
        const after = Math.hypot(e.clientX - other.x, e.clientY - other.y);
        const r = c.getBoundingClientRect();
        if (before > 0) this.zoomAt((e.clientX + other.x) / 2 - r.left, (e.clientY + other.y) / 2 - r.top, after / before);
      }
      p.x = e.clientX;
      p.y = e.clientY;
      this.dirty = true;
    });
    const end = (e) => {
      const p = this.pointers.get(e.pointerId);
      this.pointers.delete(e.pointerId);
      if (p && Math.hypot(e.clientX - p.x0, e.clientY - p.y0) < 4 && e.type === "pointerup") this.pick(e);
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
  }

  pick(e) {
    if (!this.world || !this.onPick) return;
    const r = this.canvas.getBoundingClientRect();
    const px = e.clientX - r.left, py = e.clientY - r.top;
    let best = null, bestD = 14;
    this.world.vehicles.forEach((v, i) => {
      if (this.world.kinds[i] !== KIND_CARMA) return;
      const [sx, sy] = this.toScreen(...this.xy(v.latitude_deg, v.longitude_deg));
      const d = Math.hypot(sx - px, sy - py);
      if (d < bestD) { best = v.vehicle_id; bestD = d; }
    });
    if (best) this.onPick(best);
  }

  // ------------------------------------------------------------------ drawing
  draw() {
    this.dirty = false;
    const { canvas, ctx } = this;
    const ratio = window.devicePixelRatio || 1;
    this.w = canvas.clientWidth;
    this.h = canvas.clientHeight;
    if (canvas.width !== Math.round(this.w * ratio) || canvas.height !== Math.round(this.h * ratio)) {
      canvas.width = Math.round(this.w * ratio);
      canvas.height = Math.round(this.h * ratio);
    }
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.fillStyle = "#0b1220";
    ctx.fillRect(0, 0, this.w, this.h);
    if (!this.origin) {
      ctx.fillStyle = "#94a3b8";
      ctx.font = "14px system-ui, sans-serif";
      ctx.fillText("waiting for /sim/world_state…", 12, 24);
      return;
    }
    if (!this.fitted) this.fit();
    if (this.follow && this.world) {
      const v = this.world.vehicles.find((x) => x.vehicle_id === this.follow);
      if (v) [this.view.cx, this.view.cy] = this.xy(v.latitude_deg, v.longitude_deg);
    }
    this.drawRoad();
    this.drawSignals();
    this.drawRsus();
    this.drawVehicles();
    this.drawScale();
    this.frames += 1;
  }

  path(points) {
    const { ctx } = this;
    ctx.beginPath();
    points.forEach((p, i) => {
      const [x, y] = this.toScreen(...this.xy(p[0], p[1]));
      if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y);
    });
  }

  drawRoad() {
    const { ctx, scene } = this;
    if (!scene) return;
    for (const lane of scene.lanes) {  // asphalt
      this.path([...lane.right, ...lane.left.slice().reverse()]);
      ctx.closePath();
      ctx.fillStyle = lane.ramp ? "#273244" : "#1f2937";
      ctx.fill();
    }
    ctx.lineWidth = 1;
    for (const lane of scene.lanes) {
      ctx.strokeStyle = "#cbd5e1";
      ctx.setLineDash([]);
      this.path(lane.right);
      ctx.stroke();
      this.path(lane.left);
      ctx.stroke();
      if (this.view.scale > 0.6) {  // centre lines only when zoomed in far enough to matter
        ctx.strokeStyle = "#334155";
        ctx.setLineDash([4, 8]);
        this.path(lane.centre);
        ctx.stroke();
      }
    }
    ctx.setLineDash([]);
  }

  drawSignals() {
    const { ctx } = this;
    const lines = new Map();
    if (this.scene) for (const s of this.scene.signals) lines.set(`${s.intersection_id}:${s.group_id}`, s.stop_line);
    for (const m of this.signals.values()) {
      for (const g of m.groups) {
        const colour = SIGNAL_COLOURS[g.state] || "#9ca3af";
        const line = lines.get(`${m.intersection_id}:${g.group_id}`);
        ctx.strokeStyle = colour;
        ctx.fillStyle = colour;
        if (line) {
          ctx.lineWidth = Math.max(3, 0.8 * this.view.scale);
          this.path(line);
          ctx.stroke();
          ctx.lineWidth = 1;
        }
        const [x, y] = this.toScreen(...this.xy(g.stop_line_latitude_deg, g.stop_line_longitude_deg));
        ctx.beginPath();
        ctx.arc(x, y, line ? 3 : 6, 0, 2 * Math.PI);
        ctx.fill();
        if (this.view.scale > 0.3) {
          ctx.fillStyle = "#e5e7eb";
          ctx.font = "11px system-ui, sans-serif";
          ctx.fillText(`${m.name || m.intersection_id}/${g.group_id} ${g.time_to_change_s.toFixed(0)} s`, x + 8, y - 8);
        }
      }
    }
  }

  drawRsus() {
    const { ctx } = this;
    if (!this.scene) return;
    for (const r of this.scene.rsus) {
      const [x, y] = this.toScreen(...this.xy(r.latitude_deg, r.longitude_deg));
      ctx.fillStyle = "#a855f7";
      ctx.fillRect(x - 5, y - 5, 10, 10);
      ctx.strokeStyle = "#a855f7";
      ctx.beginPath();
      ctx.arc(x, y, 11, -0.8, 0.8);
      ctx.stroke();
      ctx.fillStyle = "#e9d5ff";
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(r.apps.length ? `${r.id} (${r.apps.join(", ")})` : r.id, x + 14, y + 4);
    }
  }

  colourOf(v, kind) {
    if (kind === KIND_TRAFFIC) return TRAFFIC_COLOUR;
    if (kind === KIND_HUMAN) return HUMAN_COLOUR;
    const info = this.info.get(v.vehicle_id);
    return STATE_COLOURS[info && info.state ? info.state : ""] || STATE_COLOURS[""];
  }

  drawVehicles() {
    const { ctx, world } = this;
    if (!world) return;
    const pos = new Map();
    let drawn = 0;
    const label = this.view.scale > 1.5;
    world.vehicles.forEach((v, i) => {
      const kind = world.kinds[i];
      const [x, y] = this.toScreen(...this.xy(v.latitude_deg, v.longitude_deg));
      pos.set(v.vehicle_id, [x, y]);
      if (x < -20 || y < -20 || x > this.w + 20 || y > this.h + 20) return;
      const yaw = (90 - v.heading_deg) * Math.PI / 180;  // heading clockwise from north -> screen angle
      const L = Math.max(v.length_m * this.view.scale, kind === KIND_CARMA ? 12 : 8);
      const W = Math.max(v.width_m * this.view.scale, kind === KIND_CARMA ? 6 : 5);
      ctx.save();
      ctx.translate(x, y);
      ctx.rotate(-yaw);
      ctx.fillStyle = this.colourOf(v, kind);
      ctx.fillRect(-L / 2, -W / 2, L, W);
      if (kind === KIND_CARMA) {
        ctx.strokeStyle = v.vehicle_id === this.selected ? "#ffffff" : "#0b1220";
        ctx.lineWidth = v.vehicle_id === this.selected ? 2 : 1;
        ctx.strokeRect(-L / 2, -W / 2, L, W);
        ctx.fillStyle = "#0b1220";
        ctx.fillRect(L / 2 - Math.min(3, L / 4), -W / 4, Math.min(3, L / 4), W / 2);  // the front
      }
      ctx.restore();
      drawn += 1;
      if (kind === KIND_CARMA && (label || v.vehicle_id === this.selected)) {
        ctx.fillStyle = "#f8fafc";
        ctx.font = "12px system-ui, sans-serif";
        ctx.fillText(`${v.vehicle_id} ${v.speed_mps.toFixed(1)} m/s`, x + 8, y - 8);
      }
    });
    // platoons: link the members in platoon order, one colour per platoon
    const platoons = new Map();
    for (const [id, info] of this.info) if (info.platoon_id && info.members && info.members.length > 1) platoons.set(info.platoon_id, info.members);
    let k = 0;
    this.platoonsDrawn = 0;
    for (const [pid, members] of platoons) {
      const pts = members.map((m) => pos.get(m)).filter(Boolean);
      if (pts.length < 2) continue;
      ctx.strokeStyle = PLATOON_COLOURS[k++ % PLATOON_COLOURS.length];
      ctx.lineWidth = 3;
      ctx.beginPath();
      pts.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
      ctx.stroke();
      const [x, y] = pts[0];
      ctx.fillStyle = ctx.strokeStyle;
      ctx.font = "11px system-ui, sans-serif";
      ctx.fillText(`platoon ${pid.slice(0, 6)} (${members.length})`, x + 8, y + 16);
      this.platoonsDrawn += 1;
    }
    ctx.lineWidth = 1;
    this.vehiclesDrawn = drawn;
  }

  drawScale() {
    const { ctx } = this;
    const target = 120 / this.view.scale;
    const nice = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000].find((d) => d >= target) || 10000;
    const px = nice * this.view.scale;
    ctx.fillStyle = "#e5e7eb";
    ctx.fillRect(12, this.h - 14, px, 3);
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillText(nice >= 1000 ? `${nice / 1000} km` : `${nice} m`, 12, this.h - 20);
  }
}
