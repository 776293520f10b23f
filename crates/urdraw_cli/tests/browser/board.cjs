// The live view's board panel in a real browser: plans `urdraw paths text urdraw --json` (the
// planned strokes on the board, m), runs `urdraw draw text urdraw --realtime --live
// 127.0.0.1:0`, opens the page in headless Chromium and reads the board panel's pixels twice:
// the ink (its colour) grows, and every pixel of ink, mapped back to the board through the
// panel's scale and offset, is within 1 mm of the planned strokes. Also reads whether the 3-D
// camera frames the arm and the board together. Prints one JSON line; the Rust test (tests/live.rs) asserts on it.
//
// usage: node board.cjs URDRAW_BINARY OUT_DIR CHROMIUM

const { spawn, execFileSync } = require("child_process");
const fs = require("fs");
const path = require("path");
const { sleep, until, launch, problemsOf, report } = require("./common.cjs");

const [urdraw, out, chromiumPath] = process.argv.slice(2);

// The panel's ink pixels (the ink's colour, #1a2f8a, within anti-aliasing), as board metres
// through the panel's own transform.
const inkOnBoard = () => {
  // Read from a copy: the page's own canvas is not read back twice (Chromium warns).
  const c = document.getElementById("board");
  const copy = document.createElement("canvas");
  copy.width = c.width;
  copy.height = c.height;
  const g = copy.getContext("2d");
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  const p = window.__urdraw.panel;
  const points = [];
  for (let y = 0; y < c.height; y++) {
    for (let x = 0; x < c.width; x++) {
      const i = 4 * (y * c.width + x);
      if (Math.abs(d[i] - 0x1a) + Math.abs(d[i + 1] - 0x2f) + Math.abs(d[i + 2] - 0x8a) < 90) {
        points.push([(x + 0.5 - p.ox) / p.scale, (p.oy - (y + 0.5)) / p.scale]);
      }
    }
  }
  return { points, px_per_mm: p.px_per_mm, width: c.width, height: c.height };
};

function distanceToPolylines(q, lines) {
  let best = Infinity;
  for (const line of lines) {
    if (line.length === 1) best = Math.min(best, Math.hypot(q[0] - line[0][0], q[1] - line[0][1]));
    for (let k = 1; k < line.length; k++) {
      const [a, b] = [line[k - 1], line[k]];
      const [dx, dy] = [b[0] - a[0], b[1] - a[1]];
      const t = Math.max(0, Math.min(1, ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / (dx * dx + dy * dy || 1)));
      best = Math.min(best, Math.hypot(q[0] - a[0] - t * dx, q[1] - a[1] - t * dy));
    }
  }
  return best;
}

report(async () => {
  const result = {};
  fs.mkdirSync(out, { recursive: true });
  const planFile = path.join(out, "plan.json");
  execFileSync(urdraw, ["paths", "text", "urdraw", "--json", planFile], { stdio: "ignore" });
  const planned = JSON.parse(fs.readFileSync(planFile, "utf8")).strokes_m;
  // Slow enough to watch: the pen at 2 cm/s.
  const child = spawn(
    urdraw,
    ["draw", "text", "urdraw", "--method", "ik", "--realtime", "--live", "127.0.0.1:0", "--out", path.join(out, "run"),
     "--quiet", "--tcp-speed-limit", "0.02"],
    { stdio: ["ignore", "ignore", "pipe"] }
  );
  let stderr = "";
  let exited = null;
  child.on("exit", (code) => (exited = { code }));
  child.stderr.on("data", (d) => (stderr += d));
  try {
    const url = await until("the live view's address", () => (stderr.match(/http:\/\/[0-9.:]+\//) || [])[0]);
    const browser = await launch(chromiumPath);
    try {
      const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
      const problems = problemsOf(page);
      await page.goto(url);
      await until("ink", () => page.evaluate(() => window.__urdraw.inkPoints > 20), 20000);
      await sleep(300);
      const first = await page.evaluate(inkOnBoard);
      await sleep(1500);
      const second = await page.evaluate(inkOnBoard);
      if (process.env.URDRAW_BOARD_SHOT) await page.screenshot({ path: process.env.URDRAW_BOARD_SHOT });
      result.ink_pixels_first = first.points.length;
      result.ink_pixels_second = second.points.length;
      result.px_per_mm = second.px_per_mm;
      result.panel_size = [second.width, second.height];
      result.max_ink_distance_mm =
        1e3 * second.points.reduce((m, q) => Math.max(m, distanceToPolylines(q, planned)), 0);
      // The 3-D view: the arm's base, 0.6 m above it and the board's corners all project
      // inside the canvas (the page's own projection of them).
      result.framed = await page.evaluate(() => window.__urdraw.framed ?? null);
      result.problems = problems;
    } finally {
      await browser.close();
    }
  } finally {
    if (!exited) child.kill("SIGTERM");
    await until("urdraw to exit", () => exited, 10000).catch(() => null);
  }
  return result;
});
