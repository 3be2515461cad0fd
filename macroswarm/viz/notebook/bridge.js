// macroswarm notebook bridge: runs inside the viewer's page (an iframe of the widget), before
// the viewer's own script. It stands in for the page's WebSocket (live runs), carrying the
// bundles the kernel sends and the page's pause / resume through window.postMessage, and
// reports the page's state (window.msv) to the widget. The viewer's script is unchanged.
'use strict';
(() => {
  const up = window.parent;
  const post = (m) => up.postMessage(Object.assign({ msv: true }, m), '*');
  let socket = null;

  class BridgeSocket {
    constructor(url) {
      this.url = String(url);
      this.readyState = 0;
      this.binaryType = 'arraybuffer';
      this.onopen = null;
      this.onmessage = null;
      this.onclose = null;
      this.onerror = null;
      socket = this;
      setTimeout(() => {
        this.readyState = 1;
        if (this.onopen) this.onopen({});
        post({ type: 'connect' });
      }, 0);
    }

    send(text) {
      post({ type: 'send', text: String(text) });
    }

    close() {
      this.readyState = 3;
      post({ type: 'disconnect' });
    }
  }
  BridgeSocket.CONNECTING = 0;
  BridgeSocket.OPEN = 1;
  BridgeSocket.CLOSING = 2;
  BridgeSocket.CLOSED = 3;
  window.WebSocket = BridgeSocket;

  window.addEventListener('message', (e) => {
    const m = e.data;
    if (e.source !== up || !m || !m.msv) return;
    if (m.type === 'data' || m.type === 'text') {
      if (socket && socket.onmessage) socket.onmessage({ data: m.type === 'data' ? m.data : m.text });
    } else if (m.type === 'closed') {
      if (socket) socket.readyState = 3;
      if (socket && socket.onclose) socket.onclose({});
    } else if (m.type === 'control' && window.msv && window.msv.ready) {
      if (m.cmd === 'play') window.msv.play();
      else if (m.cmd === 'pause') window.msv.pause();
      else if (m.cmd === 'seek') window.msv.setFrame(m.frame);
    }
  });

  let last = '';
  setInterval(() => {
    const v = window.msv;
    if (!v) return;
    const ready = !!v.ready;
    const L = ready && v.live ? v.live() : null;
    const s = {
      ready,
      devices: ready ? v.devices() : 0,
      frames: ready ? v.frames() : 0,
      frame: ready ? v.frame() : 0,
      playing: ready ? v.playing() : false,
      live: L ? (L.done ? 'done' : L.paused ? 'paused' : 'running') : '',
      error: document.body.dataset.error || '',
    };
    const key = JSON.stringify(s);
    if (key !== last) {
      last = key;
      post({ type: 'state', state: s });
    }
  }, 150);
})();
