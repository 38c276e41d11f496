// The page of `mcdf view`: mcdf.js (inlined before this) plus pan/zoom and controls.
// At load, before any input, it draws the file fitted to the canvas over the configured
// background; the controls appear when the pointer moves or a key is pressed.

const config = JSON.parse(document.getElementById("mcdf-config").textContent);
const canvas = document.getElementById("mcdf-canvas");
let cw = 1, ch = 1, touched = false;
function size() {  // the canvas: the given size, or the window's (headless browsers resize it after load)
  cw = config.width || window.innerWidth; ch = config.height || window.innerHeight;
  canvas.width = cw; canvas.height = ch;
  canvas.style.width = cw + "px"; canvas.style.height = ch + "px";
}
size();
document.body.style.background = "repeating-conic-gradient(#ccc 0 25%, #fff 0 50%) 0 0 / 16px 16px";
const gl = canvas.getContext("webgl2", { premultipliedAlpha: false, antialias: false, preserveDrawingBuffer: true });

const bytesOf = (uri) => Uint8Array.from(atob(uri.slice(uri.indexOf(",") + 1)), (c) => c.charCodeAt(0));
const hex = (c) => "#" + c.slice(0, 3).map((v) => v.toString(16).padStart(2, "0")).join("");
const rgba = (h, a = 255) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)).concat([a]);
const unit = (c) => c.map((v) => v / 255);

const state = {
  frame: null, cutoff: null, outline: null, shadow: null, corners: config.corners !== false,
  background: config.background, view: null,
};

function sourceSize(sprite) {
  const f = state.frame ? sprite.frame(state.frame) : null;
  const s = sprite.sidecar;
  if (f) return f.source_width ? [f.source_width, f.source_height] : [f.width, f.height];
  return s.source_size[0] ? s.source_size : [s.width, s.height];
}

function fit(sprite) {
  const [sw, sh] = sourceSize(sprite);
  const scale = Math.min(cw / sw, ch / sh);
  const w = Math.max(1, Math.min(cw, Math.round(sw * scale))), h = Math.max(1, Math.min(ch, Math.round(sh * scale)));
  state.view = { left: Math.floor((cw - w) / 2), top: Math.floor((ch - h) / 2), w, h };
}

function draw(sprite) {
  const v = state.view;
  sprite.draw({
    x: 0, y: 0, width: cw, height: ch, frame: state.frame, cutoff: state.cutoff,
    outlineColour: state.outline, shadow: state.shadow, corners: state.corners,
    background: state.background ? unit(state.background) : null,
    uvRect: [-v.left / v.w, -v.top / v.h, cw / v.w, ch / v.h],
  });
}

function controls(sprite) {
  const panel = document.getElementById("panel");
  const redraw = () => draw(sprite);
  const add = (html) => { const d = document.createElement("div"); d.innerHTML = html; panel.appendChild(d); return d; };
  const cut = sprite.sidecar.uniforms.mcdf_cutoff;
  if (sprite.frames.length) {
    add(`<label>frame <select id="v-frame"><option value="">(the whole sheet)</option>${
      sprite.frames.map((f) => `<option>${f.name.replace(/[<&"]/g, (c) => `&#${c.charCodeAt(0)};`)}</option>`).join("")}</select></label>`);
  }
  add(`<label>cutoff <input id="v-cutoff" type="range" min="0" max="1" step="0.005" value="${cut}"> <span id="v-cutoff-text">${cut.toFixed(3)}</span></label>
${sprite.hasCorners ? `<label title="the file's corner channels (cRNR, sCRN): corners of regions and strokes drawn sharp"><input id="v-corners" type="checkbox"${state.corners ? " checked" : ""}> sharp corners</label>` : ""}
<label><input id="v-outline-on" type="checkbox"> outline colour <input id="v-outline" type="color" value="#c00000"></label>
<label><input id="v-shadow-on" type="checkbox"> shadow / glow dx <input id="v-dx" type="number" value="2" step="0.5">
dy <input id="v-dy" type="number" value="2" step="0.5"> softness <input id="v-soft" type="number" value="1.5" step="0.5" min="0">
<input id="v-shadow" type="color" value="#000000"> alpha <input id="v-shadow-a" type="range" min="0" max="255" value="128"></label>
<label>background <select id="v-bg"><option value="start">as given</option><option value="transparent">transparent</option>
<option value="#ffffff">white</option><option value="#000000">black</option><option value="custom">colour:</option></select>
<input id="v-bg-colour" type="color" value="#3070c0"></label>
<div>palette (click a colour to swap it):</div><div id="lut">${
    sprite.lut.map((c, i) => `<span title="LUT ${i}: ${hex(c)}, alpha ${c[3]}"><input type="color" data-i="${i}" value="${hex(c)}"></span>`).join("")
  }</div><button id="v-reset" type="button">reset view and palette</button> <small>drag: pan, wheel: zoom</small>`);
  const $ = (id) => document.getElementById(id);
  const frame = $("v-frame");
  if (frame) frame.oninput = () => { state.frame = frame.value || null; state.cutoff = null; fit(sprite);
    $("v-cutoff").value = state.frame ? sprite.frame(state.frame).cutoff : cut; $("v-cutoff-text").textContent = (+$("v-cutoff").value).toFixed(3); redraw(); };
  $("v-cutoff").oninput = (e) => { state.cutoff = +e.target.value; $("v-cutoff-text").textContent = state.cutoff.toFixed(3); redraw(); };
  if ($("v-corners")) $("v-corners").oninput = (e) => { state.corners = e.target.checked; redraw(); };
  const outline = () => { state.outline = $("v-outline-on").checked ? unit(rgba($("v-outline").value)) : null; redraw(); };
  $("v-outline-on").oninput = outline; $("v-outline").oninput = outline;
  const shadow = () => {
    state.shadow = $("v-shadow-on").checked
      ? [+$("v-dx").value, +$("v-dy").value, +$("v-soft").value, unit(rgba($("v-shadow").value, +$("v-shadow-a").value))] : null;
    redraw();
  };
  for (const id of ["v-shadow-on", "v-dx", "v-dy", "v-soft", "v-shadow", "v-shadow-a"]) $(id).oninput = shadow;
  const background = () => {
    const v = $("v-bg").value;
    state.background = v === "start" ? config.background : v === "transparent" ? null
      : rgba(v === "custom" ? $("v-bg-colour").value : v);
    redraw();
  };
  $("v-bg").oninput = background; $("v-bg-colour").oninput = () => { $("v-bg").value = "custom"; background(); };
  panel.querySelectorAll("#lut input").forEach((input) => {
    input.oninput = () => {
      const i = +input.dataset.i;
      sprite.setPalette({ ...sprite.palette, [i]: rgba(input.value, sprite.lut[i][3]) });
      redraw();
    };
  });
  $("v-reset").onclick = () => { sprite.setPalette({}); fit(sprite); redraw();
    panel.querySelectorAll("#lut input").forEach((input) => { input.value = hex(sprite.lut[+input.dataset.i]); }); };
}

function interact(sprite) {
  const panel = document.getElementById("panel");
  const show = () => { panel.style.display = "block"; };
  window.addEventListener("pointermove", show, { once: true });
  window.addEventListener("keydown", show, { once: true });
  let drag = null;
  for (const kind of ["pointerdown", "wheel"]) canvas.addEventListener(kind, () => { touched = true; });
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    state.view.left += e.clientX - drag[0]; state.view.top += e.clientY - drag[1];
    drag = [e.clientX, e.clientY];
    draw(sprite);
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const k = Math.exp(-e.deltaY * 0.0015), v = state.view;
    v.left = e.offsetX - (e.offsetX - v.left) * k; v.top = e.offsetY - (e.offsetY - v.top) * k;
    v.w *= k; v.h *= k;
    draw(sprite);
  }, { passive: false });
  canvas.addEventListener("dblclick", () => { fit(sprite); draw(sprite); });
}

(async () => {
  if (!gl) { document.body.textContent = "mcdf view needs WebGL2"; return; }
  const sprite = await load(gl, config.sidecar, (name) => bytesOf(config.files[name]));
  fit(sprite);
  draw(sprite);
  document.title += sprite.hasCorners && state.corners ? " (drawn, corners)" : " (drawn)";
  window.addEventListener("resize", () => {
    if (config.width && config.height) return;
    const [oldW, oldH] = [cw, ch];
    size();
    if (touched) { state.view.left += (cw - oldW) / 2; state.view.top += (ch - oldH) / 2; } else fit(sprite);
    draw(sprite);
  });
  controls(sprite);
  interact(sprite);
})().catch((error) => { document.body.textContent = "mcdf view: " + error.message; });
