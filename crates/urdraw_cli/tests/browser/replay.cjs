// `urdraw report DIR --serve`: the live view's page on a finished run, in headless Chromium
// over the DevTools protocol. Scrubs with real mouse clicks on the time slider and plays;
// prints one JSON line of what it saw (the Rust test in tests/live.rs asserts on it).
//
// usage: node replay.cjs URDRAW_BINARY RUN_DIR CHROMIUM

const { spawn } = require("child_process");
const { sleep, until, launch, problemsOf, report } = require("./common.cjs");

const [urdraw, dir, chromiumPath] = process.argv.slice(2);

report(async () => {
  const result = {};
  const server = spawn(urdraw, ["report", dir, "--serve", "127.0.0.1:0"], { stdio: ["ignore", "pipe", "pipe"] });
  let stdout = "";
  server.stdout.on("data", (d) => (stdout += d));
  const url = await until("the server's address", () => (stdout.match(/http:\/\/[0-9.:]+\//) || [])[0]);
  const browser = await launch(chromiumPath);
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const problems = problemsOf(page);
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
  return result;
});
