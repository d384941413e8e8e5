// Drives pgmotion serve's page in headless Chromium (called by run.sh).
// Arguments: BASE_URL CHROMIUM ARTEFACT_DIR TMP QUERY_ID N_CLIPS N_SQUAT N_TAKE1 DROP_BVH
// Expected results come from psql, in TMP/{by-clip,trimmed,dropped,dropped-amc}.json.
import { readFileSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, basename } from 'node:path';
import { chromium } from 'playwright-core';

const [base, exe, art, tmp, qid, nClips, nSquat, nTake1, dropBvh] = process.argv.slice(2);
let failed = 0;
const ok = m => console.log(`ok   - ${m}`);
const bad = m => { failed++; console.log(`FAIL - ${m}`); };
const check = (m, got, want) => {
  const g = JSON.stringify(got), w = JSON.stringify(want);
  g === w ? ok(m) : bad(`${m}: got ${g}, expected ${w}`);
};
const expected = name => JSON.parse(readFileSync(join(tmp, `${name}.json`), 'utf8'));

const profile = mkdtempSync(join(tmpdir(), 'pgmotion-web-chromium-'));
// A fresh profile (Playwright passes it as --user-data-dir).
const context = await chromium.launchPersistentContext(profile, {
  executablePath: exe,
  headless: true,
  viewport: { width: 1400, height: 1000 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
// Nothing but the server may be fetched.
const foreign = [];
context.on('request', r => { if (!r.url().startsWith(base) && !r.url().startsWith('data:') && !r.url().startsWith('blob:')) foreign.push(r.url()); });
const page = context.pages()[0] ?? await context.newPage();
const consoleErrors = [];
// The refused upload's 400 is expected; any other console error is not.
page.on('console', m => { if (m.type() === 'error' && !/status of 400/.test(m.text())) consoleErrors.push(m.text()); });
page.on('pageerror', e => consoleErrors.push(String(e)));

const shot = async name => { await page.screenshot({ path: join(art, name), fullPage: true }); };
const waitState = async (s, timeout = 30000) => {
  try {
    await page.waitForFunction(s => document.body.dataset.state === s, s, { timeout });
    return true;
  } catch {
    bad(`page state ${s} (is ${await page.evaluate(() => document.body.dataset.state)}; error: ${await page.textContent('#error')})`);
    return false;
  }
};
const results = () => page.$$eval('.viewer[data-role=result]', els => els.map(e => [Number(e.dataset.clipId), e.dataset.label, Number(e.dataset.score)]));
const sameResults = (m, got, want) => {
  check(`${m}: clip ids in score order`, got.map(r => r[0]), want.map(r => r[0]));
  check(`${m}: labels`, got.map(r => r[1]), want.map(r => r[1]));
  const close = got.length === want.length && got.every((r, i) => Math.abs(r[2] - want[i][2]) <= 1e-9 * Math.max(1, Math.abs(want[i][2])));
  close ? ok(`${m}: scores equal psql's`) : bad(`${m}: scores ${JSON.stringify(got.map(r => r[2]))} vs ${JSON.stringify(want.map(r => r[2]))}`);
  const sorted = got.every((r, i) => i === 0 || got[i - 1][2] <= r[2]);
  sorted ? ok(`${m}: scores ascending`) : bad(`${m}: scores not ascending`);
};
const frameOf = sel => page.$eval(sel, e => Number(e.dataset.frame));
// Pixels of a figure canvas that are not the background.
const inked = sel => page.$eval(sel, c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
  return n;
});
const pixels = sel => page.$eval(sel, c => c.toDataURL());

try {
  // Load.
  await page.goto(base + '/');
  if (await waitState('ready')) ok('page loads');
  check('title', await page.title(), 'pgmotion: search by example');
  await page.waitForFunction(n => document.querySelectorAll('#clips li').length === n, Number(nClips), { timeout: 10000 }).catch(() => {});
  check('library lists every clip', await page.$$eval('#clips li', l => l.length), Number(nClips));
  check('status names the table and index', /36 clips in clips · index clips_motion/.test(await page.textContent('#status')), true);
  await shot('01-loaded.png');

  // Filter by label, then by the metadata column.
  await page.selectOption('#f-label', 'squat');
  await page.waitForFunction(n => document.querySelectorAll('#clips li').length === n, Number(nSquat), { timeout: 10000 }).catch(() => {});
  const labs = await page.$$eval('#clips li', l => l.map(e => e.dataset.label));
  check('label filter: only squats', [labs.length, labs.every(l => l === 'squat')], [Number(nSquat), true]);
  await page.selectOption('#f-label', '');
  await page.fill('#f-m-take', 'take-1');
  await page.waitForFunction(n => document.querySelectorAll('#clips li').length === n, Number(nTake1), { timeout: 10000 }).catch(() => {});
  check('metadata filter (take)', await page.$$eval('#clips li', l => l.length), Number(nTake1));
  await page.fill('#f-m-take', '');
  await page.fill('#f-name', 'squat_000');
  await page.waitForFunction(() => document.querySelectorAll('#clips li').length === 1, null, { timeout: 10000 }).catch(() => {});
  check('name filter', await page.$$eval('#clips li', l => l.map(e => e.dataset.id)), [qid]);

  // Query by a clip.
  await page.click(`#clips li[data-id="${qid}"]`);
  if (await waitState('results')) ok('query by clip gives results');
  sameResults('by clip', await results(), expected('by-clip'));
  check('query viewer shows the first frame, numbered 1', await frameOf('.viewer.query'), 1);
  const ink = await inked('.viewer.query canvas.fig');
  ink > 500 ? ok(`the query figure is drawn (${ink} pixels)`) : bad(`the query figure has only ${ink} pixels`);
  await shot('02-results.png');

  // Play advances frames; pause stops them; scrub and orbit.
  const before = await pixels('.viewer.query canvas.fig');
  await page.click('#play');
  try {
    await page.waitForFunction(() => Number(document.querySelector('.viewer.query').dataset.frame) >= 10, null, { timeout: 20000 });
    ok('play advances frames');
  } catch { bad(`play: frame stayed at ${await frameOf('.viewer.query')}`); }
  const rf = await page.$$eval('.viewer[data-role=result]', els => els.map(e => Number(e.dataset.frame)));
  rf.every(f => f > 0) ? ok('results play in sync with the query') : bad(`result frames ${rf}`);
  (await pixels('.viewer.query canvas.fig')) !== before ? ok('the figure moves') : bad('the figure looks the same after playing');
  await shot('03-playing.png');
  await page.click('#play');
  const p1 = await frameOf('.viewer.query');
  await page.waitForTimeout(400);
  check('pause holds the frame', await frameOf('.viewer.query'), p1);
  check('body says paused', await page.$eval('body', b => b.dataset.playing), '0');
  await page.$eval('#scrub', s => { s.value = '0'; s.dispatchEvent(new Event('input')); });
  check('scrub to the start shows frame 1', await frameOf('.viewer.query'), 1);
  await page.$eval('#scrub', s => { s.value = '1000'; s.dispatchEvent(new Event('input')); });
  const qFrames = await page.evaluate(async q => (await (await fetch(`/api/motion?clip=${q}`)).json()).frames, qid);
  check('scrub to the end shows the last frame (numbered as many as there are frames)', await frameOf('.viewer.query'), qFrames);
  await page.selectOption('#speed', '2');
  const o1 = await pixels('.viewer.query canvas.fig');
  const box = await page.$eval('.viewer.query canvas.fig', c => { const r = c.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; });
  await page.mouse.move(box[0], box[1]); await page.mouse.down(); await page.mouse.move(box[0] + 120, box[1] + 30, { steps: 5 }); await page.mouse.up();
  (await pixels('.viewer.query canvas.fig')) !== o1 ? ok('dragging orbits the camera') : bad('dragging did not change the view');
  const strip = await inked('#strip');
  strip > 1000 ? ok('the feature strip is drawn') : bad(`feature strip: ${strip} pixels`);
  const firing = await page.textContent('#firing');
  /^frame \d+: /.test(firing) ? ok(`current features listed ("${firing.slice(0, 60)}…")`) : bad(`#firing: ${firing}`);
  check('the feature list numbers the last frame as SQL does', firing.startsWith(`frame ${qFrames}: `), true);

  // Export links and the shared URL.
  const csvHref = await page.getAttribute('#export-csv', 'href');
  const csv = await page.evaluate(async h => (await fetch(h)).text(), csvHref);
  check('CSV export link: ids', csv.trim().split('\n').slice(1).map(l => Number(l.split(',')[1])), expected('by-clip').map(r => r[0]));
  const json = await page.evaluate(async h => (await fetch(h)).json(), await page.getAttribute('#export-json', 'href'));
  check('JSON export link: labels', json.results.map(r => r.label), expected('by-clip').map(r => r[1]));
  const shared = page.url();
  check('the URL names the query', new URL(shared).hash.includes(`clip=${qid}`), true);

  // A result as a BVH file: the whole clip, parsed by the server's parser
  // into the same poses as the table holds.
  const r1 = (await results())[0][0];
  const bvhHref = await page.getAttribute(`.viewer[data-clip-id="${r1}"] a.bvh`, 'href');
  const whole = await page.evaluate(async h => { const r = await fetch(h); return [r.status, r.headers.get('content-disposition'), await r.text()]; }, bvhHref);
  const r1Frames = await page.evaluate(async id => (await (await fetch(`/api/motion?clip=${id}`)).json()).frames, r1);
  check('a result exports as a BVH download', [whole[0], /attachment; filename=".*_frames_1-\d+\.bvh"/.test(whole[1] ?? '')], [200, true]);
  check('the result BVH has all its frames', [whole[2].startsWith('HIERARCHY'), Number((/Frames:\s*(\d+)/.exec(whole[2]) ?? [])[1])], [true, r1Frames]);

  // Trimmed query (frames numbered from 1, as pose[] subscripts).
  await page.fill('#q-from', '6');
  await page.fill('#q-to', '41');
  await page.click('#search');
  await waitState('results');
  await page.waitForFunction(() => location.hash.includes('from=6'), null, { timeout: 5000 }).catch(() => {});
  sameResults('trimmed to frames 6-41', await results(), expected('trimmed'));
  check('trimmed query starts at frame 6', await frameOf('.viewer.query'), 6);
  check('the query card numbers the range from 1', (await page.textContent('.viewer.query .sub')).startsWith('frames 6–41 of'), true);
  const trimmedUrl = page.url();
  check('the URL keeps the range', [new URL(trimmedUrl).hash.includes('from=6'), new URL(trimmedUrl).hash.includes('to=41')], [true, true]);
  // The trimmed query as a BVH excerpt: 36 frames, exactly SQL's
  // motion_bvh_excerpt(file, 6, 41).
  const ex = await page.evaluate(async h => (await fetch(h)).text(), await page.getAttribute('#export-bvh', 'href'));
  check('BVH excerpt of the trimmed query: 36 frames', Number((/Frames:\s*(\d+)/.exec(ex) ?? [])[1]), 36);
  check('BVH excerpt equals motion_bvh_excerpt(file, 6, 41)', ex.trimEnd() === expected('trimmed-excerpt').trimEnd(), true);

  // A shared link, opened in a fresh page, reproduces the query.
  const page2 = await context.newPage();
  await page2.goto(trimmedUrl);
  await page2.waitForFunction(() => document.body.dataset.state === 'results', null, { timeout: 30000 }).catch(() => {});
  const r2 = await page2.$$eval('.viewer[data-role=result]', els => els.map(e => Number(e.dataset.clipId)));
  check('shared link reproduces the trimmed results', r2, expected('trimmed').map(r => r[0]));
  check('shared link keeps the frame range', [await page2.inputValue('#q-from'), await page2.inputValue('#q-to')], ['6', '41']);
  await page2.close();

  // The same link pasted into this tab (a hash change, no reload) switches back to it.
  await page.fill('#q-from', ''); await page.fill('#q-to', '');
  await page.click('#search');
  await waitState('results');
  await page.evaluate(() => { document.body.dataset.state = 'pasting'; });
  await page.goto(trimmedUrl);
  await waitState('results');
  check('a pasted link in the same tab: trimmed results', (await results()).map(r => r[0]), expected('trimmed').map(r => r[0]));

  // Inside takes (motion_locate) with the trimmed query: each result is an
  // interval of a take, in motion_locate's order, with its frames.
  await page.fill('#q-from', '6'); await page.fill('#q-to', '41');
  await page.evaluate(() => { document.body.dataset.state = 'locating'; });
  await page.check('#q-locate');
  await waitState('results');
  const loc = await page.$$eval('.viewer[data-role=result]', els => els.map(e => [Number(e.dataset.clipId), Number(e.dataset.from), Number(e.dataset.to)]));
  check("inside takes: motion_locate's intervals (ids and frames)", loc, expected('located-trimmed').map(r => [r[0], r[1], r[2]]));
  check('inside takes: the URL says so', new URL(page.url()).hash.includes('locate=1'), true);
  check('inside takes: the status names motion_locate', /motion_locate/.test(await page.textContent('#status')), true);
  await shot('03b-inside-takes.png');
  // An interval that is not its whole take: played alone, highlighted on the take's strip.
  const takeFrames = await Promise.all(loc.map(async r => page.evaluate(async id => (await (await fetch(`/api/motion?clip=${id}`)).json()).frames, r[0])));
  const k = loc.findIndex((r, i) => r[1] > 1 || r[2] < takeFrames[i]);
  if (k < 0) bad('no located interval is shorter than its take (cannot check the highlight)');
  else {
    const sel = `.viewer[data-role=result][data-rank="${k + 1}"]`;
    await page.$eval('#scrub', e => { e.value = '0'; e.dispatchEvent(new Event('input')); });
    check("a located interval plays from its first frame", await frameOf(sel), loc[k][1]);
    await page.$eval('#scrub', e => { e.value = '1000'; e.dispatchEvent(new Event('input')); });
    const last = await frameOf(sel);
    check('… and stops within it', last >= loc[k][1] && last <= loc[k][2], true);
    check('the card names the frames', (await page.textContent(`${sel} .sub`)).startsWith(`frames ${loc[k][1]}–${loc[k][2]} of ${takeFrames[k]}`), true);
    // Outside the interval the strip is dimmed (no dark cell), inside it is not.
    const [outMin, inMin] = await page.$eval(`${sel} canvas.mini`, (c, [a, b, n]) => {
      const W = c.width, H = c.height, d = c.getContext('2d').getImageData(0, 0, W, H).data;
      const x0 = Math.floor((a / n) * W), x1 = Math.ceil(((b + 1) / n) * W);
      let out = 255, inside = 255;
      for (let y = 0; y < H; y++) for (let x = 0; x < W; x++) {
        const i = (y * W + x) * 4; if (d[i + 3] === 0) continue;
        const l = Math.min(d[i], d[i + 1], d[i + 2]);
        if (x < x0 - 1 || x > x1 + 1) out = Math.min(out, l); else if (x > x0 + 1 && x < x1 - 1) inside = Math.min(inside, l);
      }
      return [out, inside];
    }, [loc[k][1] - 1, loc[k][2] - 1, takeFrames[k]]);
    check(`the take's strip dims the frames outside the interval (darkest outside ${outMin}, inside ${inMin})`, outMin > 140 && inMin < 120, true);
    const ivHref = await page.getAttribute(`${sel} a.bvh`, 'href');
    const iv = await page.evaluate(async h => (await fetch(h)).text(), ivHref);
    check('a located interval exports as its BVH', Number((/Frames:\s*(\d+)/.exec(iv) ?? [])[1]), loc[k][2] - loc[k][1] + 1);
  }
  await page.evaluate(() => { document.body.dataset.state = 'locating'; });
  await page.uncheck('#q-locate');
  await waitState('results');
  check('unticked: whole clips again', (await results()).map(r => r[0]), expected('trimmed').map(r => r[0]));
  await page.fill('#q-from', ''); await page.fill('#q-to', '');

  // Drop a BVH file (a real drop event with a DataTransfer).
  const dropFile = async (files) => {
    const payload = files.map(f => ({ name: basename(f), bytes: [...readFileSync(f)] }));
    await page.evaluate(async payload => {
      const dt = new DataTransfer();
      for (const f of payload) dt.items.add(new File([new Uint8Array(f.bytes)], f.name));
      const target = document.getElementById('drop');
      target.dispatchEvent(new DragEvent('dragover', { dataTransfer: dt, bubbles: true, cancelable: true }));
      target.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, bubbles: true, cancelable: true }));
    }, payload);
  };
  await page.evaluate(() => { document.body.dataset.state = 'dropping'; });
  await dropFile([dropBvh]);
  if (await waitState('results')) ok('a dropped BVH gives results');
  sameResults('dropped BVH', await results(), expected('dropped'));
  check('the query is the dropped file', (await page.textContent('#query-name')).includes(basename(dropBvh)), true);
  check('the URL names the upload', /upload=u\d+/.test(new URL(page.url()).hash), true);
  const upEx = await page.evaluate(async h => { const r = await fetch(h); return [r.status, await r.text()]; }, await page.getAttribute('#export-bvh', 'href'));
  check('the dropped BVH exports as a BVH excerpt', [upEx[0], upEx[1].startsWith('HIERARCHY')], [200, true]);
  await shot('04-dropped-bvh.png');

  // An ASF + AMC pair, through the file chooser.
  await page.evaluate(() => { document.body.dataset.state = 'dropping'; });
  await page.setInputFiles('#file', [join(tmp, 'skeleton.asf'), join(tmp, 'motion.amc')]);
  if (await waitState('results')) ok('an ASF+AMC pair gives results');
  sameResults('ASF+AMC', await results(), expected('dropped-amc'));
  check('the ASF+AMC query names the AMC', (await page.textContent('#query-name')).includes('motion.amc'), true);

  // A bad file: a clear message, and the page goes on.
  await page.evaluate(() => { document.body.dataset.state = 'dropping'; });
  await dropFile([join(tmp, 'broken.bvh')]);
  await waitState('error');
  const msg = await page.textContent('#error');
  check('a bad file shows a message', await page.isVisible('#error'), true);
  /^Cannot use broken\.bvh/.test(msg) && /line \d+, column \d+/.test(msg) ? ok(`the message names the file and line: "${msg}"`) : bad(`unclear message: "${msg}"`);
  check('the previous results stay', (await results()).length, expected('dropped-amc').length);
  await shot('05-bad-file.png');

  // A lone AMC: told to drop its ASF too.
  await dropFile([join(tmp, 'motion.amc')]);
  await page.waitForFunction(() => /needs its ASF skeleton/.test(document.getElementById('error').textContent), null, { timeout: 5000 })
    .then(() => ok('a lone AMC asks for its ASF'), async () => bad(`lone AMC: "${await page.textContent('#error')}"`));

  // The page recovers: a clip query clears the message.
  await page.fill('#f-name', '');
  await page.evaluate(() => { document.body.dataset.state = 'picking'; });
  await page.click(`#clips li[data-id="${qid}"]`);
  await waitState('results');
  check('after an error a new query works and clears the message', await page.isVisible('#error'), false);

  check('no request left the server', foreign, []);
  check('no script errors', consoleErrors, []);
} catch (e) {
  bad(`unexpected: ${e.stack || e}`);
  await shot('99-failure.png').catch(() => {});
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
