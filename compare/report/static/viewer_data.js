// lightgap viewer, data: a sweep point's layers, loaded when needed (compare.report.payload): the display copies, half
// floats but for the standard errors (float32, as stored) and the integer layers; the exact float32 values of every
// layer are the EXR's (viewer_exr.js).
// Under file:// a fetch of local files fails, so each layer arrives as data/STEM.LAYER.js through a <script> tag: ASCII
// text, two characters of 93 per 13 bits, of a zlib stream of the little-endian values, their bytes grouped by position.
// "alias" layers share another layer's values, a chunk with "xor" holds its bits XOR another's; "derived" ones are
// summed from their terms' display copies as the pipeline summed the exact ones (float64, left to right, rounded once
// to float32), a sum the writer checked bit for bit on the exact values.
(function (LG) {
  "use strict";
  var INDEX = new Int16Array(128);  // character code → its place in the 93 characters (printable ASCII but " and \)
  (function () { for (var c = 0x20, i = 0; c < 0x7f; c++) if (c !== 0x22 && c !== 0x5c) INDEX[c] = i++; })();
  var SIZES = {f32: 4, f16: 2, u32: 4, u16: 2, u8: 1, i8: 1};
  var W709 = [0.2126, 0.7152, 0.0722];

  var PAIR = new Uint16Array(128 * 128);  // two characters (first + 128·second) → the 13 bits they hold
  (function () { for (var a = 0; a < 128; a++) for (var b = 0; b < 128; b++) PAIR[a + 128 * b] = INDEX[a] + 93 * INDEX[b]; })();
  function unpack(text, nbytes) {  // 13 bits per pair of characters, least significant first
    var out = new Uint8Array(nbytes), n = text.length, blocks = Math.min(Math.floor(n / 16), Math.floor(nbytes / 13));
    var o = 0, i = 0, acc = 0, nb = 0, t = text, g0, g1, g2, g3, g4, g5, g6, g7;
    for (var b = 0; b < blocks; b++, i += 16, o += 13) {  // 16 characters: 8 groups of 13 bits, 13 bytes
      g0 = PAIR[t.charCodeAt(i) | (t.charCodeAt(i + 1) << 7)]; g1 = PAIR[t.charCodeAt(i + 2) | (t.charCodeAt(i + 3) << 7)];
      g2 = PAIR[t.charCodeAt(i + 4) | (t.charCodeAt(i + 5) << 7)]; g3 = PAIR[t.charCodeAt(i + 6) | (t.charCodeAt(i + 7) << 7)];
      g4 = PAIR[t.charCodeAt(i + 8) | (t.charCodeAt(i + 9) << 7)]; g5 = PAIR[t.charCodeAt(i + 10) | (t.charCodeAt(i + 11) << 7)];
      g6 = PAIR[t.charCodeAt(i + 12) | (t.charCodeAt(i + 13) << 7)]; g7 = PAIR[t.charCodeAt(i + 14) | (t.charCodeAt(i + 15) << 7)];
      out[o] = g0; out[o + 1] = (g0 >> 8) | (g1 << 5); out[o + 2] = g1 >> 3; out[o + 3] = (g1 >> 11) | (g2 << 2);
      out[o + 4] = (g2 >> 6) | (g3 << 7); out[o + 5] = g3 >> 1; out[o + 6] = (g3 >> 9) | (g4 << 4); out[o + 7] = g4 >> 4;
      out[o + 8] = (g4 >> 12) | (g5 << 1); out[o + 9] = (g5 >> 7) | (g6 << 6); out[o + 10] = g6 >> 2;
      out[o + 11] = (g6 >> 10) | (g7 << 3); out[o + 12] = g7 >> 5;
    }
    for (; i + 1 < n && o < nbytes; i += 2) {  // the rest, a pair at a time
      acc |= PAIR[t.charCodeAt(i) | (t.charCodeAt(i + 1) << 7)] << nb;
      nb += 13;
      while (nb >= 8 && o < nbytes) { out[o++] = acc & 255; acc >>>= 8; nb -= 8; }
    }
    return out;
  }
  function inflate(bytes) {  // → Promise of the zlib stream's bytes (the browser's own decompressor)
    var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Response(stream).arrayBuffer().then(function (b) { return new Uint8Array(b); });
  }
  function unshuffle(planes, size) {  // the bytes regrouped by value again (little-endian, as typed arrays here are)
    if (size === 1) return planes;
    var n = planes.length / size, out = new Uint8Array(planes.length);
    if (size === 4 && n === Math.floor(n)) {  // four bytes a value: one 32-bit store each
      var w = new Uint32Array(out.buffer), p0 = planes.subarray(0, n), p1 = planes.subarray(n, 2 * n),
        p2 = planes.subarray(2 * n, 3 * n), p3 = planes.subarray(3 * n, 4 * n);
      for (var j = 0; j < n; j++) w[j] = (p0[j] | (p1[j] << 8) | (p2[j] << 16) | (p3[j] << 24)) >>> 0;
      return out;
    }
    for (var k = 0; k < size; k++) {
      var base = k * n;
      for (var i = 0; i < n; i++) out[i * size + k] = planes[base + i];
    }
    return out;
  }
  function undelta(planes, size) {  // each byte of a plane was stored as its difference from the one before it
    var n = planes.length / size;
    for (var k = 0; k < size; k++) {
      for (var i = k * n + 1, end = (k + 1) * n; i < end; i++) planes[i] = (planes[i] + planes[i - 1]) & 255;
    }
    return planes;
  }
  function halfToFloat(h) {
    var s = (h & 0x8000) ? -1 : 1, e = (h >> 10) & 0x1f, f = h & 0x3ff;
    if (e === 0) return s * Math.pow(2, -24) * f;
    if (e === 31) return f ? NaN : s * Infinity;
    return s * Math.pow(2, e - 15) * (1 + f / 1024);
  }
  var HALF = null;
  function halfTable() {  // every half float's value (halfToFloat) by its bits, built from bits once: no Math.pow
    if (HALF) return HALF;
    var out = new Float32Array(65536), bits = new Uint32Array(out.buffer);
    for (var h = 0; h < 65536; h++) {
      var sign = (h & 0x8000) << 16, e = (h >> 10) & 0x1f, f = h & 0x3ff;
      if (e === 0) out[h] = (sign ? -f : f) * 5.9604644775390625e-8;  // subnormal: f · 2⁻²⁴, exact
      else bits[h] = (sign | (e === 31 ? 0x7f800000 : (e + 112) << 23) | (f << 13)) >>> 0;
    }
    return (HALF = out);
  }
  // float32 values → the bits of the nearest half floats (round to nearest even): what the colour lookups index
  function halves(src) {
    var u = new Uint32Array(src.buffer, src.byteOffset, src.length), out = new Uint16Array(src.length);
    for (var i = 0; i < u.length; i++) {
      var x = u[i], sign = (x >>> 16) & 0x8000, e = (x >>> 23) & 0xff, m = x & 0x7fffff, he = e - 112;
      if (e === 255) { out[i] = sign | 0x7c00 | (m ? 0x200 : 0); continue; }
      if (he >= 31) { out[i] = sign | 0x7c00; continue; }
      if (he <= 0) {
        if (he < -10) { out[i] = sign; continue; }
        var mm = m | 0x800000, shift = 14 - he, hm = mm >>> shift, rem = mm & ((1 << shift) - 1), half = 1 << (shift - 1);
        if (rem > half || (rem === half && (hm & 1))) hm++;
        out[i] = sign | hm;
        continue;
      }
      var h = sign | (he << 10) | (m >>> 13), r = m & 0x1fff;
      if (r > 0x1000 || (r === 0x1000 && (h & 1))) h++;
      out[i] = h;
    }
    return out;
  }
  function typed(dtype, bytes, n) {
    if (dtype === "f32") return new Float32Array(bytes.buffer, bytes.byteOffset, n);
    if (dtype === "u32") return new Uint32Array(bytes.buffer, bytes.byteOffset, n);
    if (dtype === "u16") return Uint32Array.from(new Uint16Array(bytes.buffer, bytes.byteOffset, n));
    if (dtype === "u8") return Uint32Array.from(bytes.subarray(0, n));
    if (dtype === "i8") return Float32Array.from(new Int8Array(bytes.buffer, bytes.byteOffset, n));
    var h = new Uint16Array(bytes.buffer, bytes.byteOffset, n), out = new Float32Array(n), lut = halfTable();
    for (var i = 0; i < n; i++) out[i] = lut[h[i]];
    return out;
  }
  function xor(bytes, base) {  // a chunk stored as its bits XOR those of another chunk of its type: its own bits
    var u = new Uint32Array(bytes.buffer, bytes.byteOffset, bytes.length >> 2),
      b = new Uint32Array(base.buffer, base.byteOffset, base.length >> 2);
    for (var i = 0; i < u.length; i++) u[i] ^= b[i];
    for (var j = u.length << 2; j < bytes.length; j++) bytes[j] ^= base[j];
    return bytes;
  }
  // Σ c_i·x_i in doubles, left to right (±1: an addition or subtraction), rounded once to float32 (the store)
  function combine(terms, sources, n) {
    var out = new Float32Array(n), x0 = sources[0], c0 = terms[0][1], k = terms.length;
    for (var i = 0; i < n; i++) {
      var acc = x0[i];
      if (c0 === -1) acc = -acc; else if (c0 !== 1) acc = acc * c0;
      for (var j = 1; j < k; j++) {
        var c = terms[j][1], x = sources[j][i];
        if (c === 1) acc = acc + x; else if (c === -1) acc = acc - x; else acc = acc + c * x;
      }
      out[i] = acc;
    }
    return out;
  }

  // ------------------------------------------------------------------ script loading (works from file://)

  function chunkUrl(file) { return file.split("/").map(encodeURIComponent).join("/"); }
  function loadChunk(file, key) {  // → Promise of the chunk's text
    return new Promise(function (resolve, reject) {
      var s = document.createElement("script");
      s.src = chunkUrl(file);
      s.onload = function () {
        var store = window.LIGHTGAP_CHUNKS || {}, text = store[key];
        delete store[key];
        s.remove();
        if (typeof text !== "string") reject(new Error(file + " holds no data for " + key)); else resolve(text);
      };
      s.onerror = function () { s.remove(); reject(new Error("cannot load " + file)); };
      document.head.appendChild(s);
    });
  }

  // ------------------------------------------------------------------ a sweep point

  function Point(meta) {
    this.meta = meta;
    this.n = meta.width * meta.height;
    this.entries = {};
    this.promises = {};
    this.loaded = {};
    this.bits = {};  // a chunk's own bytes (little-endian values), which a chunk stored with "xor" combines with
    var self = this;
    meta.layers.forEach(function (e) { self.entries[e.name] = e; });
  }
  Point.prototype.names = function () { return this.meta.layers.map(function (e) { return e.name; }); };
  Point.prototype.original = function (name) {  // an alias's original layer
    var e = this.entries[name];
    while (e && e.form === "alias") e = this.entries[e.of];
    return e ? e.name : name;
  };
  Point.prototype.aliases = function (name) {
    var self = this;
    return this.meta.layers.filter(function (e) { return e.form === "alias" && self.original(e.name) === name; })
      .map(function (e) { return e.name; });
  };
  Point.prototype.get = function (name) {  // → Promise of the layer {name, kind, channels, values, entry}
    var self = this, e = this.entries[name], bits = this.bits;
    if (!e) return Promise.reject(new Error("no layer " + name));
    if (this.promises[name]) return this.promises[name];
    var values;
    if (e.form === "alias") values = this.get(e.of).then(function (l) { return l.values; });
    else if (e.form === "derived") {
      values = Promise.all(e.terms.map(function (t) { return self.get(t[0]); })).then(function (src) {
        return combine(e.terms, src.map(function (l) { return l.values; }), self.n * e.channels);
      });
    } else {
      values = loadChunk(e.file, this.meta.stem + "/" + name).then(function (text) {
        return inflate(unpack(text, e.bytes));
      }).then(function (planes) {
        if (e.codec && e.codec.indexOf("delta") >= 0) undelta(planes, SIZES[e.dtype]);
        var bytes = unshuffle(planes, SIZES[e.dtype]);
        if (bytes === planes) bytes = planes.slice();
        bits[name] = bytes;
        return e.xor ? self.get(e.xor).then(function () { return xor(bytes, bits[e.xor]); }) : bytes;
      }).then(function (bytes) { return typed(e.dtype, bytes, self.n * e.channels); });
    }
    this.promises[name] = values.then(function (v) {
      var layer = {name: name, kind: e.kind, channels: e.channels, values: v, entry: e}, o = self.entries[self.original(name)];
      if (o.form === "chunk" && o.dtype === "f16") {  // the half floats the colour lookups index: the chunk's own bits
        var b = bits[o.name];
        layer.halves = new Uint16Array(b.buffer, b.byteOffset, v.length);
      }
      self.loaded[name] = layer;
      return layer;
    });
    return this.promises[name];
  };
  Point.prototype.getAll = function (names) {
    var self = this;
    return Promise.all(names.map(function (n) { return self.get(n); }));
  };

  // one value per pixel: the Rec. 709 luminance of a 3-channel layer, the value of a 1-channel one
  function scalar(layer) {
    if (layer.scalar) return layer.scalar;
    var v = layer.values, n = v.length / layer.channels, out;
    if (layer.channels === 1) out = v instanceof Float32Array ? v : Float32Array.from(v);
    else {
      out = new Float32Array(n);
      for (var i = 0; i < n; i++) out[i] = W709[0] * v[3 * i] + W709[1] * v[3 * i + 1] + W709[2] * v[3 * i + 2];
    }
    layer.scalar = out;
    return out;
  }
  function percentile(values, q, abs) {  // robust percentile of the finite (non-zero) values, from ≤ 65536 samples
    var n = values.length, step = Math.max(1, Math.floor(n / 65536)), v = [];
    for (var i = 0; i < n; i += step) {
      var x = abs ? Math.abs(values[i]) : values[i];
      if (isFinite(x) && x > 0) v.push(x);
    }
    if (!v.length) return 1;
    v.sort(function (a, b) { return a - b; });
    return v[Math.min(v.length - 1, Math.floor(q * (v.length - 1)))];
  }

  LG.data = {Point: Point, halves: halves, halfToFloat: halfToFloat, halfTable: halfTable, inflate: inflate, scalar: scalar, percentile: percentile,
             combine: combine, unpack: unpack, W709: W709};
})(window.LIGHTGAP = window.LIGHTGAP || {});
