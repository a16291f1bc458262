// The plan view: the host, its neighbours and the planned trajectory in route space
// (downtrack to the right, lanes from the right edge upwards), from route_state,
// roadway_obstacles and guidance/plan.  Drawn on a canvas at most every animation frame.

const BEHIND_M = 40;
const AHEAD_M = 260;
const PLANNER_COLOURS = ["#38bdf8", "#f59e0b", "#a78bfa", "#34d399", "#f472b6", "#facc15", "#fb7185"];

export class PlanView {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.route = null;
    this.obstacles = null;
    this.plan = null;
    this.offset = null;  // lateral offset: crosstrack + offset = metres above the right edge of lane 0
    this.planners = new Map();
    this.dirty = true;
    const loop = () => {
      if (this.dirty) this.draw();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
    new ResizeObserver(() => { this.dirty = true; }).observe(canvas);
  }

  setRouteState(m) {
    this.route = m;
    if (m.lane_index >= 0 && m.lane_width_m > 0) {
      const estimate = (m.lane_index + 0.5) * m.lane_width_m - m.crosstrack_m;
      if (this.offset === null || Math.abs(estimate - this.offset) > m.lane_width_m / 2) this.offset = estimate;
    }
    this.dirty = true;
  }

  setObstacles(m) { this.obstacles = m; this.dirty = true; }
  setPlan(m) { this.plan = m; this.dirty = true; }

  colour(planner) {
    if (!this.planners.has(planner)) this.planners.set(planner, PLANNER_COLOURS[this.planners.size % PLANNER_COLOURS.length]);
    return this.planners.get(planner);
  }

  draw() {
    this.dirty = false;
    const { canvas, ctx } = this;
    const ratio = window.devicePixelRatio || 1;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * ratio) || canvas.height !== Math.round(h * ratio)) {
      canvas.width = Math.round(w * ratio);
      canvas.height = Math.round(h * ratio);
    }
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.fillStyle = "#0f172a";
    ctx.fillRect(0, 0, w, h);
    const r = this.route;
    if (!r || !r.route_name || r.lane_count === 0) {
      ctx.fillStyle = "#94a3b8";
      ctx.font = "14px system-ui, sans-serif";
      ctx.fillText("no route selected: the plan view shows route space once a route is active", 12, 24);
      return;
    }
    const laneW = r.lane_width_m || 3.7;
    const lanes = Math.max(1, r.lane_count);
    const host = r.downtrack_m;
    const top = 34, bottom = h - 22;
    const xOf = (s) => ((s - host + BEHIND_M) / (BEHIND_M + AHEAD_M)) * w;
    const yOf = (lat) => bottom - (lat / (lanes * laneW)) * (bottom - top);  // lat: metres above lane 0's right edge
    const offset = this.offset ?? laneW / 2 - r.crosstrack_m;
    // lanes
    ctx.fillStyle = "#1e293b";
    ctx.fillRect(0, yOf(lanes * laneW), w, yOf(0) - yOf(lanes * laneW));
    ctx.strokeStyle = "#e2e8f0";
    ctx.lineWidth = 1;
    for (let k = 0; k <= lanes; k++) {
      ctx.setLineDash(k === 0 || k === lanes ? [] : [10, 10]);
      ctx.beginPath();
      ctx.moveTo(0, yOf(k * laneW));
      ctx.lineTo(w, yOf(k * laneW));
      ctx.stroke();
    }
    ctx.setLineDash([]);
    // distance ticks
    ctx.fillStyle = "#94a3b8";
    ctx.font = "11px system-ui, sans-serif";
    for (let d = 0; d <= AHEAD_M; d += 50) {
      const x = xOf(host + d);
      ctx.fillRect(x, bottom + 2, 1, 5);
      ctx.fillText(`${d} m`, x + 2, bottom + 16);
    }
    if (r.route_length_m > 0 && r.route_length_m - host < AHEAD_M) {
      const x = xOf(r.route_length_m);
      ctx.fillStyle = "#f87171";
      ctx.fillRect(x - 1, top, 3, bottom - top);
      ctx.fillText("route end", x + 4, top + 12);
    }
    // the plan: lateral path per maneuver, speed labels per longitudinal one
    const p = this.plan;
    if (p) {
      let laneAt = r.lane_index >= 0 ? r.lane_index : 0;
      const lateral = p.maneuvers.filter((m) => m.dimension !== 0 && m.start_lane >= 0);
      ctx.lineWidth = 4;
      for (const m of lateral) {
        ctx.strokeStyle = this.colour(m.planner);
        ctx.beginPath();
        const y0 = yOf((m.start_lane + 0.5) * laneW), y1 = yOf((m.end_lane + 0.5) * laneW);
        ctx.moveTo(xOf(m.start_dist_m), y0);
        if (m.start_lane === m.end_lane) ctx.lineTo(xOf(m.end_dist_m), y1);
        else ctx.bezierCurveTo(xOf((m.start_dist_m + m.end_dist_m) / 2), y0, xOf((m.start_dist_m + m.end_dist_m) / 2), y1, xOf(m.end_dist_m), y1);
        ctx.stroke();
        laneAt = m.end_lane;
      }
      if (!lateral.length) {  // a longitudinal-only plan keeps the lane
        ctx.strokeStyle = "#64748b";
        ctx.beginPath();
        ctx.moveTo(xOf(p.start_dist_m), yOf((laneAt + 0.5) * laneW));
        ctx.lineTo(xOf(p.end_dist_m), yOf((laneAt + 0.5) * laneW));
        ctx.stroke();
      }
      ctx.lineWidth = 1;
      ctx.font = "11px system-ui, sans-serif";
      for (const m of p.maneuvers.filter((x) => x.dimension !== 1)) {
        const x0 = Math.max(0, xOf(m.start_dist_m)), x1 = Math.min(w, xOf(m.end_dist_m));
        if (x1 <= 0 || x0 >= w) continue;
        ctx.fillStyle = this.colour(m.planner);
        ctx.fillRect(x0, 6, Math.max(1, x1 - x0 - 2), 6);
        const speed = Number.isFinite(m.end_speed_mps) ? ` → ${m.end_speed_mps.toFixed(1)} m/s` : "";
        ctx.fillStyle = "#e2e8f0";
        if (x1 - x0 > 80) ctx.fillText(`${m.kind}${speed}`, x0 + 2, 26);
      }
      // planner legend
      let lx = w - 8;
      ctx.textAlign = "right";
      for (const [name, colour] of [...this.planners].reverse()) {
        if (!p.maneuvers.some((m) => m.planner === name)) continue;
        ctx.fillStyle = colour;
        ctx.fillText(name, lx, top + 14);
        lx -= ctx.measureText(name).width + 12;
      }
      ctx.textAlign = "left";
    }
    // neighbours
    const o = this.obstacles;
    const box = (s, lat, length, width, fill, label) => {
      const x0 = xOf(s - length / 2), x1 = xOf(s + length / 2);
      const y0 = yOf(lat + width / 2), y1 = yOf(lat - width / 2);
      ctx.fillStyle = fill;
      ctx.fillRect(x0, y0, Math.max(3, x1 - x0), Math.max(3, y1 - y0));
      if (label) {
        ctx.fillStyle = "#e2e8f0";
        ctx.fillText(label, x0, y0 - 3);
      }
    };
    let drawn = 0;
    if (o && o.host_valid) {
      for (const ob of o.obstacles) {
        if (ob.downtrack_m < host - BEHIND_M - 10 || ob.downtrack_m > host + AHEAD_M + 10) continue;
        const label = Number.isFinite(ob.gap_m) && ob.gap_m > 0 && ob.relative_downtrack_m > 0 ? `${ob.gap_m.toFixed(0)} m, ${ob.speed_mps.toFixed(1)} m/s` : "";
        box(ob.downtrack_m, ob.crosstrack_m + offset, ob.length_m || 4.5, ob.width_m || 1.8, ob.connected ? "#2dd4bf" : "#94a3b8", label);
        drawn += 1;
      }
    }
    this.neighboursDrawn = drawn;
    // the host, where the route places it
    const length = o && o.host_length_m > 0 ? o.host_length_m : 4.8;
    box(host, r.crosstrack_m + offset, length, 1.9, "#3b82f6", "host");
  }
}
