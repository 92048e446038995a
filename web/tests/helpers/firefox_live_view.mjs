// The student's live view, the tutor's dashboard and the report in real headless Firefox (Debian's firefox-esr, driven over
// WebDriver BiDi by puppeteer-core: no browser download, no geckodriver). Run by
// tests/web/test_firefox.py against the real hub; prints one JSON line with what it saw.
//
// usage: node firefox_live_view.mjs BASE_URL STUDENT TUTOR PASSWORD SCREENSHOT.png [FIREFOX]
import { readFileSync } from 'node:fs';
import puppeteer from 'puppeteer-core';

const [base, username, tutorName, password, screenshot, firefox = '/usr/bin/firefox-esr'] =
  process.argv.slice(2);

// Canvas pixels unlike the view's background, shared with the Python browser tests.
const countPixelsSource = readFileSync(new URL('./count_pixels.js', import.meta.url), 'utf8');
const countPixels = (page, selector, warmOnly) =>
  page.evaluate(`(${countPixelsSource})(${JSON.stringify([selector, warmOnly])})`);

// No GPU here: WebGL 2 through Mesa's software rasteriser (llvmpipe) over EGL, which
// Firefox blocks unless forced; the Chromium tests use SwiftShader the same way.
const browser = await puppeteer.launch({
  browser: 'firefox',
  executablePath: firefox,
  headless: true,
  protocolTimeout: 120_000,
  extraPrefsFirefox: { 'webgl.force-enabled': true, 'webgl.out-of-process': false },
  env: { ...process.env, MOZ_WEBGL_FORCE_EGL: '1', LIBGL_ALWAYS_SOFTWARE: '1' },
});
const errors = [];
try {
  const page = await browser.newPage();
  // the live view keeps its drawing buffer (for countPixels) only when asked to
  await page.evaluateOnNewDocument('window.__fillsimCapture = true;');
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.setViewport({ width: 1280, height: 800 });
  await page.goto(`${base}/index.html`);
  await page.type('#username', username);
  await page.type('#password', password);
  await Promise.all([page.waitForNavigation(), page.click('#login-button')]);
  await page.waitForSelector('#picker:not([hidden]), #live:not([hidden])', { timeout: 30_000 });
  if (await page.$eval('#picker', (el) => !el.hidden)) {
    await page.select('#exercise', 'box_practice');
    await page.click('#start-form button');
  }
  await page.waitForFunction('window.__fillsim && window.__fillsim.frames > 5',
    { timeout: Number(process.env.FRAMES_TIMEOUT_MS || 120_000) });
  await page.click('#act-dispense');
  await page.waitForFunction('window.__fillsim.store.summary().present > 0', { timeout: 60_000 });
  await new Promise((r) => setTimeout(r, 1500));
  const warm = await countPixels(page, '#view canvas', true);
  const first = await page.evaluate('window.__fillsim.frames');
  await new Promise((r) => setTimeout(r, 2000));
  const later = await page.evaluate('window.__fillsim.frames');
  const connection = await page.$eval('[data-hud=connection]', (el) => el.textContent);
  await page.screenshot({ path: screenshot });
  const sid = await page.evaluate('window.__fillsim.sessionId');
  const webgl = await page.evaluate('window.__fillsim.webgl');

  // the tutor's dashboard (own browser context: own login) shows the session live
  const tutorContext = await browser.createBrowserContext();
  const tutor = await tutorContext.newPage();
  await tutor.evaluateOnNewDocument('window.__fillsimCapture = true;');
  tutor.on('pageerror', (e) => errors.push(`tutor: ${e}`));
  await tutor.setViewport({ width: 1280, height: 800 });
  await tutor.goto(`${base}/index.html`);
  await tutor.type('#username', tutorName);
  await tutor.type('#password', password);
  await Promise.all([tutor.waitForNavigation(), tutor.click('#login-button')]);
  const card = `.session-card[data-session='${sid}']`;
  await tutor.waitForSelector(card, { timeout: 30_000 });
  await tutor.waitForFunction(
    (s) => window.__fillsim.cards.get(s) && window.__fillsim.cards.get(s).frame, { timeout: 30_000 }, sid);
  await new Promise((r) => setTimeout(r, 1000));
  const thumbPixels = await countPixels(tutor, `${card} canvas`, false);

  // the student ends the attempt; the report lists it with its force plot
  page.on('dialog', (d) => d.accept());
  await page.click('#act-end');
  await page.waitForFunction("document.querySelector('#action-status').textContent.includes('End')",
    { timeout: 30_000 });
  await new Promise((r) => setTimeout(r, 3000)); // the hub records the finished attempt
  await page.goto(`${base}/report.html`);
  await page.waitForSelector(`#attempts tbody tr[data-session='${sid}']`, { timeout: 30_000 });
  await page.waitForSelector('#attempt-section:not([hidden])', { timeout: 30_000 });
  await page.waitForFunction('window.__fillsim.forceChart !== undefined', { timeout: 30_000 });
  await new Promise((r) => setTimeout(r, 800));
  const plotPixels = await page.evaluate(() => {
    const c = document.querySelector('#force-chart');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
    return n;
  });
  const out = {
    thumbPixels,
    plotPixels,
    plotPoints: await page.evaluate('window.__fillsim.forceChart.data.datasets[0].data.length'),
    userAgent: await browser.userAgent(),
    webgl,
    sessionId: sid,
    connection,
    warmPixels: warm,
    framesBefore: first,
    framesAfter: later,
    errors,
  };
  console.log(JSON.stringify(out));
} catch (err) {
  // what the page showed, for the test's failure message
  const pages = await browser.pages();
  const page = pages[pages.length - 1];
  const shown = page ? await page.evaluate(() => ({
    url: location.href,
    text: document.body ? document.body.innerText.slice(0, 600) : '',
    probe: window.__fillsim ? { frames: window.__fillsim.frames, statics: window.__fillsim.statics } : null,
  })).catch((e) => String(e)) : null;
  if (page) await page.screenshot({ path: screenshot }).catch(() => {});
  console.error(JSON.stringify({ failed: String(err), shown, errors }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
