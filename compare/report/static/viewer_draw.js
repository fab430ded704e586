// lightgap viewer, drawing: every layer kind and error view as 8-bit RGBA, through 65 536-entry lookup tables; colour bars.
// Values are looked up by the bits of their nearest half float (relative step 2⁻¹¹, far below one 8-bit level),
// so a slider move rebuilds one table (≤ 31 744 evaluations) and does one typed-array lookup per pixel.
// Display model (as compare.metrics.DisplayModel): radiance × 2^EV → tone mapper → sRGB OETF → 8 bit; exposure and
// tone mapping apply to radiance only. Signed layers and B − A: luminance, blue–white–red, symmetric ±S (red > 0:
// the reference brighter, local too dark); standard errors and error views: magma over [0, E]; metric maps: magma
// over their range; significance: three classes; depth: magma; ids: a palette; normals: (n + 1)/2.
(function (LG) {
  "use strict";
  var D = LG.data, HALF = D.halfTable(), SRGB = srgbTable();

  function srgbTable() {  // SRGB[q] = round(255 · srgb(q / 65535)), 8-bit sRGB of display-linear q/65535: it only
    var out = new Uint8Array(65536), level = function (q) { return Math.round(255 * srgb(q / 65535)); }, from = 0;
    for (var k = 1; k <= 255; k++) {  // grows, so each level's first q is found by bisection (4 080 evaluations)
      var lo = from, hi = 65536;
      while (lo < hi) { var mid = (lo + hi) >> 1; if (level(mid) >= k) hi = mid; else lo = mid + 1; }
      out.fill(k - 1, from, lo);
      from = lo;
    }
    out.fill(255, from);
    return out;
  }

  function srgb(v) {  // IEC 61966-2-1 transfer function, display-linear [0, 1] → encoded [0, 1]
    v = v <= 0 ? 0 : (v >= 1 ? 1 : v);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
  }
  function tone(x, op) {
    if (!(x > 0)) return 0;
    if (x === Infinity) return 1;
    if (op === "clip") return x > 1 ? 1 : x;
    if (op === "reinhard") return x / (1 + x);
    x = 0.6 * x;  // ACES, Narkowicz's fit on 0.6·x, clamped to [0, 1]
    var y = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
    return y > 1 ? 1 : (y < 0 ? 0 : y);
  }
  function pack(c) { return 0xff000000 | (c[2] << 16) | (c[1] << 8) | c[0]; }  // RGBA bytes as one int32
  function packTable(table) { return Int32Array.from(table.map(pack)); }

  var tables = {};  // memo: key → lookup table
  function memo(key, make) {
    if (!tables[key]) {
      var keys = Object.keys(tables);
      if (keys.length > 24) delete tables[keys[0]];
      tables[key] = make();
    }
    return tables[key];
  }
  // half bits → 8-bit sRGB level of the tone-mapped exposed radiance (the transfer function from a table in steps
  // of 1/65535 of display-linear light: at most 0.05 of an 8-bit level from the formula)
  function radianceLut(gain, op) {
    return memo("rad|" + gain + "|" + op, function () {
      var lut = new Uint8Array(65536);
      for (var h = 1; h < 0x7c00; h++) lut[h] = SRGB[Math.round(tone(gain * HALF[h], op) * 65535)];
      lut[0x7c00] = 255;  // +inf; NaN and negative values stay black
      return lut;
    });
  }
  function colourLut(key, colours, t) {  // half bits → packed RGBA of colours[t(value) ∈ [0, 1]], NaN grey
    return memo(key, function () {
      var lut = new Int32Array(65536), grey = pack([128, 128, 128]), n = colours.length - 1;
      for (var h = 0; h < 65536; h++) {
        var x = t(HALF[h]);
        lut[h] = x !== x ? grey : colours[Math.round((x < 0 ? 0 : (x > 1 ? 1 : x)) * n)];
      }
      return lut;
    });
  }

  function Painter(meta) {
    this.magma = packTable(meta.colourmaps.magma);
    this.rdbu = packTable(meta.colourmaps.rdbu);
    this.palette = packTable(meta.palette);
    this.classes = [this.rdbu[0], this.rdbu[128], this.rdbu[255]];
  }
  Painter.prototype.signedLut = function (limit) {
    var l = limit > 0 ? limit : 1;
    return colourLut("signed|" + l, this.rdbu, function (v) { return 0.5 + 0.5 * v / l; });
  };
  Painter.prototype.rangeLut = function (lo, hi, black) {
    var span = (hi - lo) || 1;
    return colourLut("range|" + lo + "|" + hi + "|" + !!black, this.magma, black
      ? function (v) { return v > 0 ? (v - lo) / span : -1; } : function (v) { return (v - lo) / span; });
  };
  Painter.prototype.logLut = function (lo, hi) {
    var a = Math.log(lo), b = Math.log(hi) - a || 1;
    return colourLut("log|" + lo + "|" + hi, this.magma, function (v) { return v > 0 ? (Math.log(v) - a) / b : 0; });
  };

  // the pixel runs [start, end) to draw: every pixel, or the columns [x0, x1) of each row (cols = [x0, x1, width])
  function runs(n, cols, each) {
    if (!cols || (cols[0] <= 0 && cols[1] >= cols[2])) { each(0, n); return; }
    for (var row = 0; row < n; row += cols[2]) each(row + cols[0], row + cols[1]);
  }
  function radiance(hb, lut, out, cols) {  // one lookup per channel, the RGBA bytes of a pixel written as one int32
    runs(out.length, cols, function (i, end) {
      for (var j = 3 * i; i < end; i++, j += 3) out[i] = -16777216 | (lut[hb[j + 2]] << 16) | (lut[hb[j + 1]] << 8) | lut[hb[j]];
    });
    return out;
  }
  // the picture of one layer as the viewer shows it: packed RGBA, one int32 per pixel (into ``out`` if given; of
  // radiance and scalar layers only the columns ``cols`` = [x0, x1, width] when given, of the others every pixel)
  Painter.prototype.layer = function (layer, s, out, cols) {
    var n = layer.values.length / layer.channels, k = layer.kind, i;
    out = out || new Int32Array(n);
    if (k === "radiance") {
      return radiance(layer.halves || (layer.halves = D.halves(layer.values)), radianceLut(Math.pow(2, s.exposure), s.tonemap), out, cols);
    }
    if (k === "id") {
      var p = this.palette, m = p.length - 1, v = layer.values;
      for (i = 0; i < n; i++) out[i] = v[i] === 0 ? p[0] : p[1 + (v[i] - 1) % m];
      return out;
    }
    if (k === "normal") {
      var nv = layer.values;
      for (i = 0; i < n; i++) {
        var c = [0, 1, 2].map(function (ch) { var x = Math.round(255 * (0.5 + 0.5 * nv[3 * i + ch])); return x < 0 ? 0 : (x > 255 ? 255 : x); });
        out[i] = pack(c);
      }
      return out;
    }
    if (k === "significance") {
      var sv = layer.values, cl = this.classes;
      for (i = 0; i < n; i++) out[i] = sv[i] > 0 ? cl[2] : (sv[i] < 0 ? cl[0] : cl[1]);
      return out;
    }
    return this.scalar(layer.scalarHalves || (layer.scalarHalves = D.halves(D.scalar(layer))), this.lutFor(layer, s), out, cols);
  };
  Painter.prototype.scalar = function (hb, lut, out, cols) {
    out = out || new Int32Array(hb.length);
    runs(hb.length, cols, function (i, end) { for (; i < end; i++) out[i] = lut[hb[i]]; });
    return out;
  };
  Painter.prototype.lutFor = function (layer, s) {  // the colour table of a scalar layer kind
    var r = this.range(layer, s);
    if (layer.kind === "signed") return this.signedLut(r[1]);
    return this.rangeLut(r[0], r[1], layer.kind === "depth");
  };
  Painter.prototype.range = function (layer, s) {  // [low, high] of what a scalar layer shows, as its colour bar says
    var d = s.display, f = Math.pow(2, s.scale);
    if (layer.kind === "signed") return [-d.signed_limit * f, d.signed_limit * f];
    if (layer.kind === "error") return [0, d.error_max * f];
    if (layer.kind === "metric") { var m = (d.metric_ranges || {})[layer.name] || [0, 1]; return [m[0], m[1]]; }
    if (layer.kind === "depth") return d.depth_range || [0, 1];
    return [0, 1];
  };

  // the error views between A (test) and B (reference): one value per pixel
  var VIEWS = {
    diff: {title: "difference B − A", signed: true},
    abs: {title: "|A − B|", f: function (a, b) { return Math.abs(a - b); }},
    sq: {title: "(A − B)²", f: function (a, b) { return (a - b) * (a - b); }},
    relabs: {title: "|A − B| / (|B| + ε)", f: function (a, b, e) { return Math.abs(a - b) / (Math.abs(b) + e); }},
    relsq: {title: "(A − B)² / (B² + ε)", f: function (a, b, e) { return (a - b) * (a - b) / (b * b + e); }}
  };
  // per channel, then the mean over the channels (the metrics' convention); B − A on the luminance
  function errorMap(mode, A, B, eps) {
    var n = A.values.length / A.channels, out = new Float32Array(n), i;
    if (mode === "diff") {
      var ya = D.scalar(A), yb = D.scalar(B);
      for (i = 0; i < n; i++) out[i] = yb[i] - ya[i];
      return out;
    }
    var f = VIEWS[mode].f, c = Math.min(A.channels, B.channels), a = A.values, b = B.values;
    for (i = 0; i < n; i++) {
      var sum = 0;
      for (var ch = 0; ch < c; ch++) sum += f(a[A.channels * i + ch], b[B.channels * i + ch], eps);
      out[i] = sum / c;
    }
    return out;
  }

  // ------------------------------------------------------------------ colour bars (DOM)

  function fmt(v) {  // three significant digits, a true minus sign
    if (v === undefined || v === null || !isFinite(v)) return String(v);
    if (v === 0) return "0";
    var a = Math.abs(v), s = (a >= 1e-3 && a < 1e5) ? String(Number(v.toPrecision(3))) : v.toExponential(2);
    return s.replace("-", "−");
  }
  function bar(table, lo, hi, text, extra) {
    var span = document.createElement("span"), c = document.createElement("canvas"), l = document.createElement("span"),
      r = document.createElement("span"), t = document.createElement("span");
    span.className = "bar"; span.setAttribute("data-lo", String(lo)); span.setAttribute("data-hi", String(hi));
    c.width = 256; c.height = 1;
    var im = c.getContext("2d").createImageData(256, 1);
    new Uint32Array(im.data.buffer).set(table.length === 256 ? table : table.slice(0, 256));
    c.getContext("2d").putImageData(im, 0, 0);
    l.textContent = extra && extra.left ? extra.left : fmt(lo);
    r.textContent = extra && extra.right ? extra.right : fmt(hi);
    t.textContent = text;
    span.appendChild(l); span.appendChild(c); span.appendChild(r); span.appendChild(t);
    return span;
  }
  Painter.prototype.legendOfClasses = function (text) {  // the three classes of a significance map
    var span = document.createElement("span");
    span.className = "bar classes";
    [["significantly < 0 (blue)", this.classes[0]], ["within the noise", this.classes[1]], ["significantly > 0 (red)", this.classes[2]]]
      .forEach(function (c) {
        var s = document.createElement("span"), sw = document.createElement("i"), v = c[1];
        sw.className = "class-swatch";
        sw.style.background = "rgb(" + (v & 255) + "," + ((v >>> 8) & 255) + "," + ((v >>> 16) & 255) + ")";
        s.appendChild(sw); s.appendChild(document.createTextNode(c[0] + "  "));
        span.appendChild(s);
      });
    span.appendChild(document.createTextNode(text));
    return span;
  };

  LG.draw = {Painter: Painter, VIEWS: VIEWS, errorMap: errorMap, srgb: srgb, tone: tone, pack: pack, fmt: fmt, bar: bar};
})(window.LIGHTGAP = window.LIGHTGAP || {});
