// What the test pages share: window.viewerState (how far the page got, for the test driver) with note and
// failed, window.viewerGeometry (page positions of base level pixel positions through an OpenLayers map of
// dicom-microscopy-viewer, and the viewer's controls drawn over the image), which page script runs and how.
/* global dicomMicroscopyViewer */
/* exported note, failed, viewerGeometryOf, exposeViewer, renderVolumeViewer, runPage, loadPageScript */
window.viewerState = { status: 'starting', errors: [], events: [], rendercomplete: 0, images: 0 }

function note(message) {
  window.viewerState.events.push(message)
}

function failed(message) {
  window.viewerState.errors.push(String(message))
  window.viewerState.status = 'error'
}

// Page positions (CSS pixels) of base level pixel positions [column, row] of the displayed series, through
// the OpenLayers view (its extent, resolution and rotation: the viewer shows the slide coordinate system,
// so Image Orientation (Slide) may turn the image). The tile source's y axis is -(row + 1).
function viewerGeometryOf(map) {
  return (points) => {
    const view = map.getView()
    const rect = map.getTargetElement().getBoundingClientRect()
    return {
      extent: view.calculateExtent(map.getSize()),
      rotation: view.getRotation(),
      resolution: view.getResolution(),
      devicePixelRatio: window.devicePixelRatio,
      // The viewer's controls (overview map, its toggle, scale line) drawn over the image.
      controls: [...document.querySelectorAll('.ol-overlaycontainer-stopevent *')].map((e) => {
        const r = e.getBoundingClientRect()
        return [r.left, r.top, r.right, r.bottom]
      }).filter(([l, t, r, b]) => r > l && b > t && (r - l) * (b - t) < 0.1 * window.innerWidth * window.innerHeight),
      points: points.map(([col, row]) => {
        const [x, y] = map.getPixelFromCoordinate([col + 0.5, -(row + 0.5) - 1])
        return [x + rect.left, y + rect.top]
      }),
    }
  }
}

// Hands the viewer to the test driver once it renders: window.viewer, window.viewerGeometry, and a count
// of the map's rendercomplete events.
function exposeViewer(viewer) {
  const map = viewer.getMap()
  map.on('rendercomplete', () => {
    window.viewerState.rendercomplete += 1
  })
  window.viewer = viewer
  window.viewerGeometry = viewerGeometryOf(map)
  window.viewerState.status = 'rendering'
}

// Runs a page's main and reports what goes wrong. The library's web worker bundle is a UMD build that
// assigns to `this`, undefined where it runs: its TypeError is reported here though frames are decoded;
// it is noted, not counted as a failure.
// A VolumeImageViewer of `images` rendered into #viewport with every optical path shown, as Slim does. Its
// loading events are noted and its errors (events and intercepted ones) fail the page.
function renderVolumeViewer(client, images) {
  const container = document.getElementById('viewport')
  for (const name of ['loading_started', 'loading_ended', 'loading_error', 'frame_loading_error']) {
    container.addEventListener(`dicommicroscopyviewer_${name}`, (event) => {
      note(name)
      if (name.endsWith('error')) failed(`${name}: ${JSON.stringify(event.detail && event.detail.payload)}`)
    })
  }
  const viewer = new dicomMicroscopyViewer.viewer.VolumeImageViewer({
    client,
    metadata: images,
    errorInterceptor: (error) => {
      failed(`viewer: ${error && error.message ? error.message : error}`)
      return error
    },
  })
  viewer.render({ container })
  for (const opticalPath of viewer.getAllOpticalPaths()) {
    viewer.showOpticalPath(opticalPath.identifier)
    note(`showing optical path ${opticalPath.identifier}`)
  }
  return viewer
}

function runPage(main) {
  window.addEventListener('error', (event) => {
    if (/setting 'dicomMicroscopyViewer'/.test(event.message)) note(`library worker: ${event.message}`)
    else failed(`page: ${event.message}`)
  })
  window.addEventListener('unhandledrejection', (event) => failed(`page: ${event.reason}`))
  main().catch((error) => failed(error && error.stack ? error.stack : error))
}

// index.html serves every check: ?page=NAME loads NAME-page.js (viewer: one series; parametric-map: a
// Parametric Map over its slide), which sets the title and calls runPage.
function loadPageScript() {
  const name = new URLSearchParams(window.location.search).get('page')
  if (!/^[a-z-]+$/.test(name || '')) {
    failed(`no page script named: ?page=${name}`)
    return
  }
  const script = document.createElement('script')
  script.src = `/${name}-page.js`
  script.onerror = () => failed(`page script ${script.src} did not load`)
  document.body.appendChild(script)
}
