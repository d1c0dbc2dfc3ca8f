// A slide as the viewer needs it: the source pyramid's levels and the Scale Stain series derived from it,
// read from DICOMweb series metadata.
import { value, values } from './dicomweb.js'

const PRIVATE_CREATOR = 'SCALESTAIN 1.0'

// The pyramid levels of a VL Whole Slide Microscopy series (VOLUME images), largest first. A level split into
// a concatenation is one level of several parts, each holding frames offset+1 .. offset+frames.
export function levelsOf(instances) {
  const bySize = new Map()
  for (const ds of instances) {
    const type = values(ds, '00080008')
    if (type.length > 2 && type[2] !== 'VOLUME') continue
    const columns = Number(value(ds, '00480006'))
    const rows = Number(value(ds, '00480007'))
    const tileWidth = Number(value(ds, '00280011'))
    const tileHeight = Number(value(ds, '00280010'))
    if (!columns || !rows || !tileWidth || !tileHeight) continue
    const key = `${columns}x${rows}`
    const part = { sop: value(ds, '00080018'), offset: Number(value(ds, '00209228') || 0),
      frames: Number(value(ds, '00280008') || 1), concatenation: value(ds, '00209161') || null }
    let level = bySize.get(key)
    if (!level) {
      level = { columns, rows, tileWidth, tileHeight, spacing: pixelSpacing(ds), parts: [],
        across: Math.ceil(columns / tileWidth), down: Math.ceil(rows / tileHeight) }
      bySize.set(key, level)
    }
    // One copy per frame range: a second instance of the same size and range (another pyramid) is left out.
    if (!level.parts.some((p) => p.offset === part.offset)) level.parts.push(part)
  }
  for (const level of bySize.values()) level.parts.sort((a, b) => a.offset - b.offset)
  return [...bySize.values()].sort((a, b) => b.columns - a.columns)
}

// The instance and its own frame number holding frame `number` (1-based, TILED_FULL order) of a level.
export function framePart(level, number) {
  for (const p of level.parts) if (number > p.offset && number <= p.offset + p.frames) return [p.sop, number - p.offset]
  return null
}

function pixelSpacing(ds) {
  const shared = value(ds, '52009229')
  const measures = shared && value(shared, '00289110')
  const spacing = measures && values(measures, '00280030')
  return spacing && spacing.length === 2 ? spacing.map(Number) : null
}

// The private block of the Scale Stain creator: (0099,xxYY) -> value, looked up through (0099,0010..00FF).
function privateBlock(ds) {
  for (let b = 0x10; b <= 0xff; b++) {
    const creator = value(ds, `009900${b.toString(16).toUpperCase().padStart(2, '0')}`)
    if (creator === PRIVATE_CREATOR) {
      const xx = b.toString(16).toUpperCase().padStart(2, '0')
      return (yy, all = false) => (all ? values(ds, `0099${xx}${yy}`) : value(ds, `0099${xx}${yy}`))
    }
  }
  return null
}

export function hex(rgb) {
  return '#' + rgb.map((c) => Math.round(c).toString(16).padStart(2, '0')).join('')
}

export function parseHex(text) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(text || '')
  return m ? [1, 2, 3].map((i) => parseInt(m[i], 16)) : null
}

// A stain's display colour: the colour a unit optical density along its vector transmits, 255 * 10^-od
// per component (pipeline/stain_matrix.hpp, display_colour).
function displayColour(od) {
  return od.map((x) => Math.round(255 * Math.pow(10, -x)))
}

// The colours shown when a series records none: H-DAB's (pipeline/stain_presets.cpp). Spelled here only.
export const DEFAULT_STAIN = [138, 69, 43] // DAB
export const DEFAULT_COUNTER = [57, 50, 132] // hematoxylin

// What a derived series says about itself: sensitivity label and magnification, start level, stain colours.
export function describeDerived(series, instances) {
  const first = instances[0]
  const description = value(series, '0008103E') || value(first, '0008103E') || ''
  const block = privateBlock(first)
  const fromDescription = /Scale Stain\s+(.*?),\s*sensitivity\s+(\S+)/i.exec(description)
  const info = {
    uid: value(first, '0020000E'),
    description,
    label: (block && block('0B')) || (fromDescription && fromDescription[2]) || description,
    stainName: fromDescription ? fromDescription[1] : 'stain',
    startLevel: block ? Number(block('07')) : null,
    magnification: block && block('09') !== undefined ? Number(block('09')) : null,
    colour: DEFAULT_STAIN,
    counterColour: DEFAULT_COUNTER,
    colourFromMetadata: false,
    levels: levelsOf(instances),
  }
  if (info.magnification === null) {
    const m = /([\d.]+)\s*x/i.exec(info.label)
    if (m) info.magnification = Number(m[1])
  }
  if (block) {
    const od = block('03', true).map(Number)
    const channels = block('02', true)
    const target = Number(block('04'))
    if (od.length === 9 && target >= 0 && target < 3) {
      info.colour = displayColour(od.slice(3 * target, 3 * target + 3))
      const counter = target === 0 ? 1 : 0
      info.counterColour = displayColour(od.slice(3 * counter, 3 * counter + 3))
      info.colourFromMetadata = true
      if (channels[target]) info.stainName = channels[target].toUpperCase() === 'DAB' ? 'DAB' : channels[target]
    }
  }
  return info
}

export function isDerived(series) {
  return /^Scale Stain\b/i.test(value(series, '0008103E') || '')
}

// Loads a source series and the Scale Stain series derived from it in the same study.
export async function loadSlide(client, study, sourceUid) {
  const allSeries = await client.series(study)
  let source = sourceUid && allSeries.find((s) => value(s, '0020000E') === sourceUid)
  if (!source) source = allSeries.find((s) => !isDerived(s))
  if (!source) throw new Error(`study ${study} holds no source slide series`)
  const uid = value(source, '0020000E')
  const sourceInstances = await client.metadata(study, uid)
  const levels = levelsOf(sourceInstances)
  if (!levels.length) throw new Error(`series ${uid} holds no tiled pyramid levels`)
  const derived = []
  for (const s of allSeries.filter(isDerived)) {
    const instances = await client.metadata(study, value(s, '0020000E'))
    const refs = values(instances[0], '00081115').map((r) => value(r, '0020000E'))
    if (refs.length && !refs.includes(uid)) continue
    const info = describeDerived(s, instances)
    if (info.levels.length) derived.push(info)
  }
  // Most sensitive (highest magnification) first: the top of the picker.
  derived.sort((a, b) => (b.magnification || 0) - (a.magnification || 0))
  const base = levels[0]
  for (const level of levels) level.downsample = base.columns / level.columns
  for (const d of derived) {
    for (const level of d.levels) level.downsample = base.columns / level.columns
    const start = d.startLevel !== null && levels[d.startLevel] ? levels[d.startLevel].downsample
      : d.levels[0].downsample / 2
    d.startDownsample = start
    d.overviewDownsample = d.levels[d.levels.length - 1].downsample
  }
  return { study, uid, description: value(source, '0008103E') || '', levels, derived, width: base.columns,
    height: base.rows, spacing: base.spacing }
}

// zoom_fade of pipeline/blend.hpp at a (continuous) view resolution in base pixels per screen pixel.
export function zoomFade(resolution, start, overview) {
  if (resolution <= start) return 0
  if (resolution >= overview || overview <= start) return 1
  return Math.log(resolution / start) / Math.log(overview / start)
}
