// A Scale Stain Parametric Map overlaid by dicom-microscopy-viewer (the library behind Slim) on its source
// slide in Debian's Chromium, driven by playwright-core, and checked on the screenshots' pixels.
//
// page/index.html?page=parametric-map shows the source's VOLUME levels and the map (addParameterMappings, then
// showParameterMapping with --opacity and a palette: stored 0 transparent, any other value --colour). Two
// screenshots of the same view are taken once rendering is done: with the overlay and without it. With
// the ground truth's strongly stained objects (peak concentration >= --min-peak, large enough to see)
// mapped into the screenshot from the viewer's view:
//   - at each object's centre, the overlay's pixel is the blend of the colour over the slide's pixel,
//     (1 - opacity) * without + opacity * colour, within OBJECT_TOLERANCE per channel, for at least
//     OBJECT_SHARE of the objects (their centres' map values are non-zero: R1), and the overlay moved
//     those pixels by at least MIN_SHIFT on average;
//   - background far from every object is the source's: with and without the overlay differ by at most
//     BACKGROUND_TOLERANCE per channel at BACKGROUND_SHARE of the sampled points.
// A map in another Frame of Reference is refused by the viewer (an error), a misplaced one puts the colour
// elsewhere: both fail. Exit 0 pass, 1 fail (reasons printed).
//
// node parametric_map_test.mjs --orthanc URL --study UID --source UID --map UID --truth ground_truth.json
//   --width W --height H --opacity F --colour R,G,B --screenshot PREFIX [--chromium PATH] [--timeout SECONDS]
import fs from 'node:fs'
import { decodeScreenshot, inScreenshot, median, pointsToCheck, runCheck, sleep, trafficProblems, viewGeometry,
  waitRendered } from './dicomweb_page_server.mjs'

const OBJECT_TOLERANCE = 16
const OBJECT_SHARE = 0.9
const MIN_SHIFT = 20
const BACKGROUND_TOLERANCE = 3
const BACKGROUND_SHARE = 0.98

function checkOverlay(withMap, without, geometry, points, opacity, colour) {
  const problems = []
  const { centres, background, inside, screenPerBase } = inScreenshot(geometry, points, withMap.width, withMap.height)
  const rgb = (image, x, y) => {
    const i = 3 * (Math.round(y) * image.width + Math.round(x))
    return [image.data[i], image.data[i + 1], image.data[i + 2]]
  }
  const summary = { screenPerBase: Number(screenPerBase.toFixed(3)) }

  const seen = []
  points.strong.forEach((o, i) => {
    const [x, y] = centres[i]
    if (Math.min(o.radius, o.minor) * screenPerBase < 1.5 || !inside(x, y)) return
    const before = rgb(without, x, y)
    const after = rgb(withMap, x, y)
    const expected = before.map((v, c) => (1 - opacity) * v + opacity * colour[c])
    seen.push({ id: o.id, x: Math.round(x), y: Math.round(y), before, after,
      error: Math.max(...after.map((v, c) => Math.abs(v - expected[c]))),
      shift: Math.max(...after.map((v, c) => Math.abs(v - before[c]))) })
  })
  summary.strongObjects = seen.length
  if (seen.length < 3) {
    problems.push(`only ${seen.length} strongly stained objects are visible (need 3)`)
  } else {
    const good = seen.filter((s) => s.error <= OBJECT_TOLERANCE)
    summary.objectsBlended = good.length
    summary.objectErrorMedian = median(seen.map((s) => s.error))
    summary.meanShift = Number((seen.reduce((a, s) => a + s.shift, 0) / seen.length).toFixed(1))
    if (good.length < OBJECT_SHARE * seen.length) {
      const bad = seen.filter((s) => s.error > OBJECT_TOLERANCE).slice(0, 5)
      problems.push(`${seen.length - good.length} of ${seen.length} objects do not show the overlay colour blended ` +
        `at opacity ${opacity}, e.g. ` + bad.map((s) => `object ${s.id} at (${s.x},${s.y}): ` +
        `${s.before} -> ${s.after}`).join(', '))
    }
    if (summary.meanShift < MIN_SHIFT) problems.push(`the overlay hardly changes the objects: mean shift ${summary.meanShift}`)
  }

  const samples = background.filter(([x, y]) => inside(x, y)).map(([x, y]) => {
    const a = rgb(withMap, x, y)
    const b = rgb(without, x, y)
    return Math.max(...a.map((v, c) => Math.abs(v - b[c])))
  })
  const same = samples.filter((d) => d <= BACKGROUND_TOLERANCE).length
  summary.backgroundSamples = samples.length
  summary.backgroundUnchangedShare = samples.length ? Number((same / samples.length).toFixed(4)) : NaN
  if (samples.length < 50) problems.push(`only ${samples.length} background samples far from objects`)
  else if (same < BACKGROUND_SHARE * samples.length) {
    problems.push(`the overlay changes the background: ${samples.length - same} of ${samples.length} samples ` +
      `differ by more than ${BACKGROUND_TOLERANCE} (median ${median(samples)})`)
  }
  return { problems, summary }
}

runCheck(['orthanc', 'study', 'source', 'map', 'truth', 'width', 'height', 'opacity', 'colour', 'screenshot'],
  async ({ args, browser, page, traffic, port, deadline }) => {
    const truth = JSON.parse(fs.readFileSync(args.truth, 'utf8'))
    const slide = { width: Number(args.width), height: Number(args.height), mapWidth: Number(args.width),
      mapHeight: Number(args.height) }
    const opacity = Number(args.opacity)
    const colour = args.colour.split(',').map(Number)
    const query = new URLSearchParams({ page: 'parametric-map', study: args.study, source: args.source, map: args.map,
      opacity: args.opacity, colour: args.colour })
    await page.goto(`http://127.0.0.1:${port}/?${query}`, { timeout: 60000 })
    const state = await waitRendered(page, traffic, deadline)
    await sleep(500)
    const withPng = await page.screenshot({ path: `${args.screenshot}-overlay.png` })
    // The mapping's legend is drawn over the image only while it is shown: its box is kept out of the
    // comparison like the other controls.
    const shownControls = await page.evaluate(() => (window.viewerGeometry ? window.viewerGeometry([]).controls : []))
    const frames = traffic.frames
    const renders = state.rendercomplete
    // A page whose mapping the viewer refused has no overlay to hide; its errors are reported below.
    await page.evaluate(() => window.setOverlay && window.setOverlay(false))
    for (let i = 0; i < 40; i++) {
      await sleep(250)
      if ((await page.evaluate(() => window.viewerState.rendercomplete)) > renders) break
    }
    await sleep(1000)
    const withoutPng = await page.screenshot({ path: `${args.screenshot}-source.png` })
    const points = pointsToCheck(truth.dab_objects, slide, Number(args['min-peak']))
    const geometry = await viewGeometry(page, points)
    if (geometry) geometry.controls.push(...shownControls)
    const final = await page.evaluate(() => window.viewerState)
    console.log(`viewer: ${final.images} source images, ${final.mappings} mappings, events [${final.events.join('; ')}], ` +
      `${traffic.requests} DICOMweb requests (${frames} frames with the overlay shown); screenshots ${args.screenshot}-*.png`)
    const problems = [...final.errors]
    if (final.mappings < 1) problems.push('the viewer made no parameter mapping of the Parametric Map')
    problems.push(...trafficProblems(traffic))
    if (geometry && !problems.length) {
      const result = checkOverlay(await decodeScreenshot(browser, withPng, true),
        await decodeScreenshot(browser, withoutPng, true), geometry, points, opacity, colour)
      console.log(`pixels: ${JSON.stringify(result.summary)}`)
      problems.push(...result.problems)
    } else if (!geometry) {
      problems.push('the viewer was not set up (no view geometry)')
    }
    return { problems, passed: `the Parametric Map overlays the stained objects in ${args.colour} at opacity ${opacity}, ` +
      'the background stays the source\'s' }
  })
