// macroswarm notebook widget (anywidget ESM): shows the browser viewer's page in a sandboxed
// iframe, relays live bundles from the kernel to it, and mirrors its state into the model
// (ready, devices, frames, frame, playing, live, error). See macroswarm/viz/notebook/widget.py.
const STATE = ['ready', 'devices', 'frames', 'frame', 'playing', 'live', 'error'];

function render({ model, el }) {
  const view = Math.random().toString(36).slice(2);
  const frame = document.createElement('iframe');
  frame.setAttribute('sandbox', 'allow-scripts');
  frame.setAttribute('title', 'macroswarm viewer');
  frame.className = 'macroswarm-viewer';
  frame.style.width = '100%';
  frame.style.border = '1px solid #ddd';
  frame.style.height = `${model.get('height')}px`;
  el.appendChild(frame);

  const toPage = (m, transfer) => {
    if (frame.contentWindow) frame.contentWindow.postMessage({ msv: true, ...m }, '*', transfer || []);
  };

  const onWindow = (e) => {
    const m = e.data;
    if (e.source !== frame.contentWindow || !m || !m.msv) return;
    if (m.type === 'state') {
      let changed = false;
      for (const k of STATE) {
        if (k in m.state && model.get(k) !== m.state[k]) {
          model.set(k, m.state[k]);
          changed = true;
        }
        el.dataset[k] = String(m.state[k]);
      }
      if (changed) model.save_changes();
    } else if (m.type === 'connect' || m.type === 'disconnect') {
      model.send({ cmd: m.type, view });
    } else if (m.type === 'send') {
      model.send({ cmd: 'live', view, text: m.text });
    }
  };
  window.addEventListener('message', onWindow);

  const onCustom = (msg, buffers) => {
    if (msg.view && msg.view !== view) return;
    if (msg.kind === 'bundle' && buffers && buffers.length) {
      const b = buffers[0];
      const data = b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength);
      toPage({ type: 'data', data }, [data]);
    } else if (msg.kind === 'text') {
      toPage({ type: 'text', text: msg.text });
    } else if (msg.kind === 'control') {
      toPage({ type: 'control', cmd: msg.cmd, frame: msg.frame });
    }
  };
  model.on('msg:custom', onCustom);

  const load = () => {
    frame.srcdoc = model.get('page');
  };
  const resize = () => {
    frame.style.height = `${model.get('height')}px`;
  };
  model.on('change:page', load);
  model.on('change:height', resize);
  load();

  return () => {
    window.removeEventListener('message', onWindow);
    model.off('msg:custom', onCustom);
    model.off('change:page', load);
    model.off('change:height', resize);
    model.send({ cmd: 'disconnect', view });
  };
}

export default { render };
