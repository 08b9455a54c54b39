// A minimal OpenEXR writer (scanline, no compression, float channels), so the browser tests know
// the exact floats a file holds without reading it back through prism.
'use strict';
const fs = require('fs');

function attr(name, type, value) {
  const head = Buffer.from(`${name}\0${type}\0`, 'latin1');
  const size = Buffer.alloc(4);
  size.writeInt32LE(value.length);
  return Buffer.concat([head, size, value]);
}

function ints(...v) {
  const b = Buffer.alloc(4 * v.length);
  v.forEach((x, i) => b.writeInt32LE(x, 4 * i));
  return b;
}

function floats(...v) {
  const b = Buffer.alloc(4 * v.length);
  v.forEach((x, i) => b.writeFloatLE(x, 4 * i));
  return b;
}

// channels: {name: Float32Array of width*height}, written in the sorted order EXR requires.
function writeExr(file, width, height, channels) {
  const names = Object.keys(channels).sort();
  const chlist = Buffer.concat([
    ...names.map((n) => Buffer.concat([Buffer.from(`${n}\0`, 'latin1'), ints(2), Buffer.from([0, 0, 0, 0]), ints(1, 1)])),
    Buffer.from([0]),
  ]);
  const header = Buffer.concat([
    ints(20000630, 2),
    attr('channels', 'chlist', chlist),
    attr('compression', 'compression', Buffer.from([0])),
    attr('dataWindow', 'box2i', ints(0, 0, width - 1, height - 1)),
    attr('displayWindow', 'box2i', ints(0, 0, width - 1, height - 1)),
    attr('lineOrder', 'lineOrder', Buffer.from([0])),
    attr('pixelAspectRatio', 'float', floats(1)),
    attr('screenWindowCenter', 'v2f', floats(0, 0)),
    attr('screenWindowWidth', 'float', floats(1)),
    Buffer.from([0]),
  ]);
  const lineBytes = names.length * width * 4;
  const offsets = Buffer.alloc(8 * height);
  const lines = [];
  let at = header.length + offsets.length;
  for (let y = 0; y < height; ++y) {
    offsets.writeBigUInt64LE(BigInt(at), 8 * y);
    const line = Buffer.alloc(8 + lineBytes);
    line.writeInt32LE(y, 0);
    line.writeInt32LE(lineBytes, 4);
    names.forEach((n, c) => {
      for (let x = 0; x < width; ++x) line.writeFloatLE(channels[n][y * width + x], 8 + (c * width + x) * 4);
    });
    lines.push(line);
    at += line.length;
  }
  fs.writeFileSync(file, Buffer.concat([header, offsets, ...lines]));
}

module.exports = {writeExr};
