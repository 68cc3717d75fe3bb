#!/usr/bin/env node
// node tools/threejs/check_glb.js MODEL.glb [--t SECONDS] [--screenshot OUT.png] [--chromium PATH]
// Serves this folder and MODEL.glb on 127.0.0.1 (a free port), opens index.html in headless
// Chromium (software WebGL: SwiftShader), prints the page's JSON result (animations, duration,
// skinned meshes, world joint positions at t) on stdout; with --screenshot also saves a PNG of
// the rendered figure. Exit 0 when the page reported status "ok", else 1.
'use strict';
const http = require('http');
const fs = require('fs');
const os = require('os');
const path = require('path');
const { execFileSync, spawnSync } = require('child_process');

const args = process.argv.slice(2);
if (!args.length) { console.error('usage: check_glb.js MODEL.glb [--t S] [--screenshot OUT.png]'); process.exit(2); }
const glb = path.resolve(args[0]);
let t = 1.0, shot = null, chromium = process.env.CHROMIUM || 'chromium';
for (let i = 1; i < args.length; i++) {
  if (args[i] === '--t') t = parseFloat(args[++i]);
  else if (args[i] === '--screenshot') shot = path.resolve(args[++i]);
  else if (args[i] === '--chromium') chromium = args[++i];
}
const root = __dirname;
const types = { '.html': 'text/html', '.js': 'text/javascript', '.glb': 'model/gltf-binary', '.json': 'application/json' };

const server = http.createServer((req, res) => {
  const url = decodeURIComponent(req.url.split('?')[0]);
  let file = url === '/model.glb' ? glb : path.join(root, path.normalize(url === '/' ? '/index.html' : url));
  if (url !== '/model.glb' && !file.startsWith(root)) { res.writeHead(403); res.end(); return; }
  fs.readFile(file, (err, data) => {
    if (err) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream' });
    res.end(data);
  });
});

server.listen(0, '127.0.0.1', () => {
  const port = server.address().port;
  const url = `http://127.0.0.1:${port}/index.html?t=${t}`;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'df-chromium-'));
  const common = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    `--user-data-dir=${profile}`, '--window-size=640,480', '--virtual-time-budget=20000'];
  const run = (extra) => new Promise((resolve) => {
    const { spawn } = require('child_process');
    const p = spawn(chromium, [...common, ...extra, url], { stdio: ['ignore', 'pipe', 'pipe'] });
    let out = '', err = '';
    p.stdout.on('data', (d) => { out += d; });
    p.stderr.on('data', (d) => { err += d; });
    const timer = setTimeout(() => p.kill('SIGKILL'), 90000);
    p.on('close', (code) => { clearTimeout(timer); resolve({ code, out, err }); });
  });
  (async () => {
    let ok = false;
    try {
      const dom = await run(['--dump-dom']);
      const m = dom.out.match(/<pre id="result">([\s\S]*?)<\/pre>/);
      const text = m ? m[1].replace(/&quot;/g, '"').replace(/&amp;/g, '&').replace(/&lt;/g, '<').replace(/&gt;/g, '>') : '';
      let result = null;
      try { result = JSON.parse(text); } catch (e) { result = { status: 'error', error: 'no result from the page', stderr: dom.err.slice(-2000) }; }
      ok = result.status === 'ok';
      if (shot && ok) {
        const s = await run([`--screenshot=${shot}`]);
        if (!fs.existsSync(shot)) { ok = false; result.screenshot_error = s.err.slice(-2000); }
      }
      process.stdout.write(JSON.stringify(result) + '\n');
    } finally {
      fs.rmSync(profile, { recursive: true, force: true });
      server.close();
      process.exit(ok ? 0 : 1);
    }
  })();
});
