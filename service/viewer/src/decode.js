// Frame decoders: JPEG source tiles by the browser's own decoder (no colour conversion); JPEG 2000 by OpenJPEG
// compiled to WebAssembly; RLE Lossless (PS3.5 G) here; uncompressed. Importance maps are 8-bit MONOCHROME2.
const RLE = '1.2.840.10008.1.2.5'

// PS3.5 Annex G: a header of 16 little-endian uint32 (segment count, segment offsets), each segment PackBits;
// 8-bit samples: one segment per component. Returns `components` interleaved samples per pixel.
export function decodeRle(bytes, width, height, components) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength)
  const segments = view.getUint32(0, true)
  if (segments !== components) throw new Error(`RLE frame of ${segments} segments, expected ${components}`)
  const n = width * height
  const out = new Uint8Array(n * components)
  for (let s = 0; s < segments; s++) {
    let i = view.getUint32(4 + 4 * s, true)
    const end = s + 1 < segments ? view.getUint32(8 + 4 * s, true) : bytes.length
    let o = 0
    while (i < end && o < n) {
      const c = (bytes[i++] << 24) >> 24
      if (c >= 0) {
        for (let k = 0; k <= c && o < n; k++) out[(o++) * components + s] = bytes[i++]
      } else if (c !== -128) {
        const v = bytes[i++]
        for (let k = 0; k < 1 - c && o < n; k++) out[(o++) * components + s] = v
      }
    }
  }
  return out
}
import OpenJPEGWASM from '@cornerstonejs/codec-openjpeg/decodewasmjs'

// A source tile as RGBA: JPEG (the usual), JPEG 2000 or uncompressed RGB.
export async function decodeSource({ bytes, syntax }, width, height) {
  if (bytes[0] === 0xff && bytes[1] === 0xd8) return decodeJpeg(bytes, width, height)
  const out = new Uint8ClampedArray(width * height * 4)
  let rgb = null
  if (syntax === RLE) rgb = decodeRle(bytes, width, height, 3)
  else if (bytes.length === width * height * 3) rgb = bytes
  else if (isJ2k(bytes)) rgb = await decodeJ2k(bytes, width, height, 3)
  else throw new Error(`source frame of ${bytes.length} bytes is neither JPEG, JPEG 2000 nor uncompressed RGB`)
  for (let i = 0; i < width * height; i++) {
    out[4 * i] = rgb[3 * i]
    out[4 * i + 1] = rgb[3 * i + 1]
    out[4 * i + 2] = rgb[3 * i + 2]
    out[4 * i + 3] = 255
  }
  return out
}

export async function decodeJpeg(bytes, width, height) {
  const bitmap = await createImageBitmap(new Blob([bytes], { type: 'image/jpeg' }),
    { colorSpaceConversion: 'none', premultiplyAlpha: 'none' })
  const canvas = new OffscreenCanvas(width, height)
  const ctx = canvas.getContext('2d', { willReadFrequently: true })
  ctx.drawImage(bitmap, 0, 0)
  bitmap.close()
  return ctx.getImageData(0, 0, width, height).data
}

let codec = null
function openjpeg() {
  if (!codec) {
    codec = OpenJPEGWASM({ locateFile: (file) => new URL(file, import.meta.url).href })
      .then((module) => ({ module, decoder: new module.J2KDecoder() }))
  }
  return codec
}

const isJ2k = (b) => (b[0] === 0xff && b[1] === 0x4f && b[2] === 0xff && b[3] === 0x51) ||
  (b[4] === 0x6a && b[5] === 0x50 && b[6] === 0x20 && b[7] === 0x20)

export async function decodeMap({ bytes, syntax }, width, height) {
  if (syntax === RLE) return decodeRle(bytes, width, height, 1)
  if (bytes.length === width * height) return bytes
  if (!isJ2k(bytes)) throw new Error(`importance map frame of ${bytes.length} bytes is neither RLE, JPEG 2000 nor raw (JPEG-LS is not decoded)`)
  return decodeJ2k(bytes, width, height, 1)
}

// JPEG 2000 of `components` 8-bit components, interleaved, cropped or padded to width x height.
async function decodeJ2k(bytes, width, height, components) {
  const { decoder } = await openjpeg()
  decoder.getEncodedBuffer(bytes.length).set(bytes)
  decoder.decode()
  const info = decoder.getFrameInfo()
  if (info.componentCount !== components || info.bitsPerSample !== 8)
    throw new Error(`JPEG 2000 frame: ${info.componentCount} components of ${info.bitsPerSample} bits, ` +
      `expected ${components} of 8`)
  const decoded = decoder.getDecodedBuffer()
  const out = new Uint8Array(width * height * components)
  const row = Math.min(width, info.width) * components
  for (let y = 0; y < Math.min(height, info.height); y++)
    out.set(decoded.subarray(y * info.width * components, y * info.width * components + row), y * width * components)
  return out
}
