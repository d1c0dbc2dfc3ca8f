// Displays one series (index.html?page=viewer&study=UID&series=UID) from the DICOMweb server behind
// /dicom-web the way Slim does: dicomweb-client retrieves the series metadata, every VOLUME/THUMBNAIL
// instance becomes a VLWholeSlideMicroscopyImage, a VolumeImageViewer renders them and every optical path
// is shown.
// window.viewerState tells the test driver how far it got; window.viewerGeometry() maps base-level pixel
// positions of the slide to positions in the page, from the OpenLayers view's extent.
/* global DICOMwebClient, dicomMicroscopyViewer, note, failed, exposeViewer, runPage */

document.title = 'Scale Stain map in dicom-microscopy-viewer'

async function main() {
  const params = new URLSearchParams(window.location.search)
  const studyInstanceUID = params.get('study')
  const seriesInstanceUID = params.get('series')
  const client = new DICOMwebClient.api.DICOMwebClient({ url: `${window.location.origin}/dicom-web` })
  const metadata = await client.retrieveSeriesMetadata({ studyInstanceUID, seriesInstanceUID })
  const images = []
  for (const m of metadata) {
    const image = new dicomMicroscopyViewer.metadata.VLWholeSlideMicroscopyImage({ metadata: m })
    const flavor = image.ImageType[2]
    if (flavor === 'VOLUME' || flavor === 'THUMBNAIL') images.push(image)
  }
  window.viewerState.images = images.length
  note(`${metadata.length} instances, ${images.length} VOLUME/THUMBNAIL`)
  if (images.length === 0) throw new Error('the series has no VOLUME or THUMBNAIL instance')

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
  exposeViewer(viewer)
}

runPage(main)
