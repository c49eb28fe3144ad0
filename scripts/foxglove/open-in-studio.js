// Opens MCAP files in Foxglove Studio's own web app — the prebuilt bundle of the
// pinned @foxglove/studio-base, mounted by host/ with React 17 — in headless
// Chromium driven by puppeteer-core, and reports what a user would see.
//
//   node open-in-studio.js --chromium /usr/bin/chromium --files DIR --layout FILE \
//        --cases CASES.json --shots DIR
//
// CASES.json: [{"name": "pid", "file": "pid.mcap", "ready": {PANEL_ID: [STAT, MIN], ...}}, ...]
// (file relative to DIR; the panels are measured until each STAT exceeds its MIN,
// or "settle_ms", default 90 000, pass).
// Serves host/, the bundle, React, the layout and DIR on 127.0.0.1 (a free
// port; HTTP Range requests, as the remote-file data source needs), opens
// ?ds=remote-file&ds.url=…&layoutId=shellflip for each case (seeking to the
// start, as a user presses ⏮, when the 3D panel lacks the robot) and prints one
// JSON line per case: the Problems list, the Topics list, and for every panel
// of the layout its title and pixel statistics of its screenshot (saved in
// --shots). Exits 2 on bad arguments.
"use strict";
const fs = require("fs");
const http = require("http");
const os = require("os");
const path = require("path");
const puppeteer = require("puppeteer-core");

function args() {
  const out = {};
  const argv = process.argv.slice(2);
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith("--") || argv[i + 1] === undefined) {
      console.error(`error: expected --name value pairs, got '${argv[i]}'`);
      process.exit(2);
    }
    out[argv[i].slice(2)] = argv[i + 1];
  }
  for (const k of ["chromium", "files", "layout", "cases", "shots"]) {
    if (!out[k]) {
      console.error(`error: missing --${k}`);
      process.exit(2);
    }
  }
  return out;
}

const TYPES = {
  ".html": "text/html; charset=utf-8",
  ".js": "application/javascript",
  ".json": "application/json",
  ".wasm": "application/wasm",
  ".png": "image/png",
  ".ttf": "font/ttf",
  ".woff2": "font/woff2",
  ".mcap": "application/octet-stream",
};

/** A static server with byte-range support; `routes` maps URL prefixes to directories. */
function serve(routes) {
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, "http://127.0.0.1");
    let file;
    for (const [prefix, target] of routes) {
      if (prefix !== "/" && url.pathname !== prefix && !url.pathname.startsWith(`${prefix}/`)) continue;
      if (fs.statSync(target).isFile()) {
        file = target;
        break;
      }
      const rest = decodeURIComponent(url.pathname.slice(prefix === "/" ? 1 : prefix.length + 1));
      const full = path.resolve(target, rest || "index.html");
      if (full.startsWith(path.resolve(target) + path.sep)) file = full;
      break;
    }
    if (!file || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
      res.writeHead(404).end();
      return;
    }
    const size = fs.statSync(file).size;
    const headers = {
      "Content-Type": TYPES[path.extname(file)] ?? "application/octet-stream",
      "Accept-Ranges": "bytes",
      // The app's bundle is cached between cases; the logs are read afresh.
      "Cache-Control": file.endsWith(".mcap") ? "no-store" : "max-age=3600",
    };
    const range = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range ?? "");
    let start = 0;
    let end = size - 1;
    let status = 200;
    if (range) {
      if (range[1] === "") {
        start = Math.max(0, size - Number(range[2]));
      } else {
        start = Number(range[1]);
        end = range[2] === "" ? size - 1 : Math.min(Number(range[2]), size - 1);
      }
      if (start > end || start >= size) {
        res.writeHead(416, { "Content-Range": `bytes */${size}` }).end();
        return;
      }
      status = 206;
      headers["Content-Range"] = `bytes ${start}-${end}/${size}`;
    }
    headers["Content-Length"] = end - start + 1;
    res.writeHead(status, headers);
    if (req.method === "HEAD") {
      res.end();
      return;
    }
    fs.createReadStream(file, { start, end }).pipe(res);
  });
  return new Promise((resolve) => server.listen(0, "127.0.0.1", () => resolve(server)));
}

/** Pixel statistics of a PNG screenshot, computed in the page (no image library here). */
async function pixelStats(page, png) {
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const canvas = document.createElement("canvas");
    canvas.width = img.width;
    canvas.height = img.height;
    const ctx = canvas.getContext("2d");
    ctx.drawImage(img, 0, 0);
    const { data } = ctx.getImageData(0, 0, img.width, img.height);
    const n = img.width * img.height;
    const counts = new Map();
    let colored = 0;
    let orange = 0;
    let green = 0;
    for (let i = 0; i < data.length; i += 4) {
      const r = data[i] / 255, g = data[i + 1] / 255, b = data[i + 2] / 255;
      const max = Math.max(r, g, b), min = Math.min(r, g, b);
      const sat = max === 0 ? 0 : (max - min) / max;
      let hue = 0;
      if (max !== min) {
        if (max === r) hue = (60 * ((g - b) / (max - min)) + 360) % 360;
        else if (max === g) hue = 60 * ((b - r) / (max - min)) + 120;
        else hue = 60 * ((r - g) / (max - min)) + 240;
      }
      if (sat > 0.35 && max > 0.2) colored += 1;
      // The shell's colour, rgba 0.85 0.45 0.2, shaded: hue about 23°.
      if (sat > 0.45 && max > 0.2 && hue >= 12 && hue <= 40) orange += 1;
      // The terrain's colour, rgba 0.35 0.5 0.25, shaded: hue about 96°.
      if (sat > 0.3 && max > 0.1 && hue >= 75 && hue <= 130) green += 1;
      const key = (data[i] << 16) | (data[i + 1] << 8) | data[i + 2];
      counts.set(key, (counts.get(key) ?? 0) + 1);
    }
    const background = Math.max(...counts.values());
    return {
      width: img.width,
      height: img.height,
      distinct_colors: counts.size,
      non_background: 1 - background / n,
      colored: colored / n,
      shell_orange: orange / n,
      terrain_green: green / n,
    };
  }, png.toString("base64"));
}

/** Clicks the sidebar tab whose label starts with `label`; false when there is none. */
async function clickTab(page, label) {
  return page.evaluate((label) => {
    const tab = [...document.querySelectorAll('[role="tab"]')].find((t) => t.textContent.trim().startsWith(label));
    if (!tab) return false;
    tab.click();
    return true;
  }, label);
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/** Polls `fn` until it returns a truthy value or `ms` pass; returns the last value. */
async function until(fn, ms, step = 250) {
  const end = Date.now() + ms;
  let v;
  while (Date.now() < end) {
    v = await fn();
    if (v) return v;
    await sleep(step);
  }
  return v;
}

/** Every panel of the layout (by its layout id): its title, a screenshot and its pixel statistics. */
async function measurePanels(page) {
  const out = [];
  for (const panel of await page.$$("[data-testid^='panel-mouseenter-container ']")) {
    const { id, title } = await panel.evaluate((p) => ({
      id: p.getAttribute("data-testid").split(" ")[1],
      title: (p.querySelector("[data-testid='mosaic-drag-handle']")?.innerText ?? "").split("\n")[0].trim(),
    }));
    const png = await panel.screenshot();
    out.push({ id, title, png, stats: await pixelStats(page, png) });
  }
  return out;
}

async function openCase(browser, base, c, shots) {
  const page = await browser.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e.message ?? e)));
  await page.setViewport({ width: 1600, height: 1000 });
  const fileUrl = `${base}/logs/${encodeURIComponent(c.file)}`;
  const url = `${base}/?ds=remote-file&ds.url=${encodeURIComponent(fileUrl)}&layoutId=shellflip`;
  // Generous limits: the bundle is 56 MB of JavaScript, slow to compile on a busy machine.
  page.setDefaultTimeout(900000);
  const t0 = Date.now();
  await page.goto(url, { waitUntil: "load", timeout: 900000 });
  const result = { name: c.name, file: c.file, errors, seconds: {} };
  const mark = (what) => {
    result.seconds[what] = (Date.now() - t0) / 1000;
    console.error(`${c.name}: ${what} after ${result.seconds[what]} s`);
  };
  mark("page");
  // The app is up when its sidebar tabs exist; the host page reports a failure to mount.
  const state = await until(
    () => page.evaluate(() => {
      const error = document.body.getAttribute("data-host-error");
      if (error !== null) return { error };
      return document.querySelector('[role="tab"]') ? { error: null } : null;
    }),
    900000,
  );
  mark("app");
  const hostError = state ? state.error : "the app did not start within 15 min";
  if (hostError) {
    result.host_error = hostError;
    await page.close();
    return result;
  }
  // Topics: wait until the list stops growing (the file is indexed, every channel listed).
  await clickTab(page, "Topics");
  let last = -1;
  const topics = await until(async () => {
    const t = await page.evaluate(() => [
      ...new Set([...document.querySelectorAll("[data-topic]")].map((e) => e.getAttribute("data-topic"))),
    ]);
    const stable = t.length > 0 && t.length === last;
    last = t.length;
    return stable ? t : null;
  }, 900000, 1000);
  result.topics = topics ?? [];
  mark("topics");
  // Give the panels time to load their data (plots preload the whole file):
  // measure them until every threshold of the case's `ready` is met, or
  // `settle_ms` (default 90 s) passes — a blank panel then stays blank.
  // A 3D panel that subscribed after the first messages were played (the scene,
  // at log time 0) lacks the robot: after 10 s of that, seek to the start as a
  // user does with ⏮, which backfills the last message of every topic.
  const started = Date.now();
  const deadline = started + Number(c.settle_ms ?? 90000);
  const met = (panels, id, [stat, min]) => panels.some((p) => p.id === id && p.stats[stat] > min);
  let panels;
  result.seeked = false;
  for (;;) {
    await sleep(2000);
    panels = await measurePanels(page);
    const ready = Object.entries(c.ready ?? {}).every(([id, want]) => met(panels, id, want));
    result.ready = ready;
    if (ready || Date.now() > deadline) break;
    const scene = c.ready?.["3D!shellflip"];
    if (!result.seeked && scene && !met(panels, "3D!shellflip", scene) && Date.now() - started > 10000) {
      result.seeked = await page.evaluate(() => {
        const b = document.querySelector('button[aria-label="Seek backward"], button[title="Seek backward"]');
        b?.click();
        return Boolean(b);
      });
    }
  }
  mark("drawn");
  await clickTab(page, "Problems");
  await sleep(500);
  result.problems_tab = await page.evaluate(() => {
    const panel = [...document.querySelectorAll('[role="tab"]')].find((t) => t.textContent.trim().startsWith("Problems"));
    return panel ? panel.textContent.trim() : null;
  });
  // The Problems list of the "Data source" sidebar (not the panels' trees).
  result.problems = await page.evaluate(() => {
    const title = [...document.querySelectorAll("h2")].find((h) => h.textContent.trim() === "Data source");
    const sidebar = title?.closest(".mosaic-tile");
    if (!sidebar) return ["(no Data source sidebar)"];
    return [...sidebar.querySelectorAll("li")].map((e) => e.innerText.trim()).filter((t) => t.length > 0);
  });
  result.no_problems_found = await page.evaluate(() => {
    const title = [...document.querySelectorAll("h2")].find((h) => h.textContent.trim() === "Data source");
    return Boolean(title?.closest(".mosaic-tile")?.innerText.includes("No problems found"));
  });
  result.panels = [];
  for (const p of panels) {
    const file = path.join(shots, `${c.name}-${p.id.replace(/[^A-Za-z0-9]+/g, "_")}.png`);
    fs.writeFileSync(file, p.png);
    result.panels.push({ id: p.id, title: p.title, screenshot: file, ...p.stats });
  }
  mark("panels");
  const full = path.join(shots, `${c.name}.png`);
  await page.screenshot({ path: full });
  result.screenshot = full;
  await page.close();
  return result;
}

async function main() {
  const a = args();
  const here = __dirname;
  const nm = path.join(here, "node_modules");
  const server = await serve([
    ["/host.js", path.join(here, "host", "host.js")],
    ["/layout.json", path.resolve(a.layout)],
    ["/studio", path.join(nm, "@foxglove", "studio-base", "assets")],
    ["/react-dom", path.join(nm, "react-dom")],
    ["/react", path.join(nm, "react")],
    ["/logs", path.resolve(a.files)],
    ["/", path.join(here, "host")],
  ]);
  const base = `http://127.0.0.1:${server.address().port}`;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "shellflip-chromium-"));
  const browser = await puppeteer.launch({
    executablePath: a.chromium,
    headless: true,
    userDataDir: profile,
    args: [
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--enable-unsafe-swiftshader",
    ],
  });
  try {
    const cases = JSON.parse(fs.readFileSync(a.cases, "utf8"));
    fs.mkdirSync(a.shots, { recursive: true });
    for (const c of cases) {
      // A panel that stays blank is measured again in a fresh page, once: on a
      // busy machine a plot's preload can stall (seen at a load average of 13).
      let result = await openCase(browser, base, c, a.shots);
      if (result.ready === false) {
        console.error(`${c.name}: not drawn, opening it again`);
        result = { ...(await openCase(browser, base, c, a.shots)), attempts: 2 };
      }
      console.log(JSON.stringify(result));
    }
  } finally {
    await browser.close();
    server.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
}

main().catch((e) => {
  console.error(`error: ${e.message ?? e}`);
  process.exit(1);
});
