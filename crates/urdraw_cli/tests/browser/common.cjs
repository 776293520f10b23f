// What the browser tests share: waiting, and Debian's Chromium launched headless with software
// WebGL 2 and none of its background networking (this machine's network is closed).

const { chromium } = require("playwright-core");

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/** Polls `f` every 20 ms until it gives a truthy value, at most `ms`. */
async function until(what, f, ms = 10000) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await sleep(20);
  }
}

function launch(executablePath) {
  return chromium.launch({
    executablePath,
    headless: true,
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
}

/** Console errors and warnings, and uncaught exceptions, of `page`. */
function problemsOf(page) {
  const problems = [];
  page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") problems.push(m.text()); });
  page.on("pageerror", (e) => problems.push(String(e)));
  return problems;
}

/** Prints one JSON line of `result`, or of the error, and exits 1 on an error. */
function report(run) {
  run().then(
    (result) => console.log(JSON.stringify(result)),
    (e) => {
      console.log(JSON.stringify({ error: String(e && e.stack ? e.stack : e) }));
      process.exit(1);
    }
  );
}

module.exports = { sleep, until, launch, problemsOf, report };
