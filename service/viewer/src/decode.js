// Frame decoders: JPEG source tiles by the browser's own decoder (no colour conversion), importance map
// tiles (8-bit MONOCHROME2) from JPEG 2000 by OpenJPEG compiled to WebAssembly, or uncompressed.
import OpenJPEGWASM from '@cornerstonejs/codec-openjpeg/decodewasmjs'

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

export async function decodeMap(bytes, width, height) {
  if (bytes.length === width * height) return bytes
  if (!isJ2k(bytes)) throw new Error(`importance map frame of ${bytes.length} bytes is neither JPEG 2000 nor raw`)
  const { decoder } = await openjpeg()
  decoder.getEncodedBuffer(bytes.length).set(bytes)
  decoder.decode()
  const info = decoder.getFrameInfo()
  if (info.componentCount !== 1 || info.bitsPerSample !== 8)
    throw new Error(`importance map frame: ${info.componentCount} components of ${info.bitsPerSample} bits`)
  const decoded = decoder.getDecodedBuffer()
  const out = new Uint8Array(width * height)
  for (let y = 0; y < Math.min(height, info.height); y++)
    out.set(decoded.subarray(y * info.width, y * info.width + Math.min(width, info.width)), y * width)
  return out
}
