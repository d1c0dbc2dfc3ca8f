// The paper's parameter space picker: a triangle, blending factor from left (0) to right (1), sensitivity
// from top (most sensitive) to bottom, compressed towards the left where it matters little. Its background
// is the blend formula itself applied to the counterstain colour, the target stain colour and white.
// Pointer (click, drag) and keyboard (arrows, Home, End) input; onChange({blend, index}).

import { DEFAULT_COUNTER, DEFAULT_STAIN } from './slide.js'

const PAD = { left: 10, right: 96, top: 12, bottom: 12 }
const MIN_HALF = 0.1 // the apex keeps a tenth of the height, so the left end stays clickable

export class TrianglePicker {
  constructor(canvas, onChange) {
    this.canvas = canvas
    this.onChange = onChange
    this.blend = 0.5
    this.index = 0
    this.labels = []
    this.colours = { counter: DEFAULT_COUNTER, stain: DEFAULT_STAIN }
    canvas.tabIndex = 0
    canvas.setAttribute('role', 'slider')
    canvas.setAttribute('aria-label', 'Scale Stain sensitivity and blending factor')
    canvas.addEventListener('pointerdown', (e) => {
      canvas.setPointerCapture(e.pointerId)
      canvas.focus()
      this.dragging = true
      this.fromPointer(e)
    })
    canvas.addEventListener('pointermove', (e) => { if (this.dragging) this.fromPointer(e) })
    const stop = () => { this.dragging = false }
    canvas.addEventListener('pointerup', stop)
    canvas.addEventListener('pointercancel', stop)
    canvas.addEventListener('keydown', (e) => this.key(e))
  }

  get width() { return this.canvas.width - PAD.left - PAD.right }
  get height() { return this.canvas.height - PAD.top - PAD.bottom }
  get count() { return Math.max(1, this.labels.length) }

  half(blend) { return (this.height / 2) * (MIN_HALF + (1 - MIN_HALF) * blend) }

  // Canvas position of (blend, t), t in [0, 1] from top to bottom.
  position(blend, t) {
    const cy = PAD.top + this.height / 2
    const h = this.half(blend)
    return [PAD.left + blend * this.width, cy - h + 2 * h * t]
  }

  tOf(index) { return this.count > 1 ? index / (this.count - 1) : 0.5 }

  fromPointer(e) {
    const rect = this.canvas.getBoundingClientRect()
    const px = ((e.clientX - rect.left) * this.canvas.width) / rect.width
    const py = ((e.clientY - rect.top) * this.canvas.height) / rect.height
    const blend = Math.min(1, Math.max(0, (px - PAD.left) / this.width))
    const h = this.half(blend)
    const cy = PAD.top + this.height / 2
    const t = Math.min(1, Math.max(0, (py - (cy - h)) / (2 * h)))
    this.set(Math.round(blend * 100) / 100, Math.round(t * (this.count - 1)), true)
  }

  key(e) {
    let { blend, index } = this
    const step = e.shiftKey ? 0.01 : 0.05
    if (e.key === 'ArrowLeft') blend -= step
    else if (e.key === 'ArrowRight') blend += step
    else if (e.key === 'ArrowUp') index -= 1
    else if (e.key === 'ArrowDown') index += 1
    else if (e.key === 'Home') blend = 0
    else if (e.key === 'End') blend = 1
    else return
    e.preventDefault()
    this.set(Math.round(Math.min(1, Math.max(0, blend)) * 100) / 100,
      Math.min(this.count - 1, Math.max(0, index)), true)
  }

  set(blend, index, notify = false) {
    const changed = blend !== this.blend || index !== this.index
    this.blend = blend
    this.index = index
    this.canvas.setAttribute('aria-valuenow', String(blend))
    this.canvas.setAttribute('aria-valuetext', `blend ${blend.toFixed(2)}, ${this.labels[index] || ''}`)
    this.draw()
    if (notify && changed) this.onChange({ blend, index })
  }

  configure(labels, colours) {
    this.labels = labels
    this.colours = colours
    this.background = null
    this.draw()
  }

  // The triangle's fill: at blending factor f and depth t, the blend formula with importance
  // (0.35 + 0.65 t) of the stain colour over the counterstain colour.
  paintBackground() {
    const { width: w, height: h } = this.canvas
    const image = new ImageData(w, h)
    const { counter, stain } = this.colours
    const cy = PAD.top + this.height / 2
    for (let y = 0; y < h; y++) {
      for (let x = 0; x < w; x++) {
        const f = (x - PAD.left) / this.width
        if (f < 0 || f > 1) continue
        const half = this.half(f)
        const t = (y - (cy - half)) / (2 * half)
        if (t < 0 || t > 1) continue
        const alpha = (0.35 + 0.65 * (1 - t)) * Math.min(1, 2 * f)
        const white = Math.max(0, 2 * f - 1)
        const i = 4 * (y * w + x)
        for (let c = 0; c < 3; c++) {
          const background = counter[c] + (255 - counter[c]) * white
          image.data[i + c] = background * (1 - alpha) + stain[c] * alpha
        }
        image.data[i + 3] = 255
      }
    }
    this.background = image
  }

  draw() {
    const ctx = this.canvas.getContext('2d')
    if (!this.background) this.paintBackground()
    ctx.putImageData(this.background, 0, 0)
    ctx.strokeStyle = '#555'
    ctx.lineWidth = 1
    ctx.beginPath()
    const [ax, ay] = this.position(0, 0)
    const [bx, by] = this.position(1, 0)
    const [cx, cy] = this.position(1, 1)
    const [dx, dy] = this.position(0, 1)
    ctx.moveTo(ax, ay); ctx.lineTo(bx, by); ctx.lineTo(cx, cy); ctx.lineTo(dx, dy); ctx.closePath()
    ctx.stroke()
    ctx.font = '11px sans-serif'
    ctx.textBaseline = 'middle'
    this.labels.forEach((label, i) => {
      const [x, y] = this.position(1, this.tOf(i))
      ctx.fillStyle = i === this.index ? '#000' : '#555'
      ctx.fillText(`visible at ${label}`, x + 6, y)
      ctx.fillRect(x - 3, y, 3, 1)
    })
    const [mx, my] = this.position(this.blend, this.tOf(this.index))
    ctx.beginPath()
    ctx.arc(mx, my, 6, 0, 2 * Math.PI)
    ctx.fillStyle = 'rgba(255,255,255,0.85)'
    ctx.fill()
    ctx.lineWidth = 2
    ctx.strokeStyle = '#000'
    ctx.stroke()
  }
}
