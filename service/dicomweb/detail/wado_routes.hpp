// WADO-RS (PS3.18 10.4): study, series and instance resources as multipart/related application/dicom,
// their metadata as DICOM JSON with BulkDataURIs, frames as multipart/related with transfer syntax
// negotiation, and the Pixel Data bulk data. Instance resources
// carry an ETag and Cache-Control immutable (stored instances never change).
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "service/http/http_server.hpp"

namespace scalestain {
class InstanceCatalog;
class InstanceFrames;
struct StoredInstance;
}  // namespace scalestain

namespace scalestain::dicomweb {

class FramesCache;

class WadoRoutes {
public:
    WadoRoutes(InstanceCatalog& catalog, FramesCache& frames, std::string prefix, std::size_t max_frames_per_request);

    // The instances of a study, series or instance resource, one application/dicom part each, in the
    // syntax the Accept header asks for (detail/instance_negotiation.hpp): the stored bytes, or the instance
    // transcoded. Streamed one instance at a time whatever their number; 406 (naming what can be sent)
    // unless every instance can be sent as asked.
    HttpResponse instances(const HttpRequest& request);
    HttpResponse metadata(const HttpRequest& request);
    // The Pixel Data of the metadata's BulkDataURI: every frame, as the frames resource sends them.
    HttpResponse pixel_data(const HttpRequest& request);
    // The frames a request lists, at most max_frames_per_request of them (413 above). Frames answers are
    // streamed (HttpResponse::stream), one frame read or transcoded at a time, whatever their number.
    HttpResponse frames(const HttpRequest& request);

private:
    HttpResponse frames_answer(const HttpRequest& request, const StoredInstance& instance,
                               const std::shared_ptr<InstanceFrames>& source, const std::vector<int>& numbers,
                               const std::string& etag_frames);

    InstanceCatalog& catalog_;
    FramesCache& frames_;
    std::string prefix_;
    std::size_t max_frames_;
};

}  // namespace scalestain::dicomweb
