// A derived Scale Stain series displayed by dicom-microscopy-viewer (the library behind Slim) in Debian's
// Chromium, driven by playwright-core, and checked on the screenshot's pixels.
//
// A small HTTP server on a free loopback port serves page/ and the pinned npm packages, and forwards
// /dicom-web/ to Orthanc's DICOMweb plugin (one origin: no CORS). The page shows the series; once the map
// has rendered and no DICOMweb request is pending, the screenshot is taken and checked against the
// synthetic slide's ground truth (base level pixel positions mapped into the screenshot from the viewer's
// view extent):
//   - the slide's area in the screenshot (less the viewer's controls) is not uniformly black;
//   - the centre of every strongly stained object (peak concentration >= --min-peak, large enough to see)
//     is bright: the median over those objects >= BRIGHT_MEDIAN and each >= BRIGHT_EACH;
//   - background far from every object is dark: >= DARK_SHARE of sampled points <= DARK_MAX.
// Exit 0 pass, 1 fail (reasons printed).
//
// node viewer_test.mjs --orthanc http://127.0.0.1:PORT --study UID --series UID --truth ground_truth.json
//   --width W --height H --map-width W --map-height H --screenshot OUT.png [--chromium /usr/bin/chromium] [--timeout SECONDS]
import fs from 'node:fs'
import http from 'node:http'
import path from 'node:path'
import { fileURLToPath } from 'node:url'
import { chromium } from 'playwright-core'

const here = path.dirname(fileURLToPath(import.meta.url))
const VIEWPORT = { width: 1024, height: 768 }
const BRIGHT_MEDIAN = 100
const BRIGHT_EACH = 40
const DARK_MAX = 40
const DARK_SHARE = 0.95

function parseArgs(argv) {
  const args = { chromium: '/usr/bin/chromium', timeout: '90', 'min-peak': '0.5' }
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || argv[i + 1] === undefined) throw new Error(`bad argument ${argv[i]}`)
    args[argv[i].slice(2)] = argv[i + 1]
  }
  for (const key of ['orthanc', 'study', 'series', 'truth', 'width', 'height', 'map-width', 'map-height', 'screenshot']) {
    if (!args[key]) throw new Error(`--${key} is required`)
  }
  return args
}

const STATIC = {
  '/': path.join(here, 'page', 'index.html'),
  '/viewer-page.js': path.join(here, 'page', 'viewer-page.js'),
  '/lib/dicomweb-client.js': path.join(here, 'node_modules', 'dicomweb-client', 'build', 'dicomweb-client.js'),
}
const DMV_DIST = path.join(here, 'node_modules', 'dicom-microscopy-viewer', 'dist')
const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm', '.map': 'application/json' }

// The page server and DICOMweb proxy; `traffic` counts what the page asked of Orthanc.
function startServer(orthancUrl) {
  const traffic = { pending: 0, requests: 0, frames: 0, frameErrors: [], lastActivity: Date.now(), unknown: [] }
  const orthanc = new URL(orthancUrl)
  const server = http.createServer((req, res) => {
    const url = new URL(req.url, 'http://localhost')
    if (url.pathname.startsWith('/dicom-web/')) {
      traffic.pending += 1
      traffic.requests += 1
      const isFrame = /\/frames\//.test(url.pathname)
      if (isFrame) traffic.frames += 1
      const upstream = http.request({
        host: orthanc.hostname, port: orthanc.port, method: req.method, path: req.url,
        headers: { ...req.headers, host: orthanc.host },
      }, (answer) => {
        if (isFrame && answer.statusCode !== 200) traffic.frameErrors.push(`${answer.statusCode} ${url.pathname}`)
        res.writeHead(answer.statusCode, answer.headers)
        answer.pipe(res)
        answer.on('end', () => { traffic.pending -= 1; traffic.lastActivity = Date.now() })
      })
      upstream.on('error', (e) => {
        traffic.pending -= 1
        traffic.frameErrors.push(`proxy error ${e.message} ${url.pathname}`)
        res.writeHead(502)
        res.end()
      })
      req.pipe(upstream)
      return
    }
    let file = STATIC[url.pathname]
    // The library's bundle is served under /dmv/; it loads its web worker and codecs' WebAssembly relative
    // to its build's public path /static/js/, the worker under the name dataLoader.worker.min.js.
    for (const prefix of ['/dmv/', '/static/js/']) {
      if (file || !url.pathname.startsWith(prefix)) continue
      let name = path.normalize(url.pathname.slice(prefix.length))
      if (name === 'dataLoader.worker.min.js') name = 'dataLoader.worker.bundle.min.js'
      if (!name.startsWith('..')) file = path.join(DMV_DIST, name)
    }
    if (!file || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
      if (url.pathname !== '/favicon.ico') traffic.unknown.push(url.pathname)
      res.writeHead(404)
      res.end()
      return
    }
    res.writeHead(200, { 'Content-Type': TYPES[path.extname(file)] || 'application/octet-stream' })
    fs.createReadStream(file).pipe(res)
  })
  return new Promise((resolve) => {
    server.listen(0, '127.0.0.1', () => resolve({ server, traffic, port: server.address().port }))
  })
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms))

async function waitRendered(page, traffic, deadline) {
  // Rendered: the page got past its setup, the map fired rendercomplete after frames were fetched, and no
  // DICOMweb request has been pending for 2 s.
  for (;;) {
    const state = await page.evaluate(() => window.viewerState)
    if (state.status === 'error') return state
    const quiet = traffic.pending === 0 && Date.now() - traffic.lastActivity > 2000
    if (state.status === 'rendering' && state.rendercomplete > 0 && traffic.frames > 0 && quiet) return state
    if (Date.now() > deadline) {
      state.errors.push(`timed out: status ${state.status}, ${state.rendercomplete} rendercomplete, ` +
        `${traffic.frames} frames fetched, ${traffic.pending} requests pending`)
      return state
    }
    await sleep(250)
  }
}

// The screenshot's brightest channel per pixel, decoded by the browser itself (no PNG library needed).
async function decodeScreenshot(browser, png) {
  const page = await browser.newPage()
  const b64 = await page.evaluate(async (data) => {
    const blob = await (await fetch(`data:image/png;base64,${data}`)).blob()
    const bitmap = await createImageBitmap(blob)
    const canvas = new OffscreenCanvas(bitmap.width, bitmap.height)
    const context = canvas.getContext('2d')
    context.drawImage(bitmap, 0, 0)
    const rgba = context.getImageData(0, 0, bitmap.width, bitmap.height).data
    const grey = new Uint8Array(bitmap.width * bitmap.height)
    for (let i = 0; i < grey.length; i++) grey[i] = Math.max(rgba[4 * i], rgba[4 * i + 1], rgba[4 * i + 2])
    let text = ''
    for (let i = 0; i < grey.length; i += 0x8000) text += String.fromCharCode(...grey.subarray(i, i + 0x8000))
    return JSON.stringify({ width: bitmap.width, height: bitmap.height, data: btoa(text) })
  }, png.toString('base64'))
  await page.close()
  const image = JSON.parse(b64)
  image.data = Buffer.from(image.data, 'base64')
  return image
}

function median(values) {
  const sorted = [...values].sort((a, b) => a - b)
  return sorted.length ? sorted[Math.floor(sorted.length / 2)] : NaN
}

// Base level pixel positions of the displayed series to check: slide corners, centres of strongly stained
// objects, and a grid of background points far from every object.
function pointsToCheck(sourceObjects, slide, minPeak) {
  // The displayed series' base level is a subsampled level of the slide: ground truth positions (slide
  // base level pixels) are scaled to it.
  const f = slide.mapWidth / slide.width
  const objects = sourceObjects.map((o) => ({ ...o, x: (o.x + 0.5) * f - 0.5, y: (o.y + 0.5) * f - 0.5,
    radius: o.radius * f, minor: (o.minor_radius ?? o.radius) * f }))
  const [w, h] = [slide.mapWidth, slide.mapHeight]
  const corners = [[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]]
  const strong = objects.filter((o) => o.peak_concentration >= minPeak)
  const far = (col, row) => objects.every((o) => Math.hypot(o.x - col, o.y - row) > 3 * o.radius + 12)
  const background = []
  const step = Math.max(4, Math.round(Math.min(w, h) / 60))
  for (let row = step / 2; row < h; row += step) {
    for (let col = step / 2; col < w; col += step) if (far(col, row)) background.push([col, row])
  }
  return { corners, strong, background, f }
}

function checkPixels(image, geometry, points, objectCount) {
  const problems = []
  const scale = geometry.devicePixelRatio
  const mapped = geometry.points.map(([x, y]) => [x * scale, y * scale])
  const corners = mapped.slice(0, 4)
  const centres = mapped.slice(4, 4 + points.strong.length)
  const background = mapped.slice(4 + points.strong.length)
  const at = (x, y) => image.data[Math.round(y) * image.width + Math.round(x)]
  const controls = geometry.controls.map((r) => r.map((v) => v * scale))
  const underControl = (x, y) => controls.some(([l, t, r, b]) => x >= l - 2 && x <= r + 2 && y >= t - 2 && y <= b + 2)
  const inside = (x, y) => x >= 1 && y >= 1 && x < image.width - 1 && y < image.height - 1 && !underControl(x, y)
  const around = (x, y) => {
    let best = 0
    for (let dy = -1; dy <= 1; dy++) for (let dx = -1; dx <= 1; dx++) best = Math.max(best, at(x + dx, y + dy))
    return best
  }
  // Screenshot pixels per base level pixel of the displayed series.
  const screenPerBase = Math.hypot(corners[1][0] - corners[0][0], corners[1][1] - corners[0][1]) /
    (points.corners[1][0] - points.corners[0][0])

  // The slide's area in the screenshot (the bounding box of its corners there).
  const xs = corners.map((c) => c[0])
  const ys = corners.map((c) => c[1])
  const box = [Math.max(0, Math.ceil(Math.min(...xs))), Math.max(0, Math.ceil(Math.min(...ys))),
    Math.min(image.width, Math.floor(Math.max(...xs))), Math.min(image.height, Math.floor(Math.max(...ys)))]
  let count = 0
  let sum = 0
  let max = 0
  for (let y = box[1]; y < box[3]; y++) {
    for (let x = box[0]; x < box[2]; x++) {
      if (underControl(x, y)) continue
      const v = image.data[y * image.width + x]
      count += 1
      sum += v
      max = Math.max(max, v)
    }
  }
  const summary = { controls: controls.map((r) => r.map(Math.round)), rotationDegrees: Math.round((geometry.rotation * 180) / Math.PI), slideBox: box,
    screenPerBase: Number(screenPerBase.toFixed(3)), slideMean: Number((sum / count).toFixed(2)), slideMax: max }
  if (count < 1000) problems.push(`the slide covers only ${count} screenshot pixels`)
  if (max < 128) problems.push(`the slide's area is (almost) uniformly black: brightest value ${max}, mean ${summary.slideMean}`)

  // Strongly stained objects large enough to see: bright at their centre.
  const seen = []
  points.strong.forEach((o, i) => {
    const [x, y] = centres[i]
    if (Math.min(o.radius, o.minor) * screenPerBase >= 1.5 && inside(x, y)) {
      seen.push({ id: o.id, value: around(x, y), x: Math.round(x), y: Math.round(y) })
    }
  })
  summary.strongObjects = seen.length
  if (seen.length < 3) {
    problems.push(`only ${seen.length} strongly stained objects are visible (need 3; ${objectCount} in the ground truth)`)
  } else {
    const med = median(seen.map((c) => c.value))
    const dim = seen.filter((c) => c.value < BRIGHT_EACH)
    summary.objectMedian = med
    summary.objectMin = Math.min(...seen.map((c) => c.value))
    if (med < BRIGHT_MEDIAN) problems.push(`stained objects are not bright: median centre value ${med} < ${BRIGHT_MEDIAN}`)
    if (dim.length) {
      problems.push(`${dim.length} of ${seen.length} stained objects are dark at their centre (< ${BRIGHT_EACH}), e.g. ` +
        dim.slice(0, 5).map((c) => `object ${c.id} at (${c.x},${c.y}) = ${c.value}`).join(', '))
    }
  }

  // Background far from every object: dark.
  const samples = background.filter(([x, y]) => inside(x, y)).map(([x, y]) => at(x, y))
  const dark = samples.filter((v) => v <= DARK_MAX).length
  summary.backgroundSamples = samples.length
  summary.backgroundDarkShare = samples.length ? Number((dark / samples.length).toFixed(4)) : NaN
  summary.backgroundMedian = median(samples)
  if (samples.length < 50) problems.push(`only ${samples.length} background samples far from objects`)
  else if (dark / samples.length < DARK_SHARE) {
    problems.push(`background far from objects is not dark: ${dark} of ${samples.length} samples <= ${DARK_MAX} ` +
      `(median ${summary.backgroundMedian})`)
  }
  return { problems, summary }
}

async function main() {
  const args = parseArgs(process.argv.slice(2))
  const truth = JSON.parse(fs.readFileSync(args.truth, 'utf8'))
  const objects = truth.dab_objects
  const slide = { width: Number(args.width), height: Number(args.height), mapWidth: Number(args['map-width']),
    mapHeight: Number(args['map-height']) }
  const deadline = Date.now() + Number(args.timeout) * 1000
  const { server, traffic, port } = await startServer(args.orthanc)
  const browser = await chromium.launch({
    executablePath: args.chromium,
    args: ['--use-gl=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox'],
  })
  const consoleLines = []
  let code = 1
  try {
    const page = await browser.newPage({ viewport: VIEWPORT })
    page.on('console', (m) => { if (!m.text().startsWith('[INFO]')) consoleLines.push(`${m.type()}: ${m.text()}`) })
    page.on('requestfailed', (r) => consoleLines.push(`requestfailed: ${r.url()}`))
    page.on('worker', (w) => consoleLines.push(`worker: ${w.url()}`))
    page.on('pageerror', (e) => consoleLines.push(`pageerror: ${e.message}`))
    const url = `http://127.0.0.1:${port}/?study=${encodeURIComponent(args.study)}&series=${encodeURIComponent(args.series)}`
    await page.goto(url, { timeout: 60000 })
    const state = await waitRendered(page, traffic, deadline)
    await sleep(500)
    const png = await page.screenshot({ path: args.screenshot })
    const points = pointsToCheck(objects, slide, Number(args['min-peak']))
    const query = [...points.corners, ...points.strong.map((o) => [o.x, o.y]), ...points.background]
    const geometry = await page.evaluate((q) => (window.viewerGeometry ? window.viewerGeometry(q) : null), query)
    console.log(`viewer: ${state.images} images, events [${state.events.join('; ')}], ${traffic.requests} DICOMweb ` +
      `requests (${traffic.frames} frames); screenshot ${args.screenshot}`)
    const problems = [...state.errors]
    if (traffic.frameErrors.length) problems.push(`frame requests failed: ${traffic.frameErrors.slice(0, 5).join(', ')}`)
    if (traffic.unknown.length) problems.push(`the page asked for files not served: ${traffic.unknown.join(', ')}`)
    if (geometry) {
      const result = checkPixels(await decodeScreenshot(browser, png), geometry, points, objects.length)
      console.log(`pixels: ${JSON.stringify(result.summary)}`)
      problems.push(...result.problems)
    } else {
      problems.push('the viewer was not set up (no view geometry)')
    }
    if (problems.length) {
      console.log(`browser console (last 40 lines):\n  ${consoleLines.slice(-40).join('\n  ')}`)
      console.log(`FAIL: ${problems.join('\n  ')}`)
    } else {
      console.log('PASS: the viewer shows the stained objects bright on a dark background')
      code = 0
    }
  } finally {
    await browser.close()
    server.close()
  }
  return code
}

main().then((code) => process.exit(code), (error) => {
  console.log(`FAIL: ${error && error.stack ? error.stack : error}`)
  process.exit(1)
})
