// Pictures as the page holds them (RGBA bytes) and as prism run writes them (PNG, decoded by the
// browser the page runs in, so both go through the same decoder).
'use strict';
const fs = require('fs');

async function pngPixels(page, file) {
  const data = fs.readFileSync(file).toString('base64');
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.width;
    c.height = img.height;
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    return {width: img.width, height: img.height, pixels: Array.from(ctx.getImageData(0, 0, img.width, img.height).data)};
  }, data);
}

// The largest difference of two RGBA byte arrays over R, G and B (alpha is 255 in both).
function worstDifference(a, b) {
  if (a.length !== b.length) throw new Error(`pictures of ${a.length / 4} and ${b.length / 4} pixels`);
  let worst = 0;
  for (let i = 0; i < a.length; ++i) if (i % 4 !== 3) worst = Math.max(worst, Math.abs(a[i] - b[i]));
  return worst;
}

module.exports = {pngPixels, worstDifference};
