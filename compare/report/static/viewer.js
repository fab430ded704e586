// lightgap scene viewer: canvases, works from file:// and asks nothing of any other origin (data: viewer_data.js,
// pictures: viewer_draw.js, exact values: viewer_exr.js).
// Handles like tev / JERI: fit by default, wheel zoom at the cursor, drag to pan, the wipe handle dragged on the
// image, 2×2 synced view with a magnifier, a marker on the pinned pixel, keys (? lists them), and the view in the
// address (#p=…&a=…&b=…&m=…&ev=…), so that a link reproduces it. The pictures are drawn from half-float display copies;
// the inspector shows the EXR's float32 values (viewer_exr.js), read for the inspected pixel.
(function (LG) {
  "use strict";
  var META = JSON.parse(document.getElementById("lg-meta").textContent);
  META.colourmaps = window.LIGHTGAP_TABLES.colourmaps; META.palette = window.LIGHTGAP_TABLES.palette;  // one copy
  META.points.forEach(function (p) {  // each layer's words, written once a page
    p.layers.forEach(function (e) { var w = META.words[e.name]; e.title = w[0]; e.help = w[1]; e.group = w[2]; });
  });
  var D = LG.data, P = new LG.draw.Painter(META), VIEWS = LG.draw.VIEWS, fmt = LG.draw.fmt;
  var bar = LG.draw.bar, classes = function (text) { return P.legendOfClasses(text); };
  var $ = function (id) { return document.getElementById(id); };
  var MODES = ["wipe", "single", "flip", "grid", "diff", "abs", "sq", "relabs", "relsq", "flipmap", "false"];
  var state = {
    point: null, meta: null, a: null, b: null, mode: "wipe", wipe: 0.5, exposure: 0, tonemap: "aces", scale: 0,
    view: {fit: true, s: 1, cx: 0, cy: 0}, pinned: null, hover: null, loupe: false, showB: false, timer: null,
    requested: null, drag: null, panels: [], cache: {}, slots: {}, order: [], lastDraw: 0, ready: false
  };
  var points = {};
  var CACHED = 12;  // error maps and luminances kept (each 6 bytes a pixel: 72 MB at one megapixel)

  // ------------------------------------------------------------------ what each panel shows

  function panelCount() { return state.mode === "grid" ? 4 : 1; }
  function contentOf(i) {
    var m = state.mode;
    if (m === "grid") return {type: "layer", layer: state.meta.grid[i] || state.a};
    if (m === "wipe") return {type: "wipe", left: state.a, right: state.b};
    if (m === "flip") return {type: "layer", layer: state.showB ? state.b : state.a};
    if (VIEWS[m]) return {type: "view", mode: m, a: state.a, b: state.b};
    if (m === "false") return {type: "false", layer: state.a};
    if (m === "flipmap") return {type: "layer", layer: state.point.entries.map_flip_hdr ? "map_flip_hdr" : state.a};
    return {type: "layer", layer: state.a};
  }
  function neededLayers() {
    var need = [];
    for (var i = 0; i < panelCount(); i++) {
      var c = contentOf(i);
      [c.layer, c.left, c.right, c.a, c.b].forEach(function (n) { if (n && need.indexOf(n) < 0) need.push(n); });
    }
    return need;
  }
  function layerKey(name) {
    var l = state.point.loaded[name], k = l.kind;
    if (k === "radiance") return "L|" + name + "|" + state.exposure + "|" + state.tonemap;
    if (k === "signed" || k === "error") return "L|" + name + "|" + state.scale;
    return "L|" + name;
  }
  function viewRange(mode, A, B) {  // [low, high] of an error view: B − A on the gap layers' scale, errors their own
    var f = Math.pow(2, state.scale), d = state.meta.display;
    if (mode === "diff") return [-d.signed_limit * f, d.signed_limit * f];
    var key = state.meta.stem + "|E|" + mode + "|" + A.name + "|" + B.name;
    var c = cached(key, function () { return LG.draw.errorMap(mode, A, B, META.epsilon); });
    if (c.p99 === undefined) c.p99 = D.percentile(c.values, 0.99, false);
    return [0, c.p99 * f];
  }
  function falseRange(A) {
    if (!A.logRange) {
      var y = D.scalar(A), hi = D.percentile(y, 0.99, false), lo = D.percentile(y, 0.01, false);
      A.logRange = [Math.max(lo, hi * 1e-4), hi > 0 ? hi : 1];
    }
    return A.logRange;
  }
  // the picture (an image-sized canvas) of a layer, an error view or the false colour of a layer: one slot per
  // thing shown, whose canvas and pixel buffer are reused when only the display settings change; only the columns
  // [x0, x1) that are shown are drawn (cols; default all: each side of a wipe draws its own part)
  function picture(kind, a, b, cols) {
    var pt = state.point, slotKey, key, make;
    if (kind === "layer") {
      slotKey = "L|" + a; key = layerKey(a);
      make = function (out, part) { return P.layer(pt.loaded[a], settings(), out, part); };
    } else if (kind === "false") {
      var r = falseRange(pt.loaded[a]);
      slotKey = key = "F|" + a;
      make = function (out, part) { return P.scalar(halvesOf(pt.meta.stem + "|Y|" + a, D.scalar(pt.loaded[a])), P.logLut(r[0], r[1]), out, part); };
    } else {
      var A = pt.loaded[a], B = pt.loaded[b], rg = viewRange(kind, A, B);
      slotKey = "V|" + kind + "|" + a + "|" + b; key = slotKey + "|" + state.scale;
      make = function (out, part) {
        var ek = pt.meta.stem + "|E|" + kind + "|" + a + "|" + b;
        var values = cached(ek, function () { return LG.draw.errorMap(kind, A, B, META.epsilon); }).values;
        var lut = kind === "diff" ? P.signedLut(rg[1]) : P.rangeLut(rg[0], rg[1], false);
        return P.scalar(halvesOf(ek, values), lut, out, part);
      };
    }
    slotKey = pt.meta.stem + "|" + slotKey;
    var slot = state.slots[slotKey];
    if (!slot) {
      var c = document.createElement("canvas"), n = pt.meta.width * pt.meta.height, buf = new Int32Array(n);
      c.width = pt.meta.width; c.height = pt.meta.height;
      slot = state.slots[slotKey] = {canvas: c, ctx: c.getContext("2d"), rgba: buf,
                                     image: new ImageData(new Uint8ClampedArray(buf.buffer), c.width, c.height), key: null};
      state.order.push(slotKey);
      while (state.order.length > 8) delete state.slots[state.order.shift()];
    }
    var w = pt.meta.width, need = cols || [0, w], have = slot.key === key ? slot.have : null;
    var run = function (x0, x1) {  // draw the columns [x0, x1) and upload them
      if (x1 > x0) { make(slot.rgba, [x0, x1, w]); slot.ctx.putImageData(slot.image, 0, 0, x0, 0, x1 - x0, pt.meta.height); }
    };
    if (!have) { run(need[0], need[1]); slot.have = need.slice(); }
    else if (need[0] < have[0] || need[1] > have[1]) {  // the columns missing next to those drawn
      run(Math.min(need[0], have[0]), have[0]); run(have[1], Math.max(need[1], have[1]));
      slot.have = [Math.min(need[0], have[0]), Math.max(need[1], have[1])];
    }
    slot.key = key;
    return slot;
  }
  function halvesOf(key, values) {
    var c = cached(key, function () { return values; });
    return c.halves || (c.halves = D.halves(values));
  }
  var cacheOrder = [];  // the cache's keys, least recently used first
  function cached(key, make) {  // an error map or a luminance, with its half floats: the 12 last used are kept
    var at = cacheOrder.indexOf(key);
    if (at >= 0) cacheOrder.splice(at, 1);
    if (!state.cache[key]) state.cache[key] = {values: make()};
    cacheOrder.push(key);
    while (cacheOrder.length > CACHED) delete state.cache[cacheOrder.shift()];
    return state.cache[key];
  }
  function settings() {
    return {exposure: state.exposure, tonemap: state.tonemap, scale: state.scale, display: state.meta.display};
  }
  function pictureOf(c, side, cols) {  // the picture a panel's content draws (side: "left"/"right" of a wipe)
    if (c.type === "wipe") return picture("layer", side === "right" ? c.right : c.left, null, cols);
    if (c.type === "view") return picture(c.mode, c.a, c.b);
    if (c.type === "false") return picture("false", c.layer);
    return picture("layer", c.layer);
  }

  // ------------------------------------------------------------------ the view: fit, zoom, pan

  function fitScale(p) { return Math.min(p.w / state.meta.width, p.h / state.meta.height); }
  function transformOf(p) {
    var v = state.view, s = v.fit ? fitScale(p) : v.s, cx = v.fit ? state.meta.width / 2 : v.cx,
      cy = v.fit ? state.meta.height / 2 : v.cy;
    return {s: s, ox: p.w / 2 - cx * s, oy: p.h / 2 - cy * s};
  }
  function toImage(p, sx, sy) { var t = transformOf(p); return [(sx - t.ox) / t.s, (sy - t.oy) / t.s]; }
  function toScreen(p, ix, iy) { var t = transformOf(p); return [t.ox + ix * t.s, t.oy + iy * t.s]; }
  function unfit(p) {
    if (!state.view.fit) return;
    state.view = {fit: false, s: fitScale(p), cx: state.meta.width / 2, cy: state.meta.height / 2};
  }
  function zoomAt(p, sx, sy, factor) {  // keep the image point under (sx, sy) where it is
    unfit(p);
    var before = toImage(p, sx, sy), v = state.view;
    v.s = Math.max(fitScale(p) / 8, Math.min(256, v.s * factor));
    v.cx = before[0] - (sx - p.w / 2) / v.s;
    v.cy = before[1] - (sy - p.h / 2) / v.s;
    changed();
  }
  function fit() { state.view = {fit: true, s: 1, cx: 0, cy: 0}; changed(); }
  function oneToOne() {
    var p = state.panels[0], c = transformOf(p), centre = [(p.w / 2 - c.ox) / c.s, (p.h / 2 - c.oy) / c.s];
    state.view = {fit: false, s: 1, cx: centre[0], cy: centre[1]};
    changed();
  }

  // ------------------------------------------------------------------ panels and drawing

  function buildPanels() {
    var box = $("panels"), n = panelCount();
    box.classList.toggle("grid", n === 4);
    while (box.children.length > n) box.removeChild(box.lastChild);
    while (box.children.length < n) {
      var div = document.createElement("div"), cv = document.createElement("canvas"), label = document.createElement("p");
      div.className = "panel"; div.setAttribute("data-panel", String(box.children.length));
      label.className = "panel-label";
      div.appendChild(cv); div.appendChild(label); box.appendChild(div);
    }
    state.panels = [].map.call(box.children, function (div) {
      var cv = div.querySelector("canvas");
      if (!cv.lgListening) { listen(cv); cv.lgListening = true; }
      return {el: div, canvas: cv, label: div.querySelector(".panel-label")};
    });
    if (state.meta) box.style.setProperty("--lg-aspect", state.meta.width + " / " + state.meta.height);
    sizePanels();
  }
  function sizePanels() {
    var dpr = window.devicePixelRatio || 1;
    state.panels.forEach(function (p) {
      var r = p.canvas.getBoundingClientRect();
      p.w = Math.max(1, r.width); p.h = Math.max(1, r.height); p.dpr = dpr;
      var W = Math.round(p.w * dpr), H = Math.round(p.h * dpr);
      if (p.canvas.width !== W || p.canvas.height !== H) { p.canvas.width = W; p.canvas.height = H; }
    });
  }
  function paint(p, i) {
    var ctx = p.canvas.getContext("2d"), t = transformOf(p), c = contentOf(i), w = state.meta.width, h = state.meta.height;
    ctx.setTransform(p.dpr, 0, 0, p.dpr, 0, 0);
    ctx.fillStyle = "#1b1b1b";
    ctx.fillRect(0, 0, p.w, p.h);
    ctx.imageSmoothingEnabled = false;  // every screen pixel one image pixel's colour, also when the image is reduced
    if (c.type === "wipe") {
      var col = Math.round(state.wipe * w), split = t.ox + col * t.s;
      [["left", [0, col], 0, split], ["right", [col, w], split, p.w]].forEach(function (side) {  // each its own columns
        ctx.save();
        ctx.beginPath(); ctx.rect(side[2], 0, side[3] - side[2], p.h); ctx.clip();
        ctx.drawImage(pictureOf(c, side[0], side[1]).canvas, t.ox, t.oy, w * t.s, h * t.s);
        ctx.restore();
      });
      ctx.fillStyle = "rgba(255,255,255,0.9)";
      ctx.fillRect(split - 0.75, Math.max(0, t.oy), 1.5, Math.min(p.h, h * t.s));
      ctx.beginPath(); ctx.arc(split, Math.min(p.h - 12, Math.max(12, t.oy + h * t.s / 2)), 7, 0, 2 * Math.PI); ctx.fill();
    } else {
      ctx.drawImage(pictureOf(c).canvas, t.ox, t.oy, w * t.s, h * t.s);
    }
    if (state.loupe && state.hover) loupe(ctx, p, t, c);
    if (state.pinned) marker(ctx, t, state.pinned);
    p.label.textContent = labelOf(c);
  }
  function loupe(ctx, p, t, c) {
    var hx = state.hover[0], hy = state.hover[1], sx = t.ox + hx * t.s, sy = t.oy + hy * t.s, R = 64;
    var sl = Math.max(8, t.s * 6), side = c.type === "wipe" && hx >= Math.round(state.wipe * state.meta.width) ? "right" : "left";
    ctx.save();
    ctx.beginPath(); ctx.arc(sx, sy, R, 0, 2 * Math.PI); ctx.clip();
    ctx.fillStyle = "#000"; ctx.fillRect(sx - R, sy - R, 2 * R, 2 * R);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(pictureOf(c, side).canvas, sx - hx * sl, sy - hy * sl, state.meta.width * sl, state.meta.height * sl);
    ctx.restore();
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(sx, sy, R, 0, 2 * Math.PI); ctx.stroke();
  }
  function marker(ctx, t, px) {
    var x = t.ox + px[0] * t.s, y = t.oy + px[1] * t.s, s = t.s;
    ctx.lineWidth = 1;
    if (s >= 6) {
      ctx.strokeStyle = "#000"; ctx.strokeRect(x - 1.5, y - 1.5, s + 3, s + 3);
      ctx.strokeStyle = "#ffd400"; ctx.lineWidth = 2; ctx.strokeRect(x - 0.5, y - 0.5, s + 1, s + 1);
      return;
    }
    var cx = x + s / 2, cy = y + s / 2;
    [["#000", 3], ["#ffd400", 1.5]].forEach(function (st) {
      ctx.strokeStyle = st[0]; ctx.lineWidth = st[1];
      ctx.beginPath();
      ctx.moveTo(cx - 12, cy); ctx.lineTo(cx - 4, cy); ctx.moveTo(cx + 4, cy); ctx.lineTo(cx + 12, cy);
      ctx.moveTo(cx, cy - 12); ctx.lineTo(cx, cy - 4); ctx.moveTo(cx, cy + 4); ctx.lineTo(cx, cy + 12);
      ctx.stroke();
    });
  }
  function title(name) { var e = state.point.entries[name]; return e ? e.title : name; }
  function labelOf(c) {
    if (c.type === "wipe") return "A: " + title(c.left) + "  |  B: " + title(c.right);
    if (c.type === "view") return VIEWS[c.mode].title + " — A: " + title(c.a) + ", B: " + title(c.b);
    if (c.type === "false") return "false colour (log luminance) of " + title(c.layer);
    return title(c.layer);
  }

  var pendingFrame = 0;
  function schedule() {
    if (!pendingFrame) pendingFrame = requestAnimationFrame(function () { pendingFrame = 0; drawNow(); });
  }
  function drawNow() {  // draw every panel now (the pictures are built as needed); → milliseconds taken
    if (!state.point || !state.ready) return 0;
    var pt = state.point;
    if (neededLayers().some(function (n) { return !pt.loaded[n]; })) return 0;  // drawn once they are loaded
    var t0 = performance.now();
    if (state.panels.length !== panelCount()) buildPanels();
    state.panels.forEach(paint);
    state.lastDraw = performance.now() - t0;
    legend();
    $("display-model").textContent = displayModelText();
    $("flip-button").textContent = state.mode === "flip" ? (state.showB ? "showing B" : "showing A") : "flip";
    if (state.pinned) inspect(state.pinned[0], state.pinned[1]);
    return state.lastDraw;
  }

  // ------------------------------------------------------------------ colour bar and display model

  function legendOf(name) {  // the colour bar of one layer
    var l = state.point.loaded[name];
    if (!l) return null;
    var r = P.range(l, settings()), t = l.entry.title;
    if (l.kind === "signed") return bar(P.rdbu, r[0], r[1], t + ": luminance, red > 0 (local too dark), blue < 0; not exposed");
    if (l.kind === "error") return bar(P.magma, r[0], r[1], t + ": luminance, not exposed");
    if (l.kind === "metric") {
      var why = ((state.meta.display.metric_ranges || {})[name] || [])[2] || "";
      return bar(P.magma, r[0], r[1], t + (why ? " (" + why + ")" : "") + ", not exposed");
    }
    if (l.kind === "significance") return classes(t + " (Benjamini–Hochberg, false discovery rate 5 %)");
    if (l.kind === "depth") return bar(P.magma, r[0], r[1], t + " (scene units)");
    var s = document.createElement("span");
    s.textContent = l.kind === "radiance" ? t + ": radiance × 2^(" + ev() + " EV), " + state.tonemap
      : (l.kind === "id" ? t + ": one colour per object" : t + ": (n + 1) / 2 as RGB");
    return s;
  }
  function legend() {
    var box = $("colourbar"), seen = {};
    while (box.firstChild) box.removeChild(box.firstChild);
    for (var i = 0; i < panelCount(); i++) {
      var c = contentOf(i), el = null, key;
      if (c.type === "view") {
        var rg = viewRange(c.mode, state.point.loaded[c.a], state.point.loaded[c.b]);
        key = "view";
        el = c.mode === "diff" ? bar(P.rdbu, rg[0], rg[1], "B − A, luminance: red where B is brighter (A = local too dark, as in the gap layers)")
          : bar(P.magma, rg[0], rg[1], VIEWS[c.mode].title + " (mean of the channels; 99th percentile × scale" +
            (c.mode.indexOf("rel") === 0 ? "; ε = " + META.epsilon : "") + ")");
      } else if (c.type === "false") {
        var fr = falseRange(state.point.loaded[c.layer]);
        key = "false";
        el = bar(P.magma, fr[0], fr[1], "luminance of " + title(c.layer) + ", log scale (1st–99th percentile)");
      } else {
        [c.layer, c.left, c.right].forEach(function (n) {
          if (n && !seen[n]) { seen[n] = true; var e = legendOf(n); if (e) box.appendChild(e); }
        });
        continue;
      }
      if (!seen[key]) { seen[key] = true; box.appendChild(el); }
    }
  }
  function ev() { return (state.exposure >= 0 ? "+" : "−") + Math.abs(state.exposure).toFixed(1); }
  function displayModelText() {
    var tm = {aces: "ACES (Narkowicz 2016 fit on 0.6·x, clamped)", reinhard: "Reinhard x/(1+x)", clip: "clip to [0, 1]"}[state.tonemap];
    var d = state.meta.display, f = Math.pow(2, state.scale);
    return "Display model: radiance × 2^(" + ev() + " EV) → " + tm + " → sRGB (IEC 61966-2-1) → 8 bit, for radiance layers only. " +
      "Gap layers and B − A: Rec. 709 luminance, blue–white–red, ±" + fmt(d.signed_limit * f) +
      " W·m⁻²·sr⁻¹ (99th percentile of |total gap| × " + fmt(f) + "); standard errors: magma 0…" + fmt(d.error_max * f) +
      "; error views: magma 0…99th percentile × " + fmt(f) + "; none of them exposed.";
  }

  // ------------------------------------------------------------------ inspector

  function f32text(v) {  // the shortest decimal that reads back as the same float32
    if (typeof v !== "number" || !isFinite(v)) return String(v);
    if (v === 0) return 1 / v < 0 ? "-0" : "0";
    for (var p = 1; p <= 9; p++) { var s = v.toPrecision(p); if (Math.fround(Number(s)) === v) return String(Number(s)); }
    return String(v);
  }
  function valuesAt(layer, i) {
    var out = [];
    for (var c = 0; c < layer.channels; c++) out.push(layer.values[layer.channels * i + c]);
    return out;
  }
  function halfText(v) {  // the shortest decimal that reads back as the same half float, marked as a display value
    if (typeof v !== "number" || !isFinite(v)) return String(v);
    if (v === 0) return "0";
    for (var p = 1; p <= 5; p++) { var s = v.toPrecision(p); if (D.halves(new Float32Array([Number(s)]))[0] === D.halves(new Float32Array([v]))[0]) return "≈" + Number(s); }
    return "≈" + v;
  }
  function isHalf(pt, name) {  // shown from a half-float display copy (a derived layer: a sum of such copies)
    var e = pt.entries[pt.original(name)];
    if (!e) return false;
    if (e.form === "derived") return e.terms.some(function (t) { return isHalf(pt, t[0]); });
    return e.dtype === "f16";
  }

  // ------------------------------------------------------------------ exact values: the point's EXR file

  var exact = {};  // stem → Promise of an LG.exr reader of its EXR file
  var exactPixel = null;  // {stem, x, y, values} of the last pixel read from an EXR file
  function exrName(meta) { return meta.exr ? meta.exr.file : meta.stem + ".exr"; }
  function exactStatus(text, error) {
    var el = $("exact-status");
    if (el) { el.textContent = text; el.classList.toggle("error", !!error); }
  }
  var unreadable = {};  // stem → why its EXR could not be fetched: not asked for again (the user may open it instead)
  function exactSource(meta) {  // the reader of a point's EXR file, if there is one yet (fetched over http(s))
    if (!exact[meta.stem] && !unreadable[meta.stem] && /^https?:$/.test(location.protocol) && LG.exr) {
      exact[meta.stem] = LG.exr.openUrl(exrName(meta).split("/").map(encodeURIComponent).join("/")).then(function (r) {
        return checked(meta, r);
      });
      exact[meta.stem].catch(function (e) {
        delete exact[meta.stem];
        unreadable[meta.stem] = String(e.message || e);
        if (state.meta === meta) showExact();
      });
    }
    return exact[meta.stem] || null;
  }
  function checked(meta, reader) {  // the reader, if its file is this point's result (its scene, sweep label and size)
    var a = reader.attributes, want = meta.exr || {}, name = reader.src.name.split("/").pop();
    if (reader.width !== meta.width || reader.height !== meta.height) {
      throw LG.exr.ExrError(name + " is " + reader.width + "×" + reader.height + ", " + meta.stem + " " + meta.width + "×" + meta.height);
    }
    if (want.scene !== undefined && (a["lightgap.scene"] !== want.scene || (a["lightgap.label"] || "") !== want.label)) {
      throw LG.exr.ExrError(name + " is the result of " + (a["lightgap.scene"] || "no lightgap scene") +
                            (a["lightgap.label"] ? "@" + a["lightgap.label"] : "") + ", not of " + meta.stem);
    }
    return reader;
  }
  function openFiles(files) {  // EXR files the user opened: each is matched to the point whose result it is
    var metas = META.points, msgs = [];
    return Promise.all(Array.prototype.map.call(files, function (file) {
      return LG.exr.openFile(file).then(function (r) {
        var fits = metas.filter(function (m) { try { checked(m, r); return true; } catch (e) { return false; } });
        if (!fits.length) { try { checked(state.meta, r); } catch (e) { msgs.push(e.message); } return; }
        fits.forEach(function (m) { exact[m.stem] = Promise.resolve(r); delete unreadable[m.stem]; });
      }, function (e) { msgs.push(String(e.message || e)); });
    })).then(function () {
      exactPixel = null;
      showExact(msgs.join("; "));
      if (state.last) inspect(state.last[0], state.last[1]);
    });
  }
  function showExact(error) {
    var m = state.meta;
    if (!m) return;
    var have = !!exact[m.stem], served = /^https?:$/.test(location.protocol) && !unreadable[m.stem];
    if (error) exactStatus(error, true);
    else if (unreadable[m.stem]) {
      exactStatus("Values marked ≈: the display copy; " + exrName(m) + " could not be read (" + unreadable[m.stem] +
                  "): open it for the exact float32 values.", true);
    }
    else if (have) exactStatus("Values: the float32 values of record, read from " + exrName(m) + ".");
    else exactStatus("Values marked ≈: the display copy (half floats, 11 significant bits). " +
                     (served ? "The exact float32 values are read from " + exrName(m) + " when a pixel is inspected."
                      : "Open " + exrName(m) + " (beside this page) for the exact float32 values of record."));
    var b = $("exact-open");
    if (b) b.hidden = have || served;
  }

  var inspecting = null;
  function inspect(x, y) {
    var m = state.meta;
    if (!m || x < 0 || y < 0 || x >= m.width || y >= m.height) return;
    var i = y * m.width + x, pt = state.point, body = $("inspector").tBodies[0];
    $("pixel").textContent = "pixel (" + x + ", " + y + ")" + (state.pinned ? " — pinned (click it again or Esc to unpin)" : "");
    if (!inspecting) {  // the display copies of every layer, loaded the first time a pixel is inspected
      inspecting = pt.getAll(pt.names()).then(function () { inspecting = "done"; if (state.last) inspect(state.last[0], state.last[1]); });
    }
    state.last = [x, y];
    var here = exactPixel && exactPixel.stem === m.stem && exactPixel.x === x && exactPixel.y === y ? exactPixel.values : null;
    var source = here ? null : exactSource(m);
    if (source) {
      source.then(function (r) { return r.pixel(x, y); }).then(function (values) {
        exactPixel = {stem: m.stem, x: x, y: y, values: values};
        showExact();
        if (state.meta === m && state.last && state.last[0] === x && state.last[1] === y) inspect(x, y);
      }, function (e) { if (unreadable[m.stem]) showExact(); else exactStatus(String(e.message || e), true); });
    }
    while (body.firstChild) body.removeChild(body.firstChild);
    body.setAttribute("data-exact", here ? "1" : "0");
    m.groups.forEach(function (g) {
      var head = document.createElement("tr"), td = document.createElement("td");
      head.className = "group"; td.colSpan = 3; td.textContent = g[0]; head.appendChild(td); body.appendChild(head);
      g[1].forEach(function (name) { body.appendChild(row(pt, name, i, here)); });
    });
  }
  function row(pt, name, i, here) {
    var e = pt.entries[name], L = pt.loaded[name], tr = document.createElement("tr"), aliases = pt.aliases(name);
    var td1 = document.createElement("td"), td2 = document.createElement("td"), td3 = document.createElement("td");
    tr.setAttribute("data-layer", name);
    if (aliases.length) tr.setAttribute("data-aliases", aliases.join(","));
    td1.textContent = e.title + (aliases.length ? " = " + aliases.map(title).join(" = ") : "");
    td1.title = e.help;
    if (name === state.a || name === state.b) tr.className = "selected";
    var S = e.stderr, vals = null, se = null, approx = false, approxSe = false;
    if (here && here[name]) { vals = here[name]; se = S && here[S] ? here[S] : null; }
    else if (L) {
      vals = valuesAt(L, i); approx = isHalf(pt, name);
      if (S && pt.loaded[S]) { se = valuesAt(pt.loaded[S], i); approxSe = isHalf(pt, S); }
    }
    if (vals) {
      tr.setAttribute("data-values", JSON.stringify(vals));
      if (approx) tr.setAttribute("data-approx", "1");
      td2.textContent = vals.map(approx ? halfText : f32text).join(", ");
      if (se) { tr.setAttribute("data-stderr", JSON.stringify(se)); td3.textContent = se.map(approxSe ? halfText : f32text).join(", "); }
      else if (e.kind === "radiance" && name.indexOf("local") === 0) {
        td3.textContent = "— (no estimate)";
        td3.title = "local illumination is evaluated at the reference's own pixel samples, pass by pass: it is no " +
                    "Monte Carlo estimate of its own, and the standard error of a gap against the reference covers both";
      }
    } else td2.textContent = "loading…";
    tr.appendChild(td1); tr.appendChild(td2); tr.appendChild(td3);
    return tr;
  }

  // ------------------------------------------------------------------ pointer, wheel, keys

  function panelOf(canvas) { return state.panels.filter(function (p) { return p.canvas === canvas; })[0]; }
  function local(p, ev) { var r = p.canvas.getBoundingClientRect(); return [ev.clientX - r.left, ev.clientY - r.top]; }
  function nearWipe(p, sx) {
    if (state.mode !== "wipe") return false;
    var t = transformOf(p);
    return Math.abs(sx - (t.ox + Math.round(state.wipe * state.meta.width) * t.s)) <= 8;
  }
  function listen(canvas) {
    canvas.addEventListener("pointerdown", function (ev) {
      var p = panelOf(canvas); if (!p || !state.ready || ev.button !== 0) return;
      var at = local(p, ev), t = transformOf(p);
      canvas.setPointerCapture(ev.pointerId);
      state.drag = {p: p, x0: at[0], y0: at[1], t: t, moved: false, wipe: nearWipe(p, at[0])};
    });
    canvas.addEventListener("pointermove", function (ev) {
      var p = panelOf(canvas); if (!p || !state.ready) return;
      var at = local(p, ev), d = state.drag, im = toImage(p, at[0], at[1]);
      if (d) {
        if (d.wipe) { state.wipe = Math.max(0, Math.min(1, im[0] / state.meta.width)); $("wipe").value = Math.round(state.wipe * 1000); changed(); return; }
        if (!d.moved && Math.hypot(at[0] - d.x0, at[1] - d.y0) > 3) { d.moved = true; unfit(p); canvas.classList.add("panning"); }
        if (d.moved) {
          state.view.cx = (p.w / 2 - d.t.ox) / d.t.s - (at[0] - d.x0) / d.t.s;
          state.view.cy = (p.h / 2 - d.t.oy) / d.t.s - (at[1] - d.y0) / d.t.s;
          changed();
          return;
        }
      }
      canvas.classList.toggle("near-wipe", nearWipe(p, at[0]));
      state.hover = im;
      if (!state.pinned) inspect(Math.floor(im[0]), Math.floor(im[1]));
      if (state.loupe) schedule();
    });
    canvas.addEventListener("pointerup", function (ev) {
      var p = panelOf(canvas), d = state.drag; state.drag = null; canvas.classList.remove("panning");
      if (!p || !d || d.moved || d.wipe) return;
      var at = local(p, ev), im = toImage(p, at[0], at[1]), px = [Math.floor(im[0]), Math.floor(im[1])];
      if (px[0] < 0 || px[1] < 0 || px[0] >= state.meta.width || px[1] >= state.meta.height) return;
      state.pinned = state.pinned && state.pinned[0] === px[0] && state.pinned[1] === px[1] ? null : px;
      inspect(px[0], px[1]);
      changed();
    });
    canvas.addEventListener("pointerleave", function () { if (state.loupe) { state.hover = null; schedule(); } });
    canvas.addEventListener("wheel", function (ev) {
      var p = panelOf(canvas); if (!p || !state.ready) return;
      ev.preventDefault();
      var at = local(p, ev), dy = ev.deltaMode === 1 ? ev.deltaY * 16 : ev.deltaY;
      zoomAt(p, at[0], at[1], Math.pow(2, Math.max(-1, Math.min(1, -dy / 240))));
    }, {passive: false});
  }
  function pick(which, name) {
    if (!name || !state.point.entries[name]) return;
    name = state.point.original(name);
    if (which === "b") state.b = name; else state.a = name;
    if (state.mode === "grid") state.mode = which === "b" ? "wipe" : "single";
    changed(true);
  }
  function setExposure(v) { state.exposure = Math.round(Math.max(-20, Math.min(20, v)) * 10) / 10; changed(); }
  function setScale(v) { state.scale = Math.max(-8, Math.min(8, v)); changed(); }
  function flip() {
    if (state.mode !== "flip") { state.mode = "flip"; state.showB = false; }
    state.showB = !state.showB;
    changed(true);
  }
  function reset() {
    var d = state.meta.display;
    state.exposure = d.exposure || 0; state.tonemap = d.tone_mapper || "aces"; state.scale = 0; state.wipe = 0.5;
    state.view = {fit: true, s: 1, cx: 0, cy: 0};
    changed();
  }
  var KEYS = {
    e: function () { setExposure(state.exposure + 0.5); }, E: function () { setExposure(state.exposure - 0.5); },
    f: flip, F: flip, r: reset, R: reset, "0": fit,
    w: function () { setMode("wipe"); }, g: function () { setMode("grid"); }, d: function () { setMode("diff"); },
    m: function () { toggleLoupe(); }, "[": function () { setScale(state.scale - 0.5); }, "]": function () { setScale(state.scale + 0.5); },
    "+": function () { zoomCentre(1.25); }, "=": function () { zoomCentre(1.25); }, "-": function () { zoomCentre(0.8); },
    "?": function () { $("help").hidden = !$("help").hidden; },
    Escape: function () { $("help").hidden = true; if (state.pinned) { state.pinned = null; changed(); } }
  };
  function zoomCentre(f) { var p = state.panels[0]; zoomAt(p, p.w / 2, p.h / 2, f); }
  document.addEventListener("keydown", function (e) {
    var tag = e.target && e.target.tagName;
    if (!state.ready || e.ctrlKey || e.metaKey || e.altKey || tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA") return;
    var digit = /^Digit([1-9])$/.exec(e.code || "");
    if (digit) { pick(e.shiftKey ? "b" : "a", state.meta.keys[+digit[1] - 1]); e.preventDefault(); return; }
    var f = KEYS[e.key];
    if (f) { f(); e.preventDefault(); }
  });
  function setMode(m) { if (MODES.indexOf(m) >= 0) { state.mode = m; changed(true); } }
  function toggleLoupe() { state.loupe = !state.loupe; $("magnifier").setAttribute("aria-pressed", String(state.loupe)); changed(); }

  // ------------------------------------------------------------------ the address holds the view

  function hashOf() {
    var q = new URLSearchParams(), v = state.view;
    q.set("p", state.meta.stem); q.set("a", state.a); q.set("b", state.b); q.set("m", state.mode);
    q.set("ev", String(state.exposure)); q.set("tm", state.tonemap);
    if (state.scale) q.set("sc", String(state.scale));
    if (state.mode === "wipe") q.set("w", state.wipe.toFixed(4));
    if (!v.fit) { q.set("z", v.s.toPrecision(5)); q.set("x", v.cx.toFixed(2)); q.set("y", v.cy.toFixed(2)); }
    if (state.pinned) q.set("pin", state.pinned.join(","));
    if (state.loupe) q.set("loupe", "1");
    if (state.showB) q.set("fb", "1");
    return "#" + q.toString();
  }
  function readHash(h) {  // → the stem asked for (the old form "#STEM" too), applying the rest to the state
    h = (h || "").replace(/^#/, "");
    if (h.indexOf("=") < 0) return h ? decodeURIComponent(h) : null;
    var q = new URLSearchParams(h), num = function (k, d) { var x = parseFloat(q.get(k)); return isFinite(x) ? x : d; };
    if (q.get("a")) state.a = q.get("a");
    if (q.get("b")) state.b = q.get("b");
    if (MODES.indexOf(q.get("m")) >= 0) state.mode = q.get("m");
    if (q.has("ev")) { state.exposure = num("ev", state.exposure); state.exposureSet = true; }
    if (["aces", "reinhard", "clip"].indexOf(q.get("tm")) >= 0) state.tonemap = q.get("tm");
    state.scale = num("sc", 0); state.wipe = Math.max(0, Math.min(1, num("w", state.wipe)));
    state.view = q.has("z") ? {fit: false, s: num("z", 1), cx: num("x", 0), cy: num("y", 0)} : {fit: true, s: 1, cx: 0, cy: 0};
    var pin = (q.get("pin") || "").split(",").map(Number);
    state.pinned = pin.length === 2 && pin.every(isFinite) ? pin : null;
    state.loupe = q.get("loupe") === "1"; state.showB = q.get("fb") === "1";
    return q.get("p");
  }
  var hashTimer = null, written = null;
  function writeHash() {
    clearTimeout(hashTimer);
    hashTimer = setTimeout(function () { written = hashOf(); history.replaceState(null, "", written); }, 80);
  }

  // ------------------------------------------------------------------ controls

  function fillSelect(sel, chosen) {
    while (sel.firstChild) sel.removeChild(sel.firstChild);
    state.meta.groups.forEach(function (g) {
      var og = document.createElement("optgroup");
      og.label = g[0];
      g[1].forEach(function (n) {
        var o = document.createElement("option"), k = state.meta.keys.indexOf(n), e = state.point.entries[n];
        o.value = n; o.textContent = (k >= 0 ? (k + 1) + "  " : "") + e.title; o.title = e.help;
        if (n === chosen) o.selected = true;
        og.appendChild(o);
      });
      sel.appendChild(og);
    });
  }
  function buildPicker() {
    var box = $("layer-picker");
    while (box.firstChild) box.removeChild(box.firstChild);
    state.meta.groups.forEach(function (g) {
      var fs = document.createElement("fieldset"), lg = document.createElement("legend");
      lg.textContent = g[0]; fs.appendChild(lg);
      g[1].forEach(function (n) {
        var e = state.point.entries[n], b = document.createElement("button"), k = state.meta.keys.indexOf(n);
        b.type = "button"; b.setAttribute("data-layer", n); b.setAttribute("data-help", e.help);
        b.title = e.help + " — click: A, shift-click: B" + (k >= 0 ? " (key " + (k + 1) + ")" : "");
        if (k >= 0) { var s = document.createElement("span"); s.className = "key"; s.textContent = String(k + 1); b.appendChild(s); }
        b.appendChild(document.createTextNode(e.title));
        b.addEventListener("click", function (ev) { pick(ev.shiftKey ? "b" : "a", n); });
        fs.appendChild(b);
      });
      box.appendChild(fs);
    });
  }
  function syncControls() {
    $("exposure").value = state.exposure; $("exposure-value").textContent = state.exposure.toFixed(1);
    $("tonemap").value = state.tonemap; $("mode").value = state.mode; $("wipe").value = Math.round(state.wipe * 1000);
    $("scale").value = state.scale; $("scale-value").textContent = "×" + fmt(Math.pow(2, state.scale));
    if ($("layer-a").value !== state.a) fillSelect($("layer-a"), state.a);
    if ($("layer-b").value !== state.b) fillSelect($("layer-b"), state.b);
    [].forEach.call(document.querySelectorAll("#layer-picker button"), function (b) {
      var n = b.getAttribute("data-layer");
      b.classList.toggle("is-a", n === state.a); b.classList.toggle("is-b", n === state.b);
    });
    $("magnifier").setAttribute("aria-pressed", String(state.loupe));
  }
  // after any change of the state: load what the panels need, then draw (layers: the set of shown layers changed)
  function changed(layers) {
    if (!state.point) return;
    syncControls();
    writeHash();
    if (panelCount() !== state.panels.length) buildPanels();
    var need = neededLayers(), pt = state.point;
    if (layers || need.some(function (n) { return !pt.loaded[n]; })) {
      pt.getAll(need).then(function () { if (state.point === pt) schedule(); }, fail);
    } else schedule();
  }
  function fail(e) { document.body.setAttribute("data-error", String(e)); $("pixel").textContent = String(e); }

  function bind() {
    $("layer-a").addEventListener("change", function (e) { pick("a", e.target.value); });
    $("layer-b").addEventListener("change", function (e) { pick("b", e.target.value); });
    $("mode").addEventListener("change", function (e) { setMode(e.target.value); });
    $("wipe").addEventListener("input", function (e) { state.wipe = e.target.value / 1000; if (state.mode !== "wipe") state.mode = "wipe"; changed(true); });
    $("exposure").addEventListener("input", function (e) { setExposure(parseFloat(e.target.value)); });
    $("scale").addEventListener("input", function (e) { setScale(parseFloat(e.target.value)); });
    $("tonemap").addEventListener("change", function (e) { state.tonemap = e.target.value; changed(); });
    $("flip-button").addEventListener("click", flip);
    $("flip-auto").addEventListener("change", function (e) {
      if (state.timer) { clearInterval(state.timer); state.timer = null; }
      if (e.target.checked) { if (state.mode !== "flip") flip(); state.timer = setInterval(flip, 700); }
    });
    $("reset").addEventListener("click", reset);
    $("fit").addEventListener("click", fit);
    $("one").addEventListener("click", oneToOne);
    $("magnifier").addEventListener("click", toggleLoupe);
    $("help-button").addEventListener("click", KEYS["?"]);
    if ($("point")) $("point").addEventListener("change", function (e) { showPoint(e.target.value); });
    $("exact-open").addEventListener("click", function () { $("exr-file").click(); });
    $("exr-file").addEventListener("change", function (e) { openFiles(e.target.files); });
    var wrap = $("inspector-wrap");  // EXR files dropped on the inspector
    wrap.addEventListener("dragover", function (e) { e.preventDefault(); });
    wrap.addEventListener("drop", function (e) { e.preventDefault(); if (e.dataTransfer.files.length) openFiles(e.dataTransfer.files); });
    if ($("description")) $("description").addEventListener("click", function () { this.classList.toggle("open"); });
    window.addEventListener("hashchange", function () {
      if (location.hash === written) return;
      var stem = readHash(location.hash);
      if (stem && (!state.meta || stem !== state.meta.stem)) showPoint(stem); else changed(true);
    });
    if (window.ResizeObserver) new ResizeObserver(function () { sizePanels(); schedule(); }).observe($("panels"));
  }

  // ------------------------------------------------------------------ sweep points

  function showPoint(stem) {
    var meta = META.points.filter(function (p) { return p.stem === stem; })[0] || META.points[0];
    if (!meta) return;
    document.querySelectorAll("section.point, section.headline").forEach(function (s) { s.hidden = s.getAttribute("data-stem") !== meta.stem; });
    if ($("point")) $("point").value = meta.stem;
    state.requested = meta.stem;
    var pt = points[meta.stem] = points[meta.stem] || new D.Point(meta);
    var names = pt.names();
    var a = names.indexOf(state.a) >= 0 ? pt.original(state.a) : (names.indexOf("local") >= 0 ? "local" : names[0]);
    var b = names.indexOf(state.b) >= 0 ? pt.original(state.b) : (names.indexOf("global") >= 0 ? "global" : names[names.length > 1 ? 1 : 0]);
    var need = [a, b].concat(state.mode === "grid" ? meta.grid : []);
    pt.getAll(need).then(function () {
      if (state.requested !== meta.stem) return;  // the last point asked for wins
      var first = !state.meta;
      state.point = pt; state.meta = meta; state.a = a; state.b = b; state.ready = true; inspecting = null;
      showExact();
      if (first && !state.exposureSet) { state.exposure = meta.display.exposure || 0; }
      buildPicker(); fillSelect($("layer-a"), a); fillSelect($("layer-b"), b); buildPanels();
      changed();
      drawNow();
      if (!window.lightgapReadyMs) window.lightgapReadyMs = performance.now();
      document.body.setAttribute("data-ready", meta.stem);
    }, fail);
  }

  window.lightgapViewer = {
    state: state, draw: drawNow, schedule: schedule, inspect: inspect, show: showPoint, hash: hashOf,
    toImage: function (i, sx, sy) { return toImage(state.panels[i || 0], sx, sy); },
    toScreen: function (i, ix, iy) { return toScreen(state.panels[i || 0], ix, iy); },
    // what panel i shows at image resolution (a wipe composed at its split column): RGBA bytes, row by row
    imagePixels: function (i) {
      var c = contentOf(i || 0), w = state.meta.width, h = state.meta.height;
      if (c.type !== "wipe") return Array.from(new Uint8Array(pictureOf(c).rgba.buffer));
      var L = pictureOf(c, "left").rgba, R = pictureOf(c, "right").rgba, out = new Uint32Array(w * h), split = Math.round(state.wipe * w);
      for (var y = 0; y < h; y++) for (var x = 0; x < w; x++) out[y * w + x] = (x < split ? L : R)[y * w + x];
      return Array.from(new Uint8Array(out.buffer));
    },
    set: function (o) { Object.keys(o).forEach(function (k) { state[k] = o[k]; }); changed(true); return this.settle(); },
    // → Promise, resolved once the layers the panels show are loaded and drawn: the milliseconds the draw took
    settle: function () {
      if (!state.point) return Promise.resolve(0);
      return state.point.getAll(neededLayers()).then(function () { return drawNow(); });
    },
    loadAll: function () { return state.point.getAll(state.point.names()).then(function () { return true; }); }
  };
  bind();
  showPoint(readHash(location.hash) || (META.points[0] && META.points[0].stem));
})(window.LIGHTGAP = window.LIGHTGAP || {});
