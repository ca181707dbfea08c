// Open an HTML report in headless Chromium (Debian's, driven by puppeteer-core) and say what a
// reader would see.
//
//   node open_report.mjs CHROMIUM report.html
//
// Prints one JSON object: console errors and page errors, every request (a report must need
// nothing but its own file and data: URLs), each image (loaded, natural size), and the text of
// every table cell.
import puppeteer from "puppeteer-core";

const [executablePath, file] = [process.argv[2], process.argv[3]];
const browser = await puppeteer.launch({
  executablePath,
  headless: true,
  args: ["--no-sandbox", "--disable-gpu", "--no-first-run"],
});
const out = { console_errors: [], page_errors: [], requests: [], failed: [], images: [], tables: [] };
try {
  const page = await browser.newPage();
  page.on("console", (msg) => {
    if (msg.type() === "error") out.console_errors.push(msg.text());
  });
  page.on("pageerror", (err) => out.page_errors.push(String(err)));
  page.on("request", (req) => out.requests.push(req.url().slice(0, 60)));
  page.on("requestfailed", (req) => out.failed.push(req.url().slice(0, 60)));
  await page.goto(`file://${file}`, { waitUntil: "load", timeout: 60000 });
  out.title = await page.title();
  out.images = await page.$$eval("img", (imgs) =>
    imgs.map((img) => ({
      alt: img.alt,
      complete: img.complete,
      width: img.naturalWidth,
      height: img.naturalHeight,
    })),
  );
  out.tables = await page.$$eval("table", (tables) =>
    tables.map((t) => Array.from(t.rows, (row) => Array.from(row.cells, (c) => c.textContent))),
  );
} finally {
  await browser.close();
}
process.stdout.write(JSON.stringify(out), () => process.exit(0));
