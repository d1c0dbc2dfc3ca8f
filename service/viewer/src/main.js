// scalestain viewer: a source slide from DICOMweb with the Scale Stain of a chosen sensitivity blended
// over it live on the GPU (one WebGL fragment shader, the formula of pipeline/blend.hpp), the paper's
// triangle parameter picker, the view's state in the URL, a scale bar and a "seen" layer.
import 'ol/ol.css'
import Map from 'ol/Map.js'
import View from 'ol/View.js'
import TileLayer from 'ol/layer/WebGLTile.js'
import DataTile from 'ol/source/DataTile.js'
import TileGrid from 'ol/tilegrid/TileGrid.js'
import Projection from 'ol/proj/Projection.js'
import ScaleLine from 'ol/control/ScaleLine.js'
import VectorLayer from 'ol/layer/Vector.js'
import VectorSource from 'ol/source/Vector.js'
import Feature from 'ol/Feature.js'
import { fromExtent } from 'ol/geom/Polygon.js'
import { Fill, Stroke, Style } from 'ol/style.js'
import { defaults as defaultInteractions } from 'ol/interaction/defaults.js'
import { DicomWeb, value } from './dicomweb.js'
import { loadSlide, zoomFade, hex, parseHex, isDerived, framePart, DEFAULT_COUNTER, DEFAULT_STAIN } from './slide.js'
import { TrianglePicker } from './picker.js'
import { decodeSourceOff as decodeSource, decodeMapOff as decodeMap } from './decoders.js'
import { adoptFragmentToken } from './auth.js'
import { FrameRate, frameRateText } from './framerate.js'

adoptFragmentToken()
const params = new URLSearchParams(location.search)
const client = new DicomWeb(params.get('dicomweb') || '/dicom-web')
const state = (window.viewerState = { status: 'starting', errors: [], tilesLoading: 0, tilesLoaded: 0,
  tileErrors: 0, rendercomplete: 0 })
const $ = (id) => document.getElementById(id)

function fail(e) {
  state.status = 'error'
  state.errors.push(String(e && e.message ? e.message : e))
  $('status').textContent = 'Error: ' + state.errors.join('; ')
  console.error(e)
}

// --- The blend, as a WebGL tile style: band 1-3 the source RGB, band 4 the importance (all 0..1). ------
// f = blend * zoom_fade;  alpha' = importance * min(1, 2f);  background = lerp(original, white, max(0, 2f - 1))
// out = background * (1 - alpha') + colour * alpha'
// Written as one mix of two colours, mix(background, colour, alpha'), so that the fragment shader reads each
// band once (each ['band', n] is a texture lookup of its own, the costliest part of a frame in software GL).
const F = ['*', ['var', 'blend'], ['var', 'fade']]
// (f >= 0, so min(1, 2f) and max(0, 2f - 1) are clamps to [0, 1])
const ALPHA = ['*', ['band', 4], ['clamp', ['*', 2, F], 0, 1]]
const WHITE = ['clamp', ['-', ['*', 2, F], 1], 0, 1]
// background = original + (1 - original) * white = original * (1 - white) + white, as a 0..255 colour component
const background = (band) => ['*', 255, ['+', ['*', ['band', band], ['-', 1, WHITE]], WHITE]]
const BLEND_STYLE = {
  variables: { blend: 0, fade: 0, red: 138, green: 69, blue: 43 },
  color: ['interpolate', ['linear'], ALPHA, 0, ['color', background(1), background(2), background(3), 1],
    1, ['color', ['var', 'red'], ['var', 'green'], ['var', 'blue'], 1]],
}

// The blend layer: OpenLayers' WebGL tile layer whose fragment shader reads the tile's texel once. Its style
// compiler makes each ['band', n] a texture lookup of its own (getBandValue), while the shader has already
// read the same texel (bands 1-4 are the one RGBA texture, at the same coordinate) into `color` before the
// style's `color = ...;` line: the bands are taken from there, the same values at a quarter of the texture
// reads. A shader of another shape (another OpenLayers) is left as it is.
const TEXEL_READ = 'vec4 color = texture2D(u_tileTextures[0],  v_textureCoord);'
class BlendLayer extends TileLayer {
  parseStyleForRender_(projection) {
    const parsed = super.parseStyleForRender_(projection)
    const shader = parsed.fragmentShader
    if (!shader.includes(TEXEL_READ) || !/\bcolor = [^;]*getBandValue/.test(shader)) return parsed
    return { ...parsed, fragmentShader: shader.replace(/getBandValue\(([1-4])\.0, 0\.0, 0\.0\)/g,
      (_, band) => `color[${band - 1}]`) }
  }
}

// WebGL context attributes of OpenLayers' layer canvases (it asks for preserveDrawingBuffer and antialias,
// and takes no attributes of ours). Neither changes a pixel shown: the tiles are drawn into a texture and
// copied to the canvas as one screen-filling quad (nothing for multisampling to smooth), and the map renders
// every frame whole. Without them each frame saves a multisample resolve and a copy of the drawing buffer,
// which software GL pays for per pixel.
const getContext = HTMLCanvasElement.prototype.getContext
HTMLCanvasElement.prototype.getContext = function (type, attributes) {
  if (/webgl/.test(type)) attributes = { ...attributes, antialias: false, preserveDrawingBuffer: false }
  return getContext.call(this, type, attributes)
}

// While the view moves (a drag, a wheel or keyboard animation) the map renders at half the device's pixel
// ratio, a quarter of the pixels, which software GL pays for one by one (shading, the copy to the page); the
// browser scales the canvas up. The moment the view rests it renders at full resolution again, so every view
// at rest is drawn texel for texel as before.
const MOVING_PIXEL_RATIO = 0.5
function renderCoarserWhileMoving(map, view) {
  const full = map.getPixelRatio()
  view.on('change', () => {
    map.setPixelRatio(view.getInteracting() || view.getAnimating() ? full * MOVING_PIXEL_RATIO : full)
  })
}

// --- Tiles: source RGB and importance map of the same level, in one RGBA texture. ------------------------
class LruCache {
  constructor(limit) { this.limit = limit; this.map = new globalThis.Map() }
  get(key, make) {
    let v = this.map.get(key)
    if (v) { this.map.delete(key); this.map.set(key, v); return v }
    v = make()
    v.catch(() => this.map.delete(key))
    this.map.set(key, v)
    while (this.map.size > this.limit) this.map.delete(this.map.keys().next().value)
    return v
  }
}

const sourceTiles = new LruCache(800)
const mapTiles = new LruCache(800)

let mapProblemShown = false
function mapProblem(e) {
  console.warn(e)
  state.mapErrors = (state.mapErrors || 0) + 1
  if (mapProblemShown) return
  mapProblemShown = true
  const p = document.createElement('p')
  p.className = 'problem'
  p.textContent = `Some Scale Stain tiles cannot be shown: ${e.message || e}`
  $('controls').append(p)
}

function frameNumber(level, x, y) {
  return x < level.across && y < level.down ? y * level.across + x + 1 : 0
}

function tileSource(slide, derived, grid, projection) {
  const levels = [...slide.levels].reverse()
  return new DataTile({
    projection,
    tileGrid: grid,
    bandCount: 4,
    interpolate: true,
    transition: 0,
    wrapX: false,
    loader: async (z, x, y) => {
      const level = levels[z]
      const [w, h] = [level.tileWidth, level.tileHeight]
      const out = new Uint8Array(w * h * 4)
      const n = frameNumber(level, x, y)
      const at = n && framePart(level, n)
      if (!at) return out
      const rgbaPromise = sourceTiles.get(`${z}/${x}/${y}`, async () =>
        decodeSource(await client.frame(slide.study, slide.uid, at[0], at[1]), w, h))
      // The map of the same level (same size and tiling), where the derived series has one
      const mapLevel = derived && derived.levels.find((m) => m.columns === level.columns && m.rows === level.rows &&
        m.tileWidth === w && m.tileHeight === h)
      const mapAt = mapLevel && framePart(mapLevel, n)
      const mapTile = (m, at, key) => mapTiles.get(`${derived.uid}/${key}`, async () =>
        decodeMap(await client.frame(slide.study, derived.uid, at[0], at[1]), w, h))
      let grayPromise = mapAt ? mapTile(mapLevel, mapAt, `${z}/${x}/${y}`) : null
      if (!mapLevel && derived && level.downsample > derived.startDownsample * 1.0001) {
        // Between the start level and the series' first level (the start level's own map is not stored): the
        // first coarser map level, enlarged, so the blend fades in without a jump at the next level.
        const coarser = derived.levels.filter((m) => m.downsample > level.downsample && m.tileWidth === w &&
          m.tileHeight === h).sort((a, b) => a.downsample - b.downsample)[0]
        const r = coarser && Math.round(coarser.downsample / level.downsample)
        if (r && r <= 8 && Math.abs(coarser.downsample / level.downsample - r) < 0.01) {
          const cn = frameNumber(coarser, Math.floor(x / r), Math.floor(y / r))
          const cat = cn && framePart(coarser, cn)
          if (cat) {
            const ox = ((x % r) * w) / r
            const oy = ((y % r) * h) / r
            grayPromise = mapTile(coarser, cat, `c${r}/${cn}`).then((g) => {
              const up = new Uint8Array(w * h)
              for (let j = 0; j < h; j++) {
                const src = (oy + Math.floor(j / r)) * w + ox
                for (let i = 0; i < w; i++) up[j * w + i] = g[src + Math.floor(i / r)]
              }
              return up
            })
          }
        }
      }
      // A map tile that cannot be decoded leaves the original alone (and says so once)
      const [rgba, gray] = await Promise.all([rgbaPromise, grayPromise && grayPromise.catch((e) => {
        mapProblem(e)
        return null
      })])
      out.set(rgba)
      if (gray) for (let i = 0; i < w * h; i++) out[4 * i + 3] = gray[i]
      else for (let i = 0; i < w * h; i++) out[4 * i + 3] = 0
      return out
    },
  })
}

// --- The view's state in the URL. ------------------------------------------------------------------------
function writeUrl(view, slide, derived, blend, colourOverride) {
  const p = new URLSearchParams(location.search)
  p.set('study', slide.study)
  p.set('series', slide.uid)
  if (derived) p.set('sensitivity', derived.label)
  p.set('blend', blend.toFixed(2))
  if (colourOverride) p.set('colour', hex(colourOverride))
  else p.delete('colour')
  const [cx, cy] = view.getCenter()
  p.set('x', cx.toFixed(1))
  p.set('y', (-cy).toFixed(1))
  p.set('res', Number(view.getResolution().toPrecision(6)).toString())
  history.replaceState(null, '', '?' + p.toString())
}

// Keeps the DICOMweb base URL of this page in links to other views.
function link(query) {
  const q = new URLSearchParams(query)
  if (params.get('dicomweb')) q.set('dicomweb', params.get('dicomweb'))
  return '?' + q.toString()
}

function listItem(list, text, href, detail) {
  const li = document.createElement('li')
  const a = document.createElement('a')
  a.textContent = text
  a.href = href
  li.append(a)
  if (detail) {
    const small = document.createElement('div')
    small.className = 'detail'
    small.textContent = detail
    li.append(small)
  }
  list.append(li)
}

async function showStudies() {
  $('status').textContent = 'Slide microscopy studies'
  const list = $('studies')
  list.hidden = false
  const studies = await client.studies()
  if (!studies.length) list.textContent = 'No slide microscopy study on this DICOMweb server.'
  for (const s of studies) {
    const uid = value(s, '0020000D')
    const name = value(s, '00100010')
    const patient = ((name && name.Alphabetic) || '').replace(/\^+/g, ' ').trim()
    const date = value(s, '00080020') || ''
    listItem(list, [patient || value(s, '00100020'), value(s, '00081030')].filter(Boolean).join(', ') || uid,
      link({ study: uid }), [date.replace(/(\d{4})(\d\d)(\d\d)/, '$1-$2-$3'), uid].filter(Boolean).join('  '))
  }
  state.status = 'studies'
}

// A study with several source slides and no series chosen: the list of its slides.
async function showSeriesChoice(study, sources) {
  $('status').textContent = 'Slides of the study'
  const list = $('studies')
  list.hidden = false
  for (const s of sources) {
    const uid = value(s, '0020000E')
    listItem(list, value(s, '0008103E') || uid, link({ study, series: uid }), uid)
  }
  state.status = 'studies'
}

async function showSlide(study) {
  $('status').textContent = 'Loading slide metadata'
  if (!params.get('series')) {
    const sources = (await client.series(study)).filter((s) => !isDerived(s))
    if (sources.length > 1) return showSeriesChoice(study, sources)
  }
  const slide = await loadSlide(client, study, params.get('series'))
  state.study = slide.study // the slide shown, by its UIDs (what a link to it names)
  state.series = slide.uid
  $('controls').hidden = false
  $('all-studies').href = link({})
  const base = slide.levels[0]
  const extent = [0, -slide.height, slide.width, 0]
  const spacingMm = slide.spacing ? slide.spacing[1] : null
  const projection = new Projection({ code: 'scalestain-slide', units: spacingMm ? 'm' : 'pixels', extent,
    metersPerUnit: spacingMm ? spacingMm / 1000 : undefined,
    getPointResolution: (r) => (spacingMm ? (r * spacingMm) / 1000 : r) }) // in metres: the scale bar's unit
  const levels = [...slide.levels].reverse()
  const grid = new TileGrid({ extent, origin: [0, 0], resolutions: levels.map((l) => l.downsample),
    tileSizes: levels.map((l) => [l.tileWidth, l.tileHeight]) })
  const coarsest = levels[0].downsample

  const view = new View({ projection, extent, constrainOnlyCenter: true, showFullExtent: true,
    maxResolution: coarsest * 2, minResolution: base.downsample / 4, smoothResolutionConstraint: false })
  const layer = new BlendLayer({ style: BLEND_STYLE, cacheSize: 1024 })
  const seenSource = new VectorSource()
  const seen = new VectorLayer({ source: seenSource, visible: params.get('seen') === '1',
    style: new Style({ fill: new Fill({ color: 'rgba(0, 160, 255, 0.18)' }), stroke: new Stroke({ color: 'rgba(0, 120, 220, 0.5)', width: 1 }) }) })
  const controls = spacingMm ? [new ScaleLine({ units: 'metric', bar: true, steps: 2, text: false, minWidth: 100 })] : []
  const map = new Map({ target: 'map', layers: [layer, seen], view, controls,
    interactions: defaultInteractions({ keyboard: true }) })
  renderCoarserWhileMoving(map, view)

  // Sensitivity, blend, colour
  const derivedList = slide.derived
  let index = Math.max(0, derivedList.findIndex((d) => d.label === params.get('sensitivity')))
  let blend = params.has('blend') ? Math.min(1, Math.max(0, Number(params.get('blend')) || 0)) : (derivedList.length ? 0.5 : 0)
  const sources = new globalThis.Map()
  const sourceFor = (i) => {
    const key = derivedList[i] ? i : -1
    if (!sources.has(key)) {
      const s = tileSource(slide, derivedList[i], grid, projection)
      s.on('tileloadstart', () => { state.tilesLoading++ })
      s.on('tileloadend', () => { state.tilesLoading--; state.tilesLoaded++ })
      s.on('tileloaderror', () => { state.tilesLoading--; state.tileErrors++ })
      sources.set(key, s)
    }
    return sources.get(key)
  }
  const colourInput = $('colour')
  let colourOverride = parseHex(params.get('colour'))
  const picker = new TrianglePicker($('picker'), (v) => {
    blend = v.blend
    if (v.index !== index) { index = v.index; layer.setSource(sourceFor(index)) }
    apply()
  })
  const current = () => derivedList[index]
  const colour = () => colourOverride || (current() ? current().colour : DEFAULT_STAIN)
  function apply() {
    const d = current()
    const fade = d ? zoomFade(view.getResolution(), d.startDownsample, d.overviewDownsample) : 0
    const [red, green, blue] = colour()
    layer.updateStyleVariables({ blend, fade, red, green, blue })
    colourInput.value = hex(colour())
    $('readout').textContent = d
      ? `Scale Stain ${d.stainName}, visible at ${d.label}; blend ${blend.toFixed(2)}; at this zoom ${(blend * fade).toFixed(2)}`
      : 'No Scale Stain series derived from this slide'
    state.blend = blend
    state.fade = fade
    state.sensitivity = d ? d.label : null
    state.colour = colour()
    scheduleUrl()
  }
  let urlTimer = null
  function scheduleUrl() {
    clearTimeout(urlTimer)
    urlTimer = setTimeout(() => { writeUrl(view, slide, current(), blend, colourOverride); state.url = location.href }, 150)
  }
  colourInput.addEventListener('input', () => { colourOverride = parseHex(colourInput.value); apply() })
  const d0 = current()
  picker.configure(derivedList.map((d) => d.label), {
    counter: d0 ? d0.counterColour : DEFAULT_COUNTER, stain: d0 ? d0.colour : DEFAULT_STAIN })
  picker.set(blend, index)
  layer.setSource(sourceFor(index))

  // View: from the URL, else the whole slide
  const res = Number(params.get('res'))
  if (params.has('x') && params.has('y') && res > 0) {
    view.setCenter([Number(params.get('x')), -Number(params.get('y'))])
    view.setResolution(res)
  } else {
    view.fit(extent, { size: map.getSize() })
  }
  view.on('change:resolution', apply)
  map.on('moveend', () => { apply(); markSeen() })
  map.on('rendercomplete', () => { state.rendercomplete++ })
  apply()

  // Seen: where the view was at 10x or more (base magnification from the derived series' start level)
  const baseMagnification = derivedList.length && derivedList[0].magnification
    ? derivedList[0].magnification * derivedList[0].startDownsample : 40
  const seenKey = `scalestain-seen/${slide.uid}`
  const seenExtents = JSON.parse(sessionStorage.getItem(seenKey) || '[]')
  for (const e of seenExtents) seenSource.addFeature(new Feature(fromExtent(e)))
  function markSeen() {
    if (view.getResolution() > baseMagnification / 10) return
    const e = view.calculateExtent(map.getSize()).map((v) => Math.round(v))
    seenSource.addFeature(new Feature(fromExtent(e)))
    seenExtents.push(e)
    try { sessionStorage.setItem(seenKey, JSON.stringify(seenExtents.slice(-2000))) } catch { /* full: kept in memory */ }
    state.seenAreas = seenSource.getFeatures().length
  }
  state.seenAreas = seenSource.getFeatures().length
  state.seenVisible = seen.getVisible()
  document.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement) return
    if (e.key === 's' || e.key === 'S') {
      seen.setVisible(!seen.getVisible())
      state.seenVisible = seen.getVisible()
      $('seen-state').textContent = seen.getVisible() ? 'shown' : 'hidden'
    }
  })
  $('seen-state').textContent = seen.getVisible() ? 'shown' : 'hidden'

  // Rendering rate: measured always (the state object), shown in the panel after F
  const frameRate = new FrameRate()
  const rateLine = $('framerate')
  map.on('postrender', () => frameRate.frame(performance.now()))
  state.frameRateShown = false
  setInterval(() => {
    state.frameRate = frameRate.measure(performance.now())
    if (state.frameRateShown) rateLine.textContent = frameRateText(state.frameRate)
  }, 500)
  document.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement || (e.key !== 'f' && e.key !== 'F')) return
    state.frameRateShown = !state.frameRateShown
    rateLine.hidden = !state.frameRateShown
    rateLine.textContent = frameRateText(frameRate.measure(performance.now()))
  })
  $('title').textContent = slide.description || 'Slide'
  $('status').textContent = `${slide.width} x ${slide.height} px, ${slide.levels.length} levels, ` +
    `${derivedList.length} Scale Stain series`
  state.status = 'rendering'
  window.scalestainViewer = { map, view, slide, picker, layer }
}

async function main() {
  try {
    const study = params.get('study')
    if (study) await showSlide(study)
    else await showStudies()
  } catch (e) {
    fail(e)
  }
}
main()
