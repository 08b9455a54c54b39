// What every browser test shares: a real `prism view` process and Debian's Chromium, headless,
// driven by puppeteer-core. One browser per test file; pages are cheap.
'use strict';
const {spawn, execFileSync} = require('child_process');
const fs = require('fs');
const os = require('os');
const path = require('path');

let puppeteer;
try {
  puppeteer = require('puppeteer-core');
} catch (e) {
  throw new Error('puppeteer-core is not installed: run `npm ci` in tests/browser (scripts/test.sh does)');
}

const prism = process.env.PRISM_BINARY || path.resolve(__dirname, '../../build/cli/prism');
const sourceDir = process.env.PRISM_SOURCE_DIR || path.resolve(__dirname, '../..');
const chromium = process.env.CHROMIUM || '/usr/bin/chromium';

function tempDir(name) {
  return fs.mkdtempSync(path.join(os.tmpdir(), `prism-view-${name}-`));
}

// Starts `prism view ARGS` and resolves with {url, port, token, process} once it printed its URL.
function startView(args, options = {}) {
  return new Promise((resolve, reject) => {
    const child = spawn(prism, ['view', ...args], {cwd: options.cwd || sourceDir, stdio: ['ignore', 'pipe', 'pipe']});
    let out = '', err = '';
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/(http:\/\/127\.0\.0\.1:(\d+)\/\?token=([0-9a-f]+))/);
      if (m) resolve({url: m[1], port: Number(m[2]), token: m[3], process: child, stderr: () => err});
    });
    child.stderr.on('data', (d) => { err += d; });
    child.on('exit', (code) => reject(new Error(`prism view exited ${code}: ${err}`)));
  });
}

function stopView(view) {
  return new Promise((resolve) => {
    if (view.process.exitCode !== null) return resolve(view.process.exitCode);
    view.process.removeAllListeners('exit');
    view.process.on('exit', (code, signal) => resolve(code ?? signal));
    view.process.kill('SIGINT');
  });
}

async function launch() {
  return puppeteer.launch({
    executablePath: chromium,
    headless: true,
    // --no-sandbox: the suite runs as root in CI, where Chromium's sandbox refuses to start.
    args: ['--no-sandbox', '--disable-gpu', '--window-size=1400,900'],
    defaultViewport: {width: 1400, height: 900},
  });
}

async function openPage(browser, url) {
  const page = await browser.newPage();
  page.on('pageerror', (e) => console.error('page error:', e.message));
  await page.goto(url);
  await page.waitForSelector('body[data-ready="1"]', {timeout: 30000});
  return page;
}

// Resolves when the page has nothing in flight and its picture is of `node` at >= `version`.
async function waitForPicture(page, node, version = 0) {
  await page.waitForFunction(
    (n, v) => {
      const s = window.prismView, a = s.pictures.a;
      return a && a.node === n && a.version >= v && !s.inFlight && !s.pending && !s.refreshing;
    },
    {timeout: 60000, polling: 100}, node, version);
}

// Resolves when the page shows what the server holds now: its picture, graph and version agree
// and nothing is in flight.
const settled = (page) => page.waitForFunction(() => {
  const s = window.prismView, a = s.pictures.a;
  return a && a.version === s.version && s.graph.version === s.version && !s.inFlight && !s.pending && !s.refreshing;
}, {timeout: 60000, polling: 100});

// Views `node` as A with `layer` picked, and waits until that picture is settled.
async function showLayer(page, node, layer) {
  await clickNode(page, node);
  await waitForPicture(page, node);
  await page.select('#layer', layer);
  await page.waitForFunction((l) => window.prismView.pictures.a.query.layer === l, {polling: 100}, layer);
  await settled(page);
}

async function clickNode(page, name) {
  await page.evaluate((n) => {
    document.querySelector(`#graph g.node[data-node="${n}"]`).dispatchEvent(new MouseEvent('click', {bubbles: true}));
  }, name);
}

// The node's picture at 1:1 with its lights' marks drawn: any mark, or (inFrame) one of a light
// itself, not its aim, within the frame.
async function showLightsAtOneToOne(page, node, inFrame = false) {
  await clickNode(page, node);
  await waitForPicture(page, node);
  await page.click('#one');
  await page.waitForFunction((within) => (window.prismView.lightMarks || []).some((m) => !within || (!m.aim && !m.edge)),
                             {polling: 100}, inFrame);
}

function run(args, options = {}) {
  return execFileSync(prism, args, {cwd: options.cwd || sourceDir, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe']});
}

module.exports = {startView, stopView, launch, openPage, waitForPicture, settled, showLayer, clickNode,
                  showLightsAtOneToOne, run, tempDir, sourceDir, prism};
