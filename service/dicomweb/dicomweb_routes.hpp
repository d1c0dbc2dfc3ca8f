// DICOMweb (PS3.18) on the daemon's HTTP server, under options.prefix ("/dicom-web"):
//   QIDO-RS  GET /studies, /studies/{study}/series, /studies/{study}/series/{series}/instances, /series,
//            /instances, /studies/{study}/instances: matching as C-FIND (service/dimse/query_handler.hpp:
//            UIDs, UID lists, wildcards, date ranges) on attributes given by keyword or tag; includefield
//            (a list, or "all"), limit, offset; application/dicom+json.
//   WADO-RS  GET /studies/{study}, /studies/{study}/series/{series}, .../instances/{sop}: multipart/related;
//            type="application/dicom", one part per instance, the stored bytes for transfer-syntax=* or the
//            stored syntax, otherwise transcoded to the syntax asked for (Explicit VR Little Endian when none
//            is named, PS3.18's default), 406 when an instance cannot be sent as asked.
//            GET .../instances/{sop}/metadata, /studies/{study}/series/{series}/metadata,
//            /studies/{study}/metadata: the DICOM JSON of each instance's header (Pixel Data as a
//            BulkDataURI .../instances/{sop}/bulkdata/7FE00010, every frame as the frames resource sends
//            them); GET .../instances/{sop}/frames/{list}: multipart/related,
//            the frames as stored when asked for in their syntax (a JPEG frame as image/jpeg passes
//            through), transfer-syntax=* as stored when a browser viewer decodes that syntax and decoded
//            otherwise, transcoded on request to Explicit VR Little Endian (application/octet-stream),
//            JPEG baseline (image/jpeg) or JPEG 2000 lossless (image/jp2), 406 otherwise. Instance
//            metadata and frames carry an ETag and Cache-Control immutable (stored instances never change).
//            GET .../frames/{n}/rendered, .../instances/{sop}/rendered, .../instances/{sop}/thumbnail,
//            /studies/{study}/series/{series}/thumbnail: image/jpeg or image/png with quality and viewport
//            (detail/rendered_routes.hpp).
//   STOW-RS  POST /studies, POST /studies/{study}: multipart/related; type="application/dicom", each part
//            into the same intake as C-STORE (file durable before the answer), answered with the Referenced
//            and Failed SOP Sequences; 200 all stored, 202 some, 409 none, 415 another media type.
//   CORS     options.cors_origins ("*" for any); empty sends no CORS headers. OPTIONS answers preflights.
// Instance, frames and bulk data answers are streamed (one instance or frame read or transcoded at a time,
// chunked), a frames request lists at most max_frames_per_request frames, and one client has at most
// max_concurrent_per_client instance, frames, bulk data and rendered requests in progress. A QIDO-RS key that is
// not matched on (unknown to the catalog, binary) matches everything and is named in a Warning header;
// binary attributes (Pixel Data) are never returned by QIDO-RS.
// Errors: 400 bad query parameter or frame list, 404 unknown UID, 406, 413 (the server's body limit, too
// many frames), 415, 503 (the client's concurrency limit, with Retry-After).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "service/http/http_server.hpp"

namespace scalestain {

class InstanceCatalog;
class InstanceStore;
class InstanceIntake;

struct DicomWebOptions {
    std::string prefix = "/dicom-web";
    std::vector<std::string> cors_origins;  // allowed Origin values; "*" allows every origin
    std::size_t max_cached_instances = 32;  // open instances kept for frame reads
    // The largest image rendered whole (instances/{i}/rendered, thumbnails), in pixels: 16 Mpixel, 48 MiB
    // of RGB while it is encoded.
    std::uint64_t max_rendered_pixels = 1ull << 24;
    // The frames one WADO-RS frames request may list (413 above): a viewer asks for one at a time.
    std::size_t max_frames_per_request = 256;
    // Instance retrieve, frames, bulk data and rendered requests of one client (by address) in progress at once, a
    // streamed answer until its last byte is sent; more get 503 with Retry-After.
    std::size_t max_concurrent_per_client = 8;
};

// Adds the routes. `catalog` (and `store`, `intake` when given) must outlive the server. Without a store
// and an intake, STOW-RS is not offered (POST answers 405).
void add_dicomweb_routes(HttpRouter& router, InstanceCatalog& catalog, InstanceStore* store, InstanceIntake* intake,
                         DicomWebOptions options = {});

}  // namespace scalestain
