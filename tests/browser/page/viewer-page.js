// Displays one series (index.html?page=viewer&study=UID&series=UID) from the DICOMweb server behind
// /dicom-web the way Slim does: dicomweb-client retrieves the series metadata, every VOLUME/THUMBNAIL
// instance becomes a VLWholeSlideMicroscopyImage, a VolumeImageViewer renders them and every optical path
// is shown.
// window.viewerState tells the test driver how far it got; window.viewerGeometry() maps base-level pixel
// positions of the slide to positions in the page, from the OpenLayers view's extent.
/* global DICOMwebClient, dicomMicroscopyViewer, note, failed, exposeViewer, renderVolumeViewer, runPage */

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

  const viewer = renderVolumeViewer(client, images)
  exposeViewer(viewer)
}

runPage(main)
