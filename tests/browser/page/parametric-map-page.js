// Shows a source slide (index.html?page=parametric-map&study=UID&source=UID) and overlays a Parametric Map
// series (&map=UID) on it the way Slim does: the slide's VOLUME instances in a VolumeImageViewer with every
// optical path shown, the map's instances given to addParameterMappings, each mapping shown with
// showParameterMapping at an opacity (&opacity=, the blending factor) and a palette (&colour=R,G,B): stored
// value 0 transparent, every other value the colour, once the viewer's map has its container (see below).
// window.setOverlay(visible) shows or hides the mappings, so that the test driver can compare the same view
// with and without them; window.viewerState and window.viewerGeometry as in viewer-page.js.
/* global DICOMwebClient, dicomMicroscopyViewer, note, failed, exposeViewer, renderVolumeViewer, runPage */
window.viewerState.mappings = 0
document.title = 'Scale Stain Parametric Map over its slide in dicom-microscopy-viewer'

// Orthanc writes BulkDataURIs (the source's ICC profile) against its own address; the page reaches
// DICOMweb through its own origin (as Slim does behind a reverse proxy), so they are rewritten to it.
function sameOrigin(metadata) {
  const visit = (value) => {
    if (Array.isArray(value)) value.forEach(visit)
    else if (value && typeof value === 'object') {
      if (typeof value.BulkDataURI === 'string') {
        const uri = new URL(value.BulkDataURI, window.location.origin)
        value.BulkDataURI = `${window.location.origin}${uri.pathname}${uri.search}`
      }
      Object.values(value).forEach(visit)
    }
  }
  visit(metadata)
  return metadata
}

async function main() {
  const params = new URLSearchParams(window.location.search)
  const studyInstanceUID = params.get('study')
  const opacity = Number(params.get('opacity'))
  const colour = params.get('colour').split(',').map(Number)
  const client = new DICOMwebClient.api.DICOMwebClient({ url: `${window.location.origin}/dicom-web` })
  const source = sameOrigin(await client.retrieveSeriesMetadata({ studyInstanceUID, seriesInstanceUID: params.get('source') }))
  const images = source.map((m) => new dicomMicroscopyViewer.metadata.VLWholeSlideMicroscopyImage({ metadata: m }))
    .filter((image) => image.ImageType[2] === 'VOLUME')
  window.viewerState.images = images.length
  const maps = (await client.retrieveSeriesMetadata({ studyInstanceUID, seriesInstanceUID: params.get('map') }))
    .map((m) => new dicomMicroscopyViewer.metadata.ParametricMap({ metadata: m }))
  note(`${images.length} source VOLUME instances, ${maps.length} Parametric Map instances`)

  const viewer = renderVolumeViewer(client, images)
  viewer.addParameterMappings(maps)
  const mappings = viewer.getAllParameterMappings()
  window.viewerState.mappings = mappings.length
  // 256 entries for the stored values 0..255 (the map's Frame VOI LUT window): 0 is no stain.
  const palette = [[0, 0, 0, 0]]
  for (let i = 1; i < 256; i++) palette.push([...colour, 1])
  const style = { opacity, limitValues: [0, 255], paletteColorLookupTable: { data: palette } }
  window.setOverlay = (visible) => {
    for (const mapping of mappings) {
      if (visible) viewer.showParameterMapping(mapping.uid, style)
      else viewer.hideParameterMapping(mapping.uid)
    }
  }
  for (const mapping of mappings) note(`mapping ${mapping.label}: ${mapping.description}`)
  const map = viewer.getMap()
  // render() attaches the map to the container only after the source's ICC profiles are fetched, and
  // showParameterMapping gives the mapping's tiles their loader only when the map has its container:
  // shown before that, every tile of the mapping is made without a loader and fails ("u is not a
  // function" in the bundle's DataTile source). Slim shows mappings on a click, long after; this page waits.
  if (!map.getTargetElement()) await new Promise((resolve) => map.once('change:target', resolve))
  window.setOverlay(true)
  exposeViewer(viewer)
}

runPage(main)
