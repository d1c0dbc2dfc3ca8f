// A derived Scale Stain series displayed by dicom-microscopy-viewer (the library behind Slim) in Debian's
// Chromium, driven by playwright-core, and checked on the screenshot's pixels.
//
// dicomweb_page_server.mjs serves page/ and the pinned npm packages and forwards /dicom-web/ to Orthanc's
// DICOMweb plugin. The page (page/index.html?page=viewer) shows the series; once the map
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
import { decodeScreenshot, inScreenshot, median, pointsToCheck, runCheck, sleep, trafficProblems, viewGeometry,
  waitRendered } from './dicomweb_page_server.mjs'

const BRIGHT_MEDIAN = 100
const BRIGHT_EACH = 40
const DARK_MAX = 40
const DARK_SHARE = 0.95

function checkPixels(image, geometry, points, objectCount) {
  const problems = []
  const { corners, centres, background, controls, underControl, inside, screenPerBase } =
    inScreenshot(geometry, points, image.width, image.height)
  const at = (x, y) => image.data[Math.round(y) * image.width + Math.round(x)]
  const around = (x, y) => {
    let best = 0
    for (let dy = -1; dy <= 1; dy++) for (let dx = -1; dx <= 1; dx++) best = Math.max(best, at(x + dx, y + dy))
    return best
  }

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

runCheck(['orthanc', 'study', 'series', 'truth', 'width', 'height', 'map-width', 'map-height', 'screenshot'],
  async ({ args, browser, page, traffic, port, deadline }) => {
    const objects = JSON.parse(fs.readFileSync(args.truth, 'utf8')).dab_objects
    const slide = { width: Number(args.width), height: Number(args.height), mapWidth: Number(args['map-width']),
      mapHeight: Number(args['map-height']) }
    const query = new URLSearchParams({ page: 'viewer', study: args.study, series: args.series })
    await page.goto(`http://127.0.0.1:${port}/?${query}`, { timeout: 60000 })
    const state = await waitRendered(page, traffic, deadline)
    await sleep(500)
    const png = await page.screenshot({ path: args.screenshot })
    const points = pointsToCheck(objects, slide, Number(args['min-peak']))
    const geometry = await viewGeometry(page, points)
    console.log(`viewer: ${state.images} images, events [${state.events.join('; ')}], ${traffic.requests} DICOMweb ` +
      `requests (${traffic.frames} frames); screenshot ${args.screenshot}`)
    const problems = [...state.errors, ...trafficProblems(traffic)]
    if (geometry) {
      const result = checkPixels(await decodeScreenshot(browser, png), geometry, points, objects.length)
      console.log(`pixels: ${JSON.stringify(result.summary)}`)
      problems.push(...result.problems)
    } else {
      problems.push('the viewer was not set up (no view geometry)')
    }
    return { problems, passed: 'the viewer shows the stained objects bright on a dark background' }
  })
