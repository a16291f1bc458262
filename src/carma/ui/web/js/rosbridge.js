// A small rosbridge v2 client over a browser WebSocket (no roslibjs): subscribe with
// throttle_rate / queue_length, call services (promises), advertise and publish, auth
// (rosauth MAC when the page is a secure context, else the token itself), status messages.
// It reconnects with a growing delay and re-sends every subscription and the auth after a
// reconnect, so a page survives a restarted platform.

const SUBSCRIBE_DEFAULTS = { throttle_rate: 0, queue_length: 1 };

export class Rosbridge extends EventTarget {
  /** @param {string} url ws://host:port of the rosbridge server */
  constructor(url) {
    super();
    this.url = url;
    this.ws = null;
    this.connected = false;
    this.role = "observer";
    this.nextId = 1;
    this.subs = new Map();     // topic -> {type, options, callbacks:Set, id}
    this.calls = new Map();    // id -> {resolve, reject, timer, service}
    this.adverts = new Map();  // topic -> type
    this.token = null;
    this.retryMs = 500;
    this.closedByUser = false;
    this.received = 0;
  }

  connect() {
    this.closedByUser = false;
    const ws = new WebSocket(this.url);
    this.ws = ws;
    ws.onopen = () => {
      this.connected = true;
      this.retryMs = 500;
      this._send({ op: "set_level", level: "info" });
      for (const [topic, sub] of this.subs) this._sendSubscribe(topic, sub);
      this.adverts.clear();
      this._emit("connection", { connected: true });
      if (this.token) this.authenticate(this.token).catch((e) => this._emit("status", { level: "error", msg: String(e.message || e) }));
    };
    ws.onmessage = (event) => this._onFrame(event.data);
    ws.onclose = () => {
      const was = this.connected;
      this.connected = false;
      this.role = "observer";
      for (const [id, call] of this.calls) {
        clearTimeout(call.timer);
        call.reject(new Error(`${call.service}: connection closed`));
        this.calls.delete(id);
      }
      if (was) this._emit("connection", { connected: false });
      this._emit("role", { role: this.role });
      if (!this.closedByUser) {
        setTimeout(() => this.connect(), this.retryMs);
        this.retryMs = Math.min(this.retryMs * 2, 5000);
      }
    };
    ws.onerror = () => {};  // onclose follows and reconnects
  }

  close() {
    this.closedByUser = true;
    if (this.ws) this.ws.close();
  }

  _emit(name, detail) {
    this.dispatchEvent(new CustomEvent(name, { detail }));
  }

  _send(obj) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) {
      this.ws.send(JSON.stringify(obj));
      return true;
    }
    return false;
  }

  _id(prefix) {
    return `${prefix}:${this.nextId++}`;
  }

  _onFrame(text) {
    let frame;
    try {
      frame = JSON.parse(text);
    } catch (e) {
      this._emit("status", { level: "error", msg: `bad frame from the server: ${e}` });
      return;
    }
    this.received += 1;
    if (frame.op === "publish") {
      const sub = this.subs.get(frame.topic);
      if (!sub) return;
      for (const cb of sub.callbacks) {
        try {
          cb(frame.msg);
        } catch (e) {
          console.error(`callback of ${frame.topic}`, e);
        }
      }
    } else if (frame.op === "service_response") {
      const call = this.calls.get(frame.id);
      if (!call) return;
      this.calls.delete(frame.id);
      clearTimeout(call.timer);
      if (frame.result) call.resolve(frame.values);
      else call.reject(new Error(typeof frame.values === "string" ? frame.values : JSON.stringify(frame.values)));
    } else if (frame.op === "status") {
      const call = frame.id ? this.calls.get(frame.id) : null;
      if (call && call.isStatus) {  // an auth: answered by a status message with its id
        this.calls.delete(frame.id);
        clearTimeout(call.timer);
        if (frame.level === "info") call.resolve(frame.msg);
        else call.reject(new Error(frame.msg));
        return;
      }
      this._emit("status", { level: frame.level, msg: frame.msg, id: frame.id });
    }
  }

  // ---------------------------------------------------------------- topics
  /** Subscribe; returns a function that removes this callback (the last one unsubscribes). */
  subscribe(topic, type, callback, options = {}) {
    let sub = this.subs.get(topic);
    if (!sub) {
      sub = { type, options: { ...SUBSCRIBE_DEFAULTS, ...options }, callbacks: new Set(), id: this._id(`subscribe:${topic}`) };
      this.subs.set(topic, sub);
      this._sendSubscribe(topic, sub);
    }
    sub.callbacks.add(callback);
    return () => {
      sub.callbacks.delete(callback);
      if (sub.callbacks.size === 0 && this.subs.get(topic) === sub) {
        this.subs.delete(topic);
        this._send({ op: "unsubscribe", topic, id: sub.id });
      }
    };
  }

  _sendSubscribe(topic, sub) {
    this._send({ op: "subscribe", id: sub.id, topic, type: sub.type, ...sub.options });
  }

  /** Publish (advertising first); commands need the operator role. */
  publish(topic, type, msg) {
    if (this.adverts.get(topic) !== type) {
      this._send({ op: "advertise", id: this._id(`advertise:${topic}`), topic, type });
      this.adverts.set(topic, type);
    }
    return this._send({ op: "publish", id: this._id(`publish:${topic}`), topic, msg });
  }

  // ---------------------------------------------------------------- services
  /** Call a service; resolves with its values, rejects with the server's reason. */
  callService(service, args = {}, type = undefined, timeoutMs = 6000) {
    return new Promise((resolve, reject) => {
      const id = this._id(`call_service:${service}`);
      const frame = { op: "call_service", id, service, args };
      if (type) frame.type = type;
      if (!this._send(frame)) {
        reject(new Error(`${service}: not connected`));
        return;
      }
      const timer = setTimeout(() => {
        this.calls.delete(id);
        reject(new Error(`${service}: no answer in ${timeoutMs / 1000} s`));
      }, timeoutMs);
      this.calls.set(id, { resolve, reject, timer, service });
    });
  }

  // ---------------------------------------------------------------- auth
  /** Become the operator. Resolves with the server's text, rejects with its reason. */
  async authenticate(token) {
    const client = "carma-ui";
    const dest = location.host;
    const rand = Math.random().toString(36).slice(2);
    const t = Math.floor(Date.now() / 1000);
    const level = "operator";
    const end = t + 3600;
    let mac = token;  // the token itself: what the server accepts from a non-secure page
    if (window.isSecureContext && crypto.subtle) {
      const text = `${token}${client}${dest}${rand}${t}${level}${end}`;
      const digest = await crypto.subtle.digest("SHA-512", new TextEncoder().encode(text));
      mac = Array.from(new Uint8Array(digest)).map((b) => b.toString(16).padStart(2, "0")).join("");
    }
    const answer = await new Promise((resolve, reject) => {
      const id = this._id("auth");
      if (!this._send({ op: "auth", id, mac, client, dest, rand, t, level, end })) {
        reject(new Error("auth: not connected"));
        return;
      }
      const timer = setTimeout(() => {
        this.calls.delete(id);
        reject(new Error("auth: no answer in 5 s"));
      }, 5000);
      this.calls.set(id, { resolve, reject, timer, service: "auth", isStatus: true });
    });
    this.token = token;
    this.role = "operator";
    this._emit("role", { role: this.role });
    return answer;
  }

  forgetToken() {
    this.token = null;
  }
}

/** The bridge of the page's own server (same host and port, ws or wss). */
export function sameOriginBridgeUrl() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${location.host}`;
}
