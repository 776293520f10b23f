// `urdraw report DIR --serve`: the live view's page on a finished run, in headless Chromium
// over the DevTools protocol. Scrubs with real mouse clicks on the time slider and plays;
// prints one JSON line of what it saw (the Rust test in tests/live.rs asserts on it).
//
// usage: node replay.cjs URDRAW_BINARY RUN_DIR CHROMIUM

const { spawn } = require("child_process");
const { chromium } = require("playwright-core");

const [urdraw, dir, chromiumPath] = process.argv.slice(2);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function until(what, f, ms = 10000) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await sleep(25);
  }
}

(async () => {
  const result = {};
  const server = spawn(urdraw, ["report", dir, "--serve", "127.0.0.1:0"], { stdio: ["ignore", "pipe", "pipe"] });
  let stdout = "";
  server.stdout.on("data", (d) => (stdout += d));
  const url = await until("the server's address", () => (stdout.match(/http:\/\/[0-9.:]+\//) || [])[0]);
  const browser = await chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const problems = [];
    page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") problems.push(m.text()); });
    page.on("pageerror", (e) => problems.push(String(e)));
    await page.goto(url);
    result.frames = await until("the replay", () => page.evaluate(() => window.__urdraw.replayFrames));
    // Drags the slider's thumb from where it is to `fraction` of the way, as a hand would.
    let thumb = 0;
    const at = async (fraction) => {
      const scrub = await page.locator("#scrub").boundingBox();
      const x = (f) => scrub.x + 8 + f * (scrub.width - 16);
      const y = scrub.y + scrub.height / 2;
      await page.mouse.move(x(thumb), y);
      await page.mouse.down();
      await page.mouse.move(x(fraction), y, { steps: 8 });
      await page.mouse.up();
      thumb = fraction;
      await sleep(150);
      return page.evaluate(() => ({ shown: window.__urdraw.shown, ink: window.__urdraw.inkPoints, pen: window.__urdraw.pen }));
    };
    result.late = await at(0.95);
    result.early = await at(0.2);
    result.state = await page.evaluate(() => document.getElementById("state").textContent);
    result.stop_hidden = await page.evaluate(() => document.getElementById("stop").hidden);
    await page.locator("#play").click();
    await sleep(700);
    result.played = await page.evaluate(() => window.__urdraw.shown);
    result.rendered = await page.evaluate(() => window.__urdraw.rendered);
    result.problems = problems;
  } finally {
    await browser.close();
    server.kill();
  }
  console.log(JSON.stringify(result));
})().catch((e) => {
  console.log(JSON.stringify({ error: String(e && e.stack ? e.stack : e) }));
  process.exit(1);
});
