// lightgap scene viewer: plain JavaScript on a canvas, no network, works from file://.
// Layers arrive in data/STEM.js, loaded by a script tag (which works under file://): little-endian arrays,
// their bytes grouped by position within a value, zlib-compressed, base64 (compare.report.pictures.CODEC).
// Display model (as compare.metrics.DisplayModel): x = 2^EV · L → tone mapper → sRGB OETF → 8 bit.
(function () {
  "use strict";
  var META = JSON.parse(document.getElementById("lg-meta").textContent);
  var MAGMA = META.colourmaps.magma, RDBU = META.colourmaps.rdbu, PALETTE = META.palette;
  var W709 = [0.2126, 0.7152, 0.0722];
  var $ = function (id) { return document.getElementById(id); };
  var canvas = $("canvas"), ctx = canvas.getContext("2d", {willReadFrequently: true});  // pixels are computed on the CPU anyway
  var state = {
    point: null, data: null, layers: {}, a: null, b: null, mode: "single", wipe: 0.5,
    exposure: 0, tonemap: "aces", zoom: 1, showB: false, pinned: null, timer: null, last: null
  };

  // ------------------------------------------------------------------ decoding

  function bytesOf(b64) {
    var s = atob(b64), n = s.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  function halfToFloat(h) {
    var s = (h & 0x8000) ? -1 : 1, e = (h >> 10) & 0x1f, f = h & 0x3ff;
    if (e === 0) return s * Math.pow(2, -14) * (f / 1024);
    if (e === 31) return f ? NaN : s * Infinity;
    return s * Math.pow(2, e - 15) * (1 + f / 1024);
  }
  var SIZES = {f32: 4, f16: 2, u32: 4};
  // Payloads: the values' bytes grouped by position within a value, zlib-compressed, base64 (pictures.CODEC).
  function inflate(bytes) {  // → Promise of the zlib stream's bytes (the browser's own decompressor)
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Response(stream).arrayBuffer().then(function (b) { return new Uint8Array(b); });
  }
  function unshuffle(planes, size) {
    var n = planes.length / size, out = new Uint8Array(planes.length);
    for (var k = 0; k < size; k++) {
      var base = k * n;
      for (var i = 0; i < n; i++) out[i * size + k] = planes[base + i];
    }
    return out;
  }
  function typed(dtype, bytes) {
    if (dtype === "f32") return new Float32Array(bytes.buffer);
    if (dtype === "u32") return new Uint32Array(bytes.buffer);
    var h = new Uint16Array(bytes.buffer), out = new Float32Array(h.length);
    for (var i = 0; i < h.length; i++) out[i] = halfToFloat(h[i]);
    return out;
  }
  function decode(layer) {  // → Promise of the layer's values
    var bytes = bytesOf(layer.data);
    if (layer.codec !== "shuffle+deflate") return Promise.resolve(typed(layer.dtype, bytes));
    return inflate(bytes).then(function (planes) { return typed(layer.dtype, unshuffle(planes, SIZES[layer.dtype])); });
  }

  // ------------------------------------------------------------------ display

  function srgb(v) {  // IEC 61966-2-1 transfer function, display-linear [0, 1] → encoded [0, 1]
    v = v <= 0 ? 0 : (v >= 1 ? 1 : v);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
  }
  function tone(x, op) {
    if (!(x > 0)) return 0;
    if (op === "clip") return x > 1 ? 1 : x;
    if (op === "reinhard") return x / (1 + x);
    x = 0.6 * x;  // ACES, Narkowicz's fit on 0.6·x, clamped to [0, 1]
    var y = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    return y > 1 ? 1 : (y < 0 ? 0 : y);
  }
  function lut(table, t) {
    var i = Math.round((t < 0 ? 0 : (t > 1 ? 1 : t)) * 255);
    return table[i];
  }
  function lum(arr, i) { return W709[0] * arr[3 * i] + W709[1] * arr[3 * i + 1] + W709[2] * arr[3 * i + 2]; }
  function value(layer, i) { return layer.channels === 3 ? lum(layer.values, i) : layer.values[i]; }

  function percentile(values, q) {
    var v = [];
    for (var i = 0; i < values.length; i++) if (isFinite(values[i]) && values[i] > 0) v.push(values[i]);
    if (!v.length) return 1;
    v.sort(function (x, y) { return x - y; });
    return v[Math.min(v.length - 1, Math.floor(q * (v.length - 1)))];
  }

  function gain() { return Math.pow(2, state.exposure); }

  // one pixel of a layer as the viewer shows it by default → [r, g, b] in 0..255
  function shade(layer, i, out) {
    var d = state.data.display, k = layer.kind, v = layer.values, c;
    if (k === "radiance") {
      var g = gain();
      out[0] = Math.round(255 * srgb(tone(g * v[3 * i], state.tonemap)));
      out[1] = Math.round(255 * srgb(tone(g * v[3 * i + 1], state.tonemap)));
      out[2] = Math.round(255 * srgb(tone(g * v[3 * i + 2], state.tonemap)));
      return;
    }
    if (k === "id") {
      var id = v[i];
      c = PALETTE[id === 0 ? 0 : 1 + (id - 1) % (PALETTE.length - 1)];
    } else if (k === "normal") {
      c = [255 * (0.5 + 0.5 * v[3 * i]), 255 * (0.5 + 0.5 * v[3 * i + 1]), 255 * (0.5 + 0.5 * v[3 * i + 2])];
      c = c.map(function (x) { return Math.round(Math.max(0, Math.min(255, x))); });
    } else if (k === "depth") {
      var r = d.depth_range || [0, 1], z = v[i];
      c = z > 0 ? lut(MAGMA, (z - r[0]) / ((r[1] - r[0]) || 1)) : [0, 0, 0];
    } else if (k === "signed") {
      c = lut(RDBU, 0.5 + 0.5 * value(layer, i) * gain() / d.signed_limit);
    } else if (k === "metric") {  // a metric's own scale: no exposure
      var sr = layer.shown_range;
      c = lut(MAGMA, (v[i] - sr[0]) / (sr[1] - sr[0]));
    } else if (k === "significance") {
      c = lut(RDBU, 0.5 + 0.5 * v[i]);
    } else {
      c = lut(MAGMA, value(layer, i) * gain() / d.error_max);
    }
    out[0] = c[0]; out[1] = c[1]; out[2] = c[2];
  }

  function falseColour(layer, i, out, range) {  // luminance of A, magma, log scale
    var y = value(layer, i) * gain(), t = 0;
    if (y > 0) t = (Math.log(y) - Math.log(range[0])) / (Math.log(range[1]) - Math.log(range[0]) || 1);
    var c = lut(MAGMA, t);
    out[0] = c[0]; out[1] = c[1]; out[2] = c[2];
  }

  function difference(a, b, i, out, limit) {  // signed luminance A − B, blue–white–red
    var c = lut(RDBU, 0.5 + 0.5 * (value(a, i) - value(b, i)) * gain() / limit);
    out[0] = c[0]; out[1] = c[1]; out[2] = c[2];
  }

  function rangeOf(layer) {
    if (!layer.range) {
      var n = state.data.width * state.data.height, ys = new Float64Array(n);
      for (var i = 0; i < n; i++) ys[i] = value(layer, i);
      var hi = percentile(ys, 0.99), lo = percentile(ys, 0.01);
      layer.range = [Math.max(lo, hi * 1e-4), hi > 0 ? hi : 1];
    }
    return layer.range;
  }
  function diffLimit(a, b) {
    var key = a.name + "|" + b.name;
    state.diffLimits = state.diffLimits || {};
    if (!(key in state.diffLimits)) {
      var n = state.data.width * state.data.height, ys = new Float64Array(n);
      for (var i = 0; i < n; i++) ys[i] = Math.abs(value(a, i) - value(b, i));
      state.diffLimits[key] = percentile(ys, 0.99);
    }
    return state.diffLimits[key];
  }

  function displayModelText() {
    var tm = {aces: "ACES (Narkowicz 2016 fit on 0.6·x, clamped)", reinhard: "Reinhard x/(1+x)", clip: "clip to [0, 1]"}[state.tonemap];
    var ev = (state.exposure >= 0 ? "+" : "") + state.exposure.toFixed(1);
    var d = state.data ? state.data.display : {};
    var parts = ["Display model: radiance × 2^(" + ev + " EV) → " + tm + " → sRGB (IEC 61966-2-1) → 8 bit."];
    if (state.mode === "false") parts.push("False colour: Rec. 709 luminance of A × 2^EV, magma, log scale.");
    else if (state.mode === "diff") parts.push("Difference: Rec. 709 luminance of A − B × 2^EV, blue (−) – white – red (+), ±99th percentile of |A − B|.");
    else parts.push("Gap layers: luminance × 2^EV, blue–white–red, ±" + fmt(d.signed_limit) + "; errors: magma 0…" + fmt(d.error_max) + ".");
    return parts.join(" ");
  }

  // ------------------------------------------------------------------ colour bar

  function colourBar() {
    var bar = $("colourbar");
    while (bar.firstChild) bar.removeChild(bar.firstChild);
    var A = state.layers[state.a], B = state.layers[state.b] || A, d = state.data.display, g = gain();
    var table = null, lo = 0, hi = 0, what = "";
    if (state.mode === "false") { var r = rangeOf(A); table = MAGMA; lo = r[0] / g; hi = r[1] / g; what = "luminance of " + A.name + " (log)"; }
    else if (state.mode === "diff") { var l = diffLimit(A, B) || 1; table = RDBU; lo = -l / g; hi = l / g; what = "luminance of " + A.name + " − " + B.name; }
    else if (A.kind === "signed") { table = RDBU; lo = -d.signed_limit / g; hi = d.signed_limit / g; what = "luminance of " + A.name; }
    else if (A.kind === "error") { table = MAGMA; lo = 0; hi = d.error_max / g; what = "luminance of " + A.name; }
    else if (A.kind === "metric") { table = MAGMA; lo = A.shown_range[0]; hi = A.shown_range[1]; what = A.name.slice(4) + " per pixel (not exposed)"; }
    else if (A.kind === "significance") { table = RDBU; lo = -1; hi = 1; what = A.name.slice(13) + " beyond the noise: −1 significantly negative, +1 positive (Benjamini–Hochberg)"; }
    else if (A.kind === "depth") { table = MAGMA; lo = (d.depth_range || [0, 1])[0]; hi = (d.depth_range || [0, 1])[1]; what = "depth"; }
    if (!table) return;
    var c = document.createElement("canvas");
    c.width = 256; c.height = 12;
    var x = c.getContext("2d"), im = x.createImageData(256, 12);
    for (var i = 0; i < 256; i++) for (var j = 0; j < 12; j++) {
      var o = 4 * (j * 256 + i); im.data[o] = table[i][0]; im.data[o + 1] = table[i][1]; im.data[o + 2] = table[i][2]; im.data[o + 3] = 255;
    }
    x.putImageData(im, 0, 0);
    var left = document.createElement("span"), right = document.createElement("span"), label = document.createElement("span");
    left.textContent = fmt(lo) + " "; right.textContent = " " + fmt(hi); label.textContent = "  " + what;
    bar.appendChild(left); bar.appendChild(c); bar.appendChild(right); bar.appendChild(label);
  }

  // ------------------------------------------------------------------ drawing

  function draw() {
    if (!state.data) return;
    var w = state.data.width, h = state.data.height;
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    canvas.style.width = (w * state.zoom) + "px";
    canvas.style.height = (h * state.zoom) + "px";
    var img = ctx.createImageData(w, h), px = img.data, out = [0, 0, 0];
    var A = state.layers[state.a], B = state.layers[state.b] || A;
    var mode = state.mode, split = Math.round(state.wipe * w);
    var range = mode === "false" ? rangeOf(A) : null, limit = mode === "diff" ? (diffLimit(A, B) || 1) : 0;
    for (var y = 0; y < h; y++) {
      for (var x = 0; x < w; x++) {
        var i = y * w + x;
        if (mode === "false") falseColour(A, i, out, range);
        else if (mode === "diff") difference(A, B, i, out, limit);
        else if (mode === "wipe") shade(x < split ? A : B, i, out);
        else if (mode === "flip") shade(state.showB ? B : A, i, out);
        else shade(A, i, out);
        var o = 4 * i;
        px[o] = out[0]; px[o + 1] = out[1]; px[o + 2] = out[2]; px[o + 3] = 255;
      }
    }
    ctx.putImageData(img, 0, 0);
    var line = $("wipe-line");
    line.hidden = mode !== "wipe";
    line.style.left = (state.wipe * w * state.zoom) + "px";
    line.style.height = (h * state.zoom) + "px";
    $("display-model").textContent = displayModelText();
    colourBar();
    $("flip-button").textContent = mode === "flip" ? (state.showB ? "showing B: " + state.b : "showing A: " + state.a) : "flip";
    if (state.last) inspect(state.last[0], state.last[1]);
  }

  // ------------------------------------------------------------------ inspector

  function fmt(v) {
    if (v === undefined || v === null || !isFinite(v)) return String(v);
    if (v === 0) return "0";
    var a = Math.abs(v);
    return (a >= 1e-3 && a < 1e6) ? Number(v.toPrecision(7)).toString() : v.toExponential(6);
  }

  function inspect(x, y) {
    var w = state.data.width, h = state.data.height;
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    state.last = [x, y];
    var i = y * w + x;
    $("pixel").textContent = "pixel (" + x + ", " + y + ")" + (state.pinned ? " — pinned (click to unpin)" : "");
    var body = $("inspector").tBodies[0];
    while (body.firstChild) body.removeChild(body.firstChild);
    state.data.layers.forEach(function (layer) {
      var L = state.layers[layer.name], vals = [];
      for (var c = 0; c < L.channels; c++) vals.push(L.values[L.channels * i + c]);
      var se = null;
      if (layer.stderr && state.layers[layer.stderr]) {
        var S = state.layers[layer.stderr];
        se = [];
        for (var c2 = 0; c2 < S.channels; c2++) se.push(S.values[S.channels * i + c2]);
      }
      var tr = document.createElement("tr");
      tr.setAttribute("data-layer", layer.name);
      tr.setAttribute("data-values", JSON.stringify(vals));
      if (se) tr.setAttribute("data-stderr", JSON.stringify(se));
      if (layer.name === state.a || layer.name === state.b) tr.className = "selected";
      var td1 = document.createElement("td"), td2 = document.createElement("td"), td3 = document.createElement("td");
      td1.textContent = layer.name;
      td2.textContent = vals.map(fmt).join(", ");
      td3.textContent = se ? se.map(fmt).join(", ") : (layer.kind === "radiance" && layer.name.indexOf("local") === 0 ? "exact (deterministic)" : "");
      tr.appendChild(td1); tr.appendChild(td2); tr.appendChild(td3);
      body.appendChild(tr);
    });
  }

  function pixelAt(ev) {
    var r = canvas.getBoundingClientRect();
    return [Math.floor((ev.clientX - r.left) / r.width * state.data.width),
            Math.floor((ev.clientY - r.top) / r.height * state.data.height)];
  }

  // ------------------------------------------------------------------ loading a sweep point

  var loading = {};
  function loadScript(point, done) {
    var store = window.LIGHTGAP_DATA || {};
    if (store[point.stem]) { done(store[point.stem]); return; }
    if (loading[point.stem]) { loading[point.stem].push(done); return; }
    loading[point.stem] = [done];
    var s = document.createElement("script");
    s.src = point.data;
    s.onload = function () {
      var d = (window.LIGHTGAP_DATA || {})[point.stem];
      loading[point.stem].forEach(function (f) { f(d); });
      delete loading[point.stem];
    };
    s.onerror = function () { $("pixel").textContent = "cannot load " + point.data; };
    document.body.appendChild(s);
  }

  function fillSelect(sel, names, chosen) {
    while (sel.firstChild) sel.removeChild(sel.firstChild);
    names.forEach(function (n) {
      var o = document.createElement("option");
      o.value = n; o.textContent = n;
      if (n === chosen) o.selected = true;
      sel.appendChild(o);
    });
  }

  function showPoint(stem) {
    var point = META.points.filter(function (p) { return p.stem === stem; })[0] || META.points[0];
    if (!point) return;
    document.querySelectorAll("section.point").forEach(function (s) { s.hidden = s.getAttribute("data-stem") !== point.stem; });
    if ($("point")) $("point").value = point.stem;
    state.requested = point.stem;
    loadScript(point, function (data) {
      Promise.all(data.layers.map(decode)).then(function (values) {
        if (state.requested === point.stem) show(point, data, values);  // the last point asked for wins
      }, function (e) {
        document.body.setAttribute("data-error", String(e));
        throw e;
      });
    });
  }

  function show(point, data, values) {
    state.point = point; state.data = data; state.layers = {}; state.diffLimits = {};
    data.layers.forEach(function (l, i) {
      state.layers[l.name] = {name: l.name, kind: l.kind, channels: l.channels, values: values[i], shown_range: l.shown_range};
    });
    var names = data.layers.map(function (l) { return l.name; });
    if (!state.layers[state.a]) state.a = names.indexOf("local") >= 0 ? "local" : names[0];
    if (!state.layers[state.b]) state.b = names.indexOf("global") >= 0 ? "global" : names[names.length > 1 ? 1 : 0];
    fillSelect($("layer-a"), names, state.a);
    fillSelect($("layer-b"), names, state.b);
    if (state.first === undefined) {
      state.first = true;
      state.exposure = data.display.exposure || 0;
      state.tonemap = data.display.tone_mapper || "aces";
      state.zoom = Math.max(1, Math.min(16, Math.floor(640 / data.width)));
      syncControls();
    }
    draw();
    document.body.setAttribute("data-ready", point.stem);
  }

  function syncControls() {
    $("exposure").value = state.exposure;
    $("exposure-value").textContent = state.exposure.toFixed(1);
    $("tonemap").value = state.tonemap;
    var z = $("zoom");
    if (![].some.call(z.options, function (o) { return +o.value === state.zoom; })) {
      var o = document.createElement("option");
      o.value = state.zoom; o.textContent = state.zoom + "×";
      z.appendChild(o);
    }
    z.value = String(state.zoom);
    $("mode").value = state.mode;
    $("wipe").value = Math.round(state.wipe * 1000);
  }

  // ------------------------------------------------------------------ events

  $("layer-a").addEventListener("change", function (e) { state.a = e.target.value; draw(); });
  $("layer-b").addEventListener("change", function (e) { state.b = e.target.value; draw(); });
  $("mode").addEventListener("change", function (e) { state.mode = e.target.value; draw(); });
  $("wipe").addEventListener("input", function (e) { state.wipe = e.target.value / 1000; draw(); });
  $("exposure").addEventListener("input", function (e) {
    state.exposure = parseFloat(e.target.value); $("exposure-value").textContent = state.exposure.toFixed(1); draw();
  });
  $("tonemap").addEventListener("change", function (e) { state.tonemap = e.target.value; draw(); });
  $("zoom").addEventListener("change", function (e) { state.zoom = parseInt(e.target.value, 10); draw(); });
  $("flip-button").addEventListener("click", function () {
    if (state.mode !== "flip") { state.mode = "flip"; state.showB = false; syncControls(); }
    state.showB = !state.showB; draw();
  });
  $("flip-auto").addEventListener("change", function (e) {
    if (state.timer) { clearInterval(state.timer); state.timer = null; }
    if (e.target.checked) {
      state.mode = "flip"; syncControls();
      state.timer = setInterval(function () { state.showB = !state.showB; draw(); }, 700);
    }
  });
  $("reset").addEventListener("click", function () {
    if (!state.data) return;
    state.exposure = state.data.display.exposure || 0; state.tonemap = state.data.display.tone_mapper || "aces";
    state.mode = "single"; state.wipe = 0.5; syncControls(); draw();
  });
  document.addEventListener("keydown", function (e) {
    if (e.target && (e.target.tagName === "INPUT" || e.target.tagName === "SELECT")) return;
    if (e.key === "f" || e.key === "F") $("flip-button").click();
  });
  canvas.addEventListener("mousemove", function (e) {
    if (!state.data || state.pinned) return;
    var p = pixelAt(e); inspect(p[0], p[1]);
  });
  canvas.addEventListener("click", function (e) {
    if (!state.data) return;
    if (state.pinned) { state.pinned = null; } else { state.pinned = pixelAt(e); }
    var p = state.pinned || pixelAt(e); inspect(p[0], p[1]);
  });
  canvas.addEventListener("wheel", function (e) {
    if (!e.ctrlKey && !e.altKey) return;
    e.preventDefault();
    state.zoom = Math.max(1, Math.min(16, state.zoom + (e.deltaY < 0 ? 1 : -1)));
    syncControls(); draw();
  }, {passive: false});
  document.querySelectorAll(".thumb").forEach(function (f) {
    f.addEventListener("click", function (e) {
      var name = f.getAttribute("data-layer");
      if (e.shiftKey) state.b = name; else state.a = name;
      fillSelect($("layer-a"), state.data.layers.map(function (l) { return l.name; }), state.a);
      fillSelect($("layer-b"), state.data.layers.map(function (l) { return l.name; }), state.b);
      draw();
      $("viewer").scrollIntoView({behavior: "smooth"});
    });
  });
  if ($("point")) $("point").addEventListener("change", function (e) {
    history.replaceState(null, "", "#" + encodeURIComponent(e.target.value)); showPoint(e.target.value);
  });
  window.addEventListener("hashchange", function () { showPoint(decodeURIComponent(location.hash.slice(1))); });

  window.lightgapViewer = {state: state, draw: draw, inspect: inspect, show: showPoint};
  showPoint(decodeURIComponent(location.hash.slice(1)) || (META.points[0] && META.points[0].stem));
})();
