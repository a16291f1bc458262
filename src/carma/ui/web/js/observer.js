// The observer page: the shared views (app.js), read-only, plus the bird's-eye view of the
// whole world.  It never loads the command controls (operator.js): the page has none, and
// its connection never authenticates, so the server would refuse commands anyway.

import { App, TYPES, $, bytesOf } from "./app.js";
import { BirdsEye } from "./birdseye.js";

const KIND_CARMA = 2;

class ObserverApp extends App {
  constructor() {
    super("observer");
    this.carmaIds = [];
    this.followed = new Set();  // CARMA vehicles whose guidance state and platoon the map shows
    this.worldMessages = 0;
  }

  async start() {
    this.birdseye = new BirdsEye($("#world-canvas"), { onPick: (id) => this.selectVehicle(id) });
    $("#fit").addEventListener("click", () => this.birdseye.fit());
    $("#follow").addEventListener("change", (e) => {
      this.birdseye.follow = e.target.checked ? this.vehicle : null;
      if (e.target.checked && this.birdseye.view.scale < 2) this.birdseye.view.scale = 3;
      this.birdseye.dirty = true;
    });
    await super.start();
    this.loadScene();
    this.ros.subscribe("/sim/world_state", TYPES.SimWorldState, (m) => this.onWorld(m), { queue_length: 1 });
    this.ros.subscribe("/sim/signals", TYPES.SimSignalState, (m) => this.birdseye.setSignals(m), { queue_length: 16 });
  }

  async loadScene() {
    if (!this.config.scene) {
      $("#scene-note").textContent = "no road description for this run: vehicles only";
      return;
    }
    try {
      const response = await fetch("scene.json", { cache: "no-store" });
      const scene = await response.json();
      this.birdseye.setScene(scene);
      $("#scene-note").textContent = `${scene.road}: ${scene.lanes.length} lanes, ${(scene.length_m / 1000).toFixed(2)} km` +
        (scene.rsus.length ? `, ${scene.rsus.length} RSU` : "") + (scene.signals.length ? `, ${scene.signals.length} signal groups` : "");
    } catch (e) {
      $("#scene-note").textContent = `scene unavailable: ${e.message}`;
    }
  }

  onWorld(m) {
    this.worldMessages += 1;
    m.kinds = bytesOf(m.kinds);
    this.birdseye.setWorld(m);
    const ids = m.vehicles.filter((_, i) => m.kinds[i] === KIND_CARMA).map((v) => v.vehicle_id);
    this.carmaIds = ids;
    for (const id of ids) {
      if (this.followed.has(id)) continue;
      this.followed.add(id);
      this.ros.subscribe(`/${id}/guidance/state`, TYPES.GuidanceState, (s) => this.birdseye.setInfo(id, { state: s.state_name }), { queue_length: 5 });
      this.ros.subscribe(`/${id}/guidance/platooning/info`, TYPES.PlatooningInfo,
        (p) => this.birdseye.setInfo(id, { platoon_id: p.platoon_id, members: p.members }), { throttle_rate: 500 });
    }
    const counts = [0, 0, 0];
    for (const k of m.kinds) counts[k] = (counts[k] || 0) + 1;
    $("#world-text").textContent = `${m.vehicles.length} vehicles: ${counts[2]} CARMA, ${counts[1]} human-driven, ${counts[0]} traffic; ` +
      `collisions ${m.collisions}; step ${m.step}`;
    if (!this.vehicle && ids.length) this.refreshVehicles();
  }

  worldCarmaIds() {
    return this.carmaIds;
  }

  onVehicleSelected(id) {
    this.birdseye.selected = id;
    if ($("#follow").checked) this.birdseye.follow = id;
    this.birdseye.dirty = true;
  }
}

new ObserverApp().start();
