// The websocket channel to one document (protocol: docs/protocol.md). The token travels in the
// first message, never in the URL. On a dropped connection it reconnects with its last seq, so
// the hub sends exactly what was missed; the base geometry is kept and announced as have_base.

export class Channel {
  constructor({ docId, token, name, colour, onMessage, onStatus, onRefused }) {
    this.docId = docId;
    this.token = token;
    this.name = name;
    this.colour = colour;
    this.onMessage = onMessage;
    this.onStatus = onStatus || (() => {});
    this.onRefused = onRefused || (() => {});
    this.lastSeq = null; // set by the app as it applies events
    this.baseId = null;
    this.ws = null;
    this.closedForGood = false;
    this.retry = 0;
  }

  url() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${location.host}/ws/${this.docId}`;
  }

  open() {
    const ws = new WebSocket(this.url());
    this.ws = ws;
    this.onStatus("connecting");
    ws.onopen = () => {
      const hello = { type: "hello", token: this.token, name: this.name };
      if (this.colour) hello.colour = this.colour;
      if (this.lastSeq !== null) hello.last_seq = this.lastSeq;
      if (this.baseId) hello.have_base = this.baseId;
      ws.send(JSON.stringify(hello));
    };
    ws.onmessage = (e) => {
      const msg = JSON.parse(e.data);
      if (msg.type === "welcome") {
        this.retry = 0;
        this.onStatus("live");
      }
      this.onMessage(msg);
    };
    ws.onclose = (e) => {
      if (this.ws !== ws) return;
      const refused = e.code === 4401 || e.code === 4404 || e.code === 4409;
      if (refused || this.closedForGood) {
        this.onStatus(refused ? "refused" : "closed");
        if (refused) this.onRefused(e.code, e.reason);
        return;
      }
      this.onStatus("reconnecting");
      const wait = Math.min(5000, 200 * 2 ** this.retry++);
      setTimeout(() => this.open(), wait);
    };
  }

  // Messages while disconnected are dropped: the app resends its unanswered intents after
  // the next welcome (safe: the hub stores an event id once).
  send(msg) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(msg));
  }

  close() {
    this.closedForGood = true;
    if (this.ws) this.ws.close();
  }
}
