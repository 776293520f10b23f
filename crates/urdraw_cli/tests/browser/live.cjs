// The live view in a real browser: runs `urdraw draw t --realtime --live 127.0.0.1:0`, opens its
// page in Debian's headless Chromium (software WebGL 2) over the DevTools protocol
// (playwright-core), checks that frames arrive, that the canvas is drawn and the ink grows,
// reloads the page mid-run and checks that the stream resumes with the ink so far, then
// clicks STOP with a real mouse click and times the run's end. Prints one JSON line of what
// it measured; the Rust test (tests/live.rs) asserts on it and on run.jsonl.
//
// usage: node live.cjs URDRAW_BINARY OUT_DIR CHROMIUM

const { spawn } = require("child_process");
const { sleep, until, launch, problemsOf, report } = require("./common.cjs");

const [urdraw, out, chromiumPath] = process.argv.slice(2);


// Pixels of the 3-D view that are not its background (the arm, the board, the box, the ink).
const litPixels = () => {
  const c = document.getElementById("view");
  const copy = document.createElement("canvas");
  copy.width = c.width;
  copy.height = c.height;
  const g = copy.getContext("2d");
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, copy.width, copy.height).data;
  let lit = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (Math.abs(d[i] - 0xf2) + Math.abs(d[i + 1] - 0xf3) + Math.abs(d[i + 2] - 0xf5) > 24) lit += 1;
  }
  return { lit, total: d.length / 4 };
};

report(async () => {
  const result = {};
  // The pen at 1 cm/s: a 34 s run, which STOP ends long before. At 2 cm/s (17 s) a loaded
  // machine's Chromium (software WebGL) sometimes took that long to reach the reload, and the
  // run had ended (1 in 3 on this 2-core VM).
  const child = spawn(
    urdraw,
    ["draw", "t", "--method", "rr", "--realtime", "--live", "127.0.0.1:0", "--out", out, "--quiet",
     "--speed-limit", "0.4", "--tcp-speed-limit", "0.01"],
    { stdio: ["ignore", "ignore", "pipe"] }
  );
  let stderr = "";
  let exited = null;
  child.on("exit", (code) => (exited = { code, at: Date.now() }));
  child.stderr.on("data", (d) => (stderr += d));
  const url = await until("the live view's address", () => (stderr.match(/http:\/\/[0-9.:]+\//) || [])[0]);
  const browser = await launch(chromiumPath);
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const problems = problemsOf(page);
    const requests = [];
    page.on("request", (r) => requests.push(r.url()));
    await page.goto(url);
    await until("10 frames", () => page.evaluate(() => window.__urdraw.frames >= 10));
    await until("ink", () => page.evaluate(() => window.__urdraw.inkPoints > 0));
    await sleep(300); // a few rendered frames with the ink
    result.pixels = await page.evaluate(litPixels);
    if (process.env.URDRAW_LIVE_SHOT) await page.screenshot({ path: process.env.URDRAW_LIVE_SHOT });
    result.ink_first = await page.evaluate(() => window.__urdraw.inkPoints);
    await sleep(600);
    result.ink_second = await page.evaluate(() => window.__urdraw.inkPoints);
    result.rendered = await page.evaluate(() => window.__urdraw.rendered);
    result.force_panel_shown = await page.evaluate(() => !document.getElementById("force-panel").hidden);
    result.max_force = await page.evaluate(() => window.__urdraw.maxForce ?? null);
    // A second browser watching at the same time.
    const second = await browser.newPage({ viewport: { width: 800, height: 600 } });
    await second.goto(url);
    await until("frames on a second page", () => second.evaluate(() => window.__urdraw.frames >= 5));
    result.second_page_frames = await second.evaluate(() => window.__urdraw.frames);
    result.second_page_ink = await second.evaluate(() => window.__urdraw.inkPoints);
    await second.close();
    // Reload mid-run: a new stream, the ink so far in its hello, frames again.
    const before = await page.evaluate(() => window.__urdraw.inkPoints);
    await page.reload();
    const reloaded = Date.now();
    await until("frames after the reload", () => page.evaluate(() => window.__urdraw.frames >= 5), 20000);
    result.reload_ms = Date.now() - reloaded;
    result.ink_before_reload = before;
    result.ink_after_reload = await page.evaluate(() => window.__urdraw.inkPoints);
    result.hellos = await page.evaluate(() => window.__urdraw.hellos);
    result.running_before_stop = exited === null;
    // STOP, a real click on the button.
    const box = await page.locator("#stop").boundingBox();
    result.last_frame_t = await page.evaluate(() => window.__urdraw.lastT);
    // When the click reaches the page (the browser and this script share the clock): the
    // run's end is timed from there, not from when the test asked Chromium to click, which
    // a busy machine can delay by tens of ms (reported as click_dispatch_ms).
    await page.evaluate(() => {
      window.__stopClickAt = null;
      const stop = document.getElementById("stop");
      stop.addEventListener("click", () => (window.__stopClickAt = Date.now()), { capture: true });
      // When the page shows the run's end (its state line changes to it).
      window.__endedAt = null;
      const state = document.getElementById("state");
      new MutationObserver(() => {
        if (window.__endedAt === null && /stopped/.test(state.textContent)) {
          window.__endedAt = Date.now();
        }
      }).observe(state, { childList: true, characterData: true, subtree: true });
    });
    const clicked = Date.now();
    await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
    await until("urdraw to exit", () => exited, 10000);
    result.exit_code = exited.code;
    const reached = await page.evaluate(() => window.__stopClickAt);
    result.click_dispatch_ms = reached === null ? null : reached - clicked;
    result.exit_after_click_ms = exited.at - (reached === null ? clicked : reached);
    await until("the end on the page", () => page.evaluate(() => window.__urdraw.ended), 3000).catch(() => null);
    const endedAt = await page.evaluate(() => window.__endedAt);
    result.end_event_after_click_ms = endedAt === null || reached === null ? null : endedAt - reached;
    // When urdraw ended the run, by its own clock (the same machine's): apart from how long
    // the page then took to show it.
    const endData = await page.evaluate(() => window.__urdraw.ended);
    result.end_sent_after_click_ms =
      endData && endData.at_unix_ms != null && reached !== null ? endData.at_unix_ms - reached : null;
    result.page_state = await page.evaluate(() => document.getElementById("state").textContent);
    result.problems = problems;
    result.foreign_requests = requests.filter((r) => !r.startsWith(url));
  } finally {
    await browser.close();
    if (exited === null) child.kill();
  }
  result.stderr = stderr;
  return result;
});
