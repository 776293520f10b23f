// The live view's board panel in a real browser: plans `urdraw paths text urdraw --json` (the
// planned strokes on the board, m), runs `urdraw draw text urdraw --realtime --live
// 127.0.0.1:0`, opens the page in headless Chromium and reads the board panel's pixels twice:
// the ink (its colour) grows, and every pixel of ink, mapped back to the board through the
// panel's scale and offset, is within 1 mm of the planned strokes. Also reads whether the 3-D
// camera frames the arm and the board together. Then draws an SVG of three colours the same
// way and reads, once it is done, each colour's pixels: each pen's ink in its colour, within
// 1 mm of that pen's planned strokes. Prints one JSON line; the Rust test (tests/live.rs)
// asserts on it.
//
// usage: node board.cjs URDRAW_BINARY OUT_DIR CHROMIUM

const { spawn, execFileSync } = require("child_process");
const fs = require("fs");
const path = require("path");
const { sleep, until, launch, problemsOf, report } = require("./common.cjs");

const [urdraw, out, chromiumPath] = process.argv.slice(2);

// The panel's pixels of `colour` (within `tolerance`, the sum of the channels' differences),
// as board metres through the panel's own transform; read from a copy (the page's own canvas
// is not read back twice: Chromium warns).
const pixelsOnBoard = ([colour, tolerance]) => {
  const want = [1, 3, 5].map((i) => parseInt(colour.slice(i, i + 2), 16));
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
      if (Math.abs(d[i] - want[0]) + Math.abs(d[i + 1] - want[1]) + Math.abs(d[i + 2] - want[2]) < tolerance) {
        points.push([(x + 0.5 - p.ox) / p.scale, (p.oy - (y + 0.5)) / p.scale]);
      }
    }
  }
  return { points, px_per_mm: p.px_per_mm, width: c.width, height: c.height };
};

// The panel's ink pixels (the ink's colour, #1a2f8a, within anti-aliasing) on `page`.
const inkOnBoard = (page) => page.evaluate(pixelsOnBoard, ["#1a2f8a", 90]);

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

/** Runs `urdraw ARGS --live 127.0.0.1:0`, opens its page in Chromium (1400 × 900) and gives
 * the page to `look`; urdraw is stopped (SIGTERM) if it is still running afterwards. */
async function watching(args, look) {
  const child = spawn(urdraw, [...args, "--live", "127.0.0.1:0"], { stdio: ["ignore", "ignore", "pipe"] });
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
      return await look(page, problems);
    } finally {
      await browser.close();
    }
  } finally {
    if (!exited) child.kill("SIGTERM");
    await until("urdraw to exit", () => exited, 10000).catch(() => null);
  }
}

report(async () => {
  const result = {};
  fs.mkdirSync(out, { recursive: true });
  const planFile = path.join(out, "plan.json");
  execFileSync(urdraw, ["paths", "text", "urdraw", "--json", planFile], { stdio: "ignore" });
  const planned = JSON.parse(fs.readFileSync(planFile, "utf8")).strokes_m;
  // Slow enough to watch: the pen at 2 cm/s.
  const args = ["draw", "text", "urdraw", "--method", "ik", "--realtime", "--out", path.join(out, "run"),
                "--quiet", "--tcp-speed-limit", "0.02"];
  await watching(args, async (page, problems) => {
    await until("ink", () => page.evaluate(() => window.__urdraw.inkPoints > 20), 20000);
    // The stroke being drawn is highlighted over its ink: the first read waits for a
    // stroke that is done.
    const first = await until(
      "ink of a finished stroke",
      async () => {
        const read = await inkOnBoard(page);
        return read.points.length > 0 && read;
      },
      20000
    );
    await sleep(1500);
    const second = await inkOnBoard(page);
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
  });
  result.pens = await threePens();
  return result;
});

// An SVG of three colours drawn with --live: once the run is over, each colour's pixels on
// the board panel lie on that colour's planned strokes (within 1 mm).
async function threePens() {
  const colours = ["#1f77b4", "#d62728", "#2ca02c"];
  const svg = path.join(out, "pens.svg");
  fs.writeFileSync(
    svg,
    `<svg xmlns="http://www.w3.org/2000/svg" width="90" height="40" viewBox="0 0 90 40">` +
      colours.map((c, k) => `<path d="M ${5 + 30 * k} 5 L ${25 + 30 * k} 35" fill="none" stroke="${c}"/>`).join("") +
      `</svg>`
  );
  const planFile = path.join(out, "pens.json");
  execFileSync(urdraw, ["paths", "svg", svg, "--json", planFile], { stdio: "ignore" });
  const plan = JSON.parse(fs.readFileSync(planFile, "utf8"));
  const args = ["draw", "svg", svg, "--method", "ik", "--realtime", "--quiet", "--out", path.join(out, "pens")];
  return watching(args, async (page) => {
    await until("the run's end", () => page.evaluate(() => window.__urdraw.ended), 60000);
    await sleep(300);
    const pens = [];
    for (const [k, colour] of colours.entries()) {
      const own = plan.strokes_m.filter((_, i) => plan.stroke_pens[i] === k);
      const { points } = await page.evaluate(pixelsOnBoard, [colour, 30]);
      pens.push({
        colour,
        pixels: points.length,
        max_distance_mm: 1e3 * points.reduce((m, q) => Math.max(m, distanceToPolylines(q, own)), 0),
      });
    }
    return pens;
  });
}
