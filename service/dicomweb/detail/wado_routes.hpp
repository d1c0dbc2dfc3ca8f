// WADO-RS (PS3.18 10.4): instance, series and study metadata as DICOM JSON with BulkDataURIs, frames as
// multipart/related with transfer syntax negotiation, and the Pixel Data bulk data. Instance resources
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
