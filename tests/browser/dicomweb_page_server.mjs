// What the dicom-microscopy-viewer checks (viewer_test.mjs, parametric_map_test.mjs) share: a small HTTP server
// on a free loopback port that serves page/ and the pinned npm packages and forwards /dicom-web/ to a DICOMweb
// server (one origin: no CORS), counting the page's DICOMweb traffic; how a check runs in Chromium and reports
// PASS or FAIL; the wait for a rendered view; the decoding of a screenshot; the positions checked in it.
import fs from 'node:fs'
import http from 'node:http'
import path from 'node:path'
import { fileURLToPath } from 'node:url'
import { chromium } from 'playwright-core'

const here = path.dirname(fileURLToPath(import.meta.url))

const STATIC = {
  '/': path.join(here, 'page', 'index.html'),
  '/viewer-page.js': path.join(here, 'page', 'viewer-page.js'),
  '/page-common.js': path.join(here, 'page', 'page-common.js'),
  '/parametric-map-page.js': path.join(here, 'page', 'parametric-map-page.js'),
  '/lib/dicomweb-client.js': path.join(here, 'node_modules', 'dicomweb-client', 'build', 'dicomweb-client.js'),
}
const DMV_DIST = path.join(here, 'node_modules', 'dicom-microscopy-viewer', 'dist')
const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.wasm': 'application/wasm', '.map': 'application/json' }

// The page server and DICOMweb proxy; `traffic` counts what the page asked of Orthanc.
export function startServer(orthancUrl) {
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

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms))

const VIEWPORT = { width: 1024, height: 768 }

// The command line: --name value pairs over the defaults; every name in `required` must be given.
function parseArgs(argv, required) {
  const args = { chromium: '/usr/bin/chromium', timeout: '90', 'min-peak': '0.5' }
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || argv[i + 1] === undefined) throw new Error(`bad argument ${argv[i]}`)
    args[argv[i].slice(2)] = argv[i + 1]
  }
  for (const key of required) {
    if (!args[key]) throw new Error(`--${key} is required`)
  }
  return args
}

// Runs one check and ends the process with its verdict: the command line (the names in `required` must be
// given), the page server in front of --orthanc, Chromium (--chromium, WebGL by SwiftShader) with a page that
// collects the browser's console, then check({ args, browser, page, traffic, port, deadline }), which opens
// the test page and returns { problems, passed }. Problems print the console's last 40 lines and FAIL with
// every problem, exit 1; none print PASS with `passed`, exit 0. An exception (a bad argument too) is a FAIL.
export function runCheck(required, check) {
  const run = async () => {
    const args = parseArgs(process.argv.slice(2), required)
    const deadline = Date.now() + Number(args.timeout) * 1000
    const { server, traffic, port } = await startServer(args.orthanc)
    const browser = await chromium.launch({
      executablePath: args.chromium,
      args: ['--use-gl=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox'],
    })
    const consoleLines = []
    try {
      const page = await browser.newPage({ viewport: VIEWPORT })
      page.on('console', (m) => { if (!m.text().startsWith('[INFO]')) consoleLines.push(`${m.type()}: ${m.text()}`) })
      page.on('requestfailed', (r) => consoleLines.push(`requestfailed: ${r.url()}`))
      page.on('worker', (w) => consoleLines.push(`worker: ${w.url()}`))
      page.on('pageerror', (e) => consoleLines.push(`pageerror: ${e.message}`))
      const { problems, passed } = await check({ args, browser, page, traffic, port, deadline })
      if (problems.length) {
        console.log(`browser console (last 40 lines):\n  ${consoleLines.slice(-40).join('\n  ')}`)
        console.log(`FAIL: ${problems.join('\n  ')}`)
        return 1
      }
      console.log(`PASS: ${passed}`)
      return 0
    } finally {
      await browser.close()
      server.close()
    }
  }
  run().then((code) => process.exit(code), (error) => {
    console.log(`FAIL: ${error && error.stack ? error.stack : error}`)
    process.exit(1)
  })
}

// What the page's DICOMweb traffic shows wrong: failed frame requests, files the page asked for and was not served.
export function trafficProblems(traffic) {
  const problems = []
  if (traffic.frameErrors.length) problems.push(`frame requests failed: ${traffic.frameErrors.slice(0, 5).join(', ')}`)
  if (traffic.unknown.length) problems.push(`the page asked for files not served: ${traffic.unknown.join(', ')}`)
  return problems
}

export function median(values) {
  const sorted = [...values].sort((a, b) => a - b)
  return sorted.length ? sorted[Math.floor(sorted.length / 2)] : NaN
}

export async function waitRendered(page, traffic, deadline) {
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

// The screenshot's pixels, decoded by the browser itself (no PNG library needed): `rgb` true gives 3 bytes per
// pixel (R, G, B), false the brightest channel of each.
export async function decodeScreenshot(browser, png, rgb = false) {
  const page = await browser.newPage()
  const b64 = await page.evaluate(async ([data, colour]) => {
    const blob = await (await fetch(`data:image/png;base64,${data}`)).blob()
    const bitmap = await createImageBitmap(blob)
    const canvas = new OffscreenCanvas(bitmap.width, bitmap.height)
    const context = canvas.getContext('2d')
    context.drawImage(bitmap, 0, 0)
    const rgba = context.getImageData(0, 0, bitmap.width, bitmap.height).data
    const channels = colour ? 3 : 1
    const out = new Uint8Array(bitmap.width * bitmap.height * channels)
    for (let i = 0; i < bitmap.width * bitmap.height; i++) {
      if (colour) for (let c = 0; c < 3; c++) out[3 * i + c] = rgba[4 * i + c]
      else out[i] = Math.max(rgba[4 * i], rgba[4 * i + 1], rgba[4 * i + 2])
    }
    let text = ''
    for (let i = 0; i < out.length; i += 0x8000) text += String.fromCharCode(...out.subarray(i, i + 0x8000))
    return JSON.stringify({ width: bitmap.width, height: bitmap.height, data: btoa(text) })
  }, [png.toString('base64'), rgb])
  await page.close()
  const image = JSON.parse(b64)
  image.data = Buffer.from(image.data, 'base64')
  return image
}

// Base level pixel positions of the displayed series to check: slide corners, centres of strongly stained
// objects, and a grid of background points far from every object.
export function pointsToCheck(sourceObjects, slide, minPeak) {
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

// The page's view of pointsToCheck's points (window.viewerGeometry of corners, strong objects' centres,
// background, in that order), or null when the viewer was not set up.
export function viewGeometry(page, points) {
  const asked = [...points.corners, ...points.strong.map((o) => [o.x, o.y]), ...points.background]
  return page.evaluate((q) => (window.viewerGeometry ? window.viewerGeometry(q) : null), asked)
}

// viewGeometry's answer in a screenshot's pixels (the page's CSS pixels times its device pixel ratio) of
// width x height: the corners, centres and background points; the viewer's controls drawn over the image and
// `inside`, true where a position is in the screenshot and clear of them; screenshot pixels per base level
// pixel of the displayed series.
export function inScreenshot(geometry, points, width, height) {
  const scale = geometry.devicePixelRatio
  const mapped = geometry.points.map(([x, y]) => [x * scale, y * scale])
  const corners = mapped.slice(0, 4)
  const controls = geometry.controls.map((r) => r.map((v) => v * scale))
  const underControl = (x, y) => controls.some(([l, t, r, b]) => x >= l - 2 && x <= r + 2 && y >= t - 2 && y <= b + 2)
  return {
    corners,
    centres: mapped.slice(4, 4 + points.strong.length),
    background: mapped.slice(4 + points.strong.length),
    controls,
    underControl,
    inside: (x, y) => x >= 1 && y >= 1 && x < width - 1 && y < height - 1 && !underControl(x, y),
    screenPerBase: Math.hypot(corners[1][0] - corners[0][0], corners[1][1] - corners[0][1]) /
      (points.corners[1][0] - points.corners[0][0]),
  }
}
