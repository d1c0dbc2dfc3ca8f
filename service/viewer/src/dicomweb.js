// A small DICOMweb (PS3.18) client: QIDO-RS searches, WADO-RS series metadata and frames.
// The base URL is a parameter (same origin /dicom-web by default); nothing else is fetched. Every request
// carries the bearer token when there is one (auth.js); a 401 asks for one once and repeats the request.

import { withToken, askToken } from './auth.js'

export class DicomWeb {
  constructor(base) {
    this.base = base.replace(/\/+$/, '')
    this.asked = null  // the one prompt in flight: concurrent 401s (tile loads) share it
  }

  async get(path, accept) {
    const send = () => fetch(this.base + path, { headers: withToken({ Accept: accept }) })
    let answer = await send()
    if (answer.status === 401) {
      this.asked = this.asked || Promise.resolve(askToken())
      if (await this.asked) answer = await send()
    }
    return answer
  }

  async json(path) {
    const answer = await this.get(path, 'application/dicom+json')
    if (!answer.ok) throw new Error(`DICOMweb ${path}: HTTP ${answer.status}`)
    const text = await answer.text()
    return text ? JSON.parse(text) : []
  }

  studies() {
    return this.json('/studies?ModalitiesInStudy=SM&includefield=00081030&includefield=00100010&includefield=00100020')
  }

  series(study) {
    return this.json(`/studies/${study}/series?00080060=SM&includefield=0008103E`)
  }

  metadata(study, series) {
    return this.json(`/studies/${study}/series/${series}/metadata`)
  }

  // The bytes of one frame (1-based number) in its stored transfer syntax.
  async frame(study, series, sop, number) {
    const path = `/studies/${study}/series/${series}/instances/${sop}/frames/${number}`
    const answer = await this.get(path, 'multipart/related; type="application/octet-stream"; transfer-syntax=*')
    if (!answer.ok) throw new Error(`DICOMweb frame ${number} of ${sop}: HTTP ${answer.status}`)
    const body = new Uint8Array(await answer.arrayBuffer())
    const type = answer.headers.get('Content-Type') || ''
    if (!type.toLowerCase().startsWith('multipart/')) return { bytes: body, syntax: syntaxOf(type) }
    const part = firstPart(body, type)
    return { bytes: part.body, syntax: syntaxOf(part.headers) || syntaxOf(type) }
  }
}

function indexOf(haystack, needle, from) {
  outer: for (let i = from; i <= haystack.length - needle.length; i++) {
    for (let j = 0; j < needle.length; j++) if (haystack[i + j] !== needle[j]) continue outer
    return i
  }
  return -1
}

// The transfer syntax UID a Content-Type names (transfer-syntax=...), or null.
function syntaxOf(text) {
  const m = /transfer-syntax=([0-9.]+)/i.exec(text || '')
  return m ? m[1] : null
}

// The headers (text) and body of the first part of a multipart/related answer.
export function firstPart(body, contentType) {
  const match = /boundary="?([^";]+)"?/i.exec(contentType)
  if (!match) throw new Error(`multipart answer without boundary: ${contentType}`)
  const enc = new TextEncoder()
  const dash = enc.encode('--' + match[1])
  const first = indexOf(body, dash, 0)
  if (first < 0) throw new Error('multipart answer without its boundary')
  const headersEnd = indexOf(body, enc.encode('\r\n\r\n'), first)
  if (headersEnd < 0) throw new Error('multipart part without headers')
  const start = headersEnd + 4
  const end = indexOf(body, enc.encode('\r\n--' + match[1]), start)
  return { headers: new TextDecoder().decode(body.subarray(first, headersEnd)),
    body: body.subarray(start, end < 0 ? body.length : end) }
}

// The first value of an attribute of a DICOM JSON data set ("GGGGEEEE" keys).
export function value(ds, tag, index = 0) {
  const element = ds && ds[tag]
  return element && element.Value ? element.Value[index] : undefined
}

export function values(ds, tag) {
  const element = ds && ds[tag]
  return element && element.Value ? element.Value : []
}
