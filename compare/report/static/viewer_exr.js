// lightgap viewer, exact values: one pixel of every layer, read from the point's OpenEXR file (compare.exr writes it:
// single part, scanlines, ZIP). The viewer draws from half-float display copies; the inspector reads the float32 values
// of record here, for the chunk of scanlines that holds the inspected pixel only. Over http(s) the file beside the page
// is fetched (a Range request per chunk where the server takes them); from file://, where a fetch of local files fails,
// the user opens it (File.slice reads the chunk). Uncompressed, ZIPS and ZIP chunks are read (the OpenEXR format: a
// zlib stream of the bytes split into even and odd halves, each byte stored as its difference from the one before).
(function (LG) {
  "use strict";
  var MAGIC = 20000630, LINES = {0: 1, 2: 1, 3: 16}, NAMES = {0: "none", 1: "RLE", 2: "ZIPS", 3: "ZIP", 4: "PIZ",
    5: "PXR24", 6: "B44", 7: "B44A", 8: "DWAA", 9: "DWAB", 10: "HTJ2K"};
  var SIZE = {0: 4, 1: 2, 2: 4};  // UINT, HALF, FLOAT
  var ORDER = {R: 0, G: 1, B: 2, A: 3, X: 4, Y: 5, Z: 6};

  function ExrError(message) { var e = new Error(message); e.name = "ExrError"; return e; }

  // a byte source: slice(a, b) → Promise of a Uint8Array of bytes [a, b) (fewer at the end of the file)
  function fileSource(file) {
    return {name: file.name, slice: function (a, b) {
      return file.slice(a, b).arrayBuffer().then(function (buf) { return new Uint8Array(buf); });
    }};
  }
  function urlSource(url) {
    var whole = null;  // a server that answers a Range request with the whole file: kept, and sliced here
    return {name: url, slice: function (a, b) {
      if (whole) return whole.then(function (all) { return all.subarray(a, b); });
      return fetch(url, {headers: {Range: "bytes=" + a + "-" + (b - 1)}}).then(function (r) {
        if (!r.ok) throw ExrError(url + ": HTTP " + r.status);
        if (r.status === 206) return r.arrayBuffer().then(function (buf) { return new Uint8Array(buf); });
        whole = r.arrayBuffer().then(function (buf) { return new Uint8Array(buf); });
        return whole.then(function (all) { return all.subarray(a, b); });
      });
    }};
  }

  function unpredict(t) {  // undo the ZIP predictor and the even/odd split
    for (var i = 1; i < t.length; i++) t[i] = (t[i - 1] + t[i] - 128) & 255;
    var out = new Uint8Array(t.length), half = (t.length + 1) >> 1, o = 0;
    for (var k = 0; o < t.length; k++) { out[o++] = t[k]; if (o < t.length) out[o++] = t[half + k]; }
    return out;
  }

  // the header: attributes, channels, window, compression, and the table of chunk offsets
  function parseHeader(src, bytes) {
    var v = new DataView(bytes.buffer, bytes.byteOffset, bytes.length), p = 8, header = {attributes: {}};
    function need(n) { if (p + n > bytes.length) throw new RangeError("more"); }
    function cstring() {
      var s = p;
      while (true) { need(1); if (bytes[p] === 0) break; p++; }
      var text = new TextDecoder().decode(bytes.subarray(s, p));
      p++;
      return text;
    }
    if (bytes.length < 8 || v.getInt32(0, true) !== MAGIC) throw ExrError(src.name + ": not an OpenEXR file");
    var flags = v.getInt32(4, true);
    if (flags & 0x1a00) throw ExrError(src.name + ": a tiled, deep or multi-part EXR; lightgap's are single-part scanline files");
    while (true) {
      var name = cstring();
      if (!name) break;
      var type = cstring();
      need(4);
      var size = v.getInt32(p, true), at = p + 4;
      p = at;
      need(size);
      if (type === "chlist") {
        header.channels = [];
        var q = at;
        while (bytes[q] !== 0) {
          var e = q; while (bytes[e] !== 0) e++;
          var cname = new TextDecoder().decode(bytes.subarray(q, e)), c = e + 1;
          var ptype = v.getInt32(c, true), xs = v.getInt32(c + 8, true), ys = v.getInt32(c + 12, true);
          if (xs !== 1 || ys !== 1) throw ExrError(src.name + ": channel " + cname + " is subsampled");
          if (!(ptype in SIZE)) throw ExrError(src.name + ": channel " + cname + " has pixel type " + ptype);
          header.channels.push({name: cname, type: ptype});
          q = c + 16;
        }
      } else if (type === "compression") header.compression = bytes[at];
      else if (name === "dataWindow" && type === "box2i") {
        header.window = [v.getInt32(at, true), v.getInt32(at + 4, true), v.getInt32(at + 8, true), v.getInt32(at + 12, true)];
      } else if (type === "string") header.attributes[name] = new TextDecoder().decode(bytes.subarray(at, at + size));
      p = at + size;
    }
    if (!header.channels || !header.window || header.compression === undefined) throw ExrError(src.name + ": the header lacks channels, dataWindow or compression");
    if (!(header.compression in LINES)) {
      throw ExrError(src.name + ": " + (NAMES[header.compression] || "compression " + header.compression) +
                     " compression; lightgap writes ZIP (ZIPS and uncompressed files are read too)");
    }
    var w = header.window;
    header.width = w[2] - w[0] + 1; header.height = w[3] - w[1] + 1;
    header.lines = LINES[header.compression];
    var chunks = Math.ceil(header.height / header.lines);
    need(8 * chunks);
    header.offsets = [];
    for (var i = 0; i < chunks; i++) header.offsets.push(v.getUint32(p + 8 * i, true) + 4294967296 * v.getUint32(p + 8 * i + 4, true));
    header.end = p + 8 * chunks;
    header.bytesPerLine = header.channels.reduce(function (s, c) { return s + SIZE[c.type] * header.width; }, 0);
    return header;
  }
  function readHeader(src, n) {  // the first n bytes, twice as many while the header runs past them
    return src.slice(0, n).then(function (bytes) {
      try { return parseHeader(src, bytes); } catch (e) {
        if (e instanceof RangeError && bytes.length === n) return readHeader(src, 2 * n);
        throw e instanceof RangeError ? ExrError(src.name + ": the file ends inside its header") : e;
      }
    });
  }

  // the layers, as compare.exr groups channels: NAME.R/G/B (or X/Y/Z, or one channel), in R, G, B, A, X, Y, Z order
  function layersOf(channels) {
    var out = {};
    channels.forEach(function (c, i) {
      var dot = c.name.lastIndexOf("."), layer = dot < 0 ? "" : c.name.slice(0, dot), part = c.name.slice(dot + 1);
      (out[layer] = out[layer] || []).push({index: i, part: part, type: c.type});
    });
    Object.keys(out).forEach(function (k) {
      out[k].sort(function (a, b) { return (a.part in ORDER ? ORDER[a.part] : 99) - (b.part in ORDER ? ORDER[b.part] : 99) || (a.part < b.part ? -1 : 1); });
    });
    return out;
  }

  function Reader(src, header) {
    this.src = src; this.header = header; this.attributes = header.attributes; this.width = header.width;
    this.height = header.height; this.layers = layersOf(header.channels); this.cache = {}; this.recent = [];
    var off = 0, self = this;
    this.channelOffset = header.channels.map(function (c) { var o = off; off += SIZE[c.type] * self.width; return o; });
  }
  Reader.prototype.chunk = function (k) {  // → Promise of chunk k's pixels, uncompressed
    var self = this, h = this.header;
    if (this.cache[k]) return this.cache[k];
    var start = h.offsets[k], stop = k + 1 < h.offsets.length ? h.offsets[k + 1] : start + 8 + h.lines * h.bytesPerLine + 65536;
    var lines = Math.min(h.lines, h.height - k * h.lines), expected = lines * h.bytesPerLine;
    var p = this.src.slice(start, stop).then(function (bytes) {
      if (bytes.length < 8) throw ExrError(self.src.name + ": chunk " + k + " lies beyond the end of the file");
      var v = new DataView(bytes.buffer, bytes.byteOffset, bytes.length), size = v.getInt32(4, true);
      if (v.getInt32(0, true) !== h.window[1] + k * h.lines || size < 0 || 8 + size > bytes.length) {
        throw ExrError(self.src.name + ": chunk " + k + " is damaged");
      }
      var data = bytes.slice(8, 8 + size);
      if (h.compression === 0 || size === expected) return data;  // stored as is (ZIP keeps what would not shrink)
      return LG.data.inflate(data).then(unpredict, function (e) {
        throw ExrError(self.src.name + ": chunk " + k + " does not inflate (" + (e.message || e) + ")");
      });
    }).then(function (pixels) {
      if (pixels.length !== expected) throw ExrError(self.src.name + ": chunk " + k + " holds " + pixels.length + " bytes, not " + expected);
      return pixels;
    });
    this.cache[k] = p;
    this.recent.push(k);
    if (this.recent.length > 8) delete this.cache[this.recent.shift()];
    p.catch(function () { delete self.cache[k]; });
    return p;
  };
  Reader.prototype.pixel = function (x, y) {  // → Promise of {layer: [values in channel order]} at pixel (x, y)
    var self = this, h = this.header, line = y, k = Math.floor(line / h.lines);
    if (x < 0 || y < 0 || x >= h.width || y >= h.height) return Promise.reject(ExrError("pixel (" + x + ", " + y + ") is outside the image"));
    return this.chunk(k).then(function (pixels) {
      var v = new DataView(pixels.buffer, pixels.byteOffset, pixels.length), row = (line - k * h.lines) * h.bytesPerLine, out = {};
      Object.keys(self.layers).forEach(function (name) {
        out[name] = self.layers[name].map(function (c) {
          var at = row + self.channelOffset[c.index] + SIZE[c.type] * x;
          if (c.type === 2) return v.getFloat32(at, true);
          if (c.type === 0) return v.getUint32(at, true);
          return LG.data.halfToFloat(v.getUint16(at, true));
        });
        out[name].types = self.layers[name].map(function (c) { return c.type; });
      });
      return out;
    });
  };

  function open(src) { return readHeader(src, 65536).then(function (h) { return new Reader(src, h); }); }

  LG.exr = {openFile: function (file) { return open(fileSource(file)); },
            openUrl: function (url) { return open(urlSource(url)); }, ExrError: ExrError};
})(window.LIGHTGAP = window.LIGHTGAP || {});
