// `urdraw sim-server --pendant`: the virtual pendant in headless Chromium over the DevTools
// protocol, the controller read back with ur-rtde (rtde_recorder.py) as a UR user reads it.
// Powers on, holds J1+ down for 800 ms and lets go, presses the emergency stop, releases it and
// powers on again — real mouse clicks and presses. Prints one JSON line: the times (wall ms)
// of each action and every ur-rtde sample; the Rust test (tests/live.rs) asserts on them.
//
// usage: node pendant.cjs URDRAW_BINARY PYTHON CHROMIUM

const { spawn } = require("child_process");
const path = require("path");
const { sleep, until, launch, problemsOf, report } = require("./common.cjs");

const [urdraw, python, chromiumPath] = process.argv.slice(2);

report(async () => {
  const result = { actions: {} };
  const server = spawn(urdraw, ["sim-server", "--pendant", "127.0.0.1:0"], { stdio: ["pipe", "pipe", "pipe"] });
  let out = "";
  server.stdout.on("data", (d) => (out += d));
  const url = await until("the pendant's address", () => (out.match(/pendant on (http:\/\/[0-9.:]+\/)/) || [])[1]);
  const samples = [];
  const recorder = spawn(python, [path.join(__dirname, "rtde_recorder.py"), "127.0.0.1"], { stdio: ["ignore", "pipe", "pipe"] });
  let partial = "";
  let recorderErr = "";
  recorder.stderr.on("data", (d) => (recorderErr += d));
  recorder.stdout.on("data", (d) => {
    partial += d;
    const lines = partial.split("\n");
    partial = lines.pop();
    for (const l of lines) if (l.trim()) samples.push(JSON.parse(l));
  });
  await until("ur-rtde", () => samples.length > 5);
  const browser = await launch(chromiumPath);
  const last = () => samples[samples.length - 1];
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
    const problems = problemsOf(page);
    await page.goto(url);
    await until("the pendant", () => page.evaluate(() => window.__urdraw.controller));
    const click = async (selector) => {
      const box = await page.locator(selector).boundingBox();
      await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
    };
    await click('[data-action="power-on"]');
    await click('[data-action="brake-release"]');
    await until("robot mode RUNNING", () => last().robot === 7);
    // Hold J1+ for 800 ms, then let go.
    const jog = await page.locator("#jog-j1\\+").boundingBox();
    await page.mouse.move(jog.x + jog.width / 2, jog.y + jog.height / 2);
    result.actions.jog_down = Date.now();
    await page.mouse.down();
    await sleep(800);
    await page.mouse.up();
    result.actions.jog_up = Date.now();
    await sleep(600);
    result.actions.estop = Date.now();
    await click("#estop");
    await until("safety mode 7", () => last().safety === 7, 3000).catch(() => null);
    await sleep(200);
    result.actions.release = Date.now();
    await click('[data-action="estop-release"]');
    await sleep(100);
    await click('[data-action="power-on"]');
    await sleep(100);
    await click('[data-action="brake-release"]');
    await until("running again", () => last().robot === 7 && last().safety === 1, 3000).catch(() => null);
    await sleep(200);
    // A jog whose heartbeats stop without a release (a page closed, a network lost): the
    // dead-man stops it.
    result.actions.lone_jog = Date.now();
    await page.evaluate(() => fetch("/pendant?action=jog&axis=j2&direction=-1", { method: "POST" }));
    await sleep(700);
    result.actions.end = Date.now();
    result.page_robot_mode = await page.evaluate(() => document.getElementById("robot-mode").textContent);
    result.problems = problems;
  } finally {
    await browser.close();
    recorder.kill();
    server.kill();
  }
  result.samples = samples;
  result.recorder_stderr = recorderErr;
  return result;
});
