// DICOMweb routes (read-only: no STOW-RS) on a temporary store holding the DICOM files of tests/data/dicom,
// dispatched through the router as the HTTP server does, for the tests of bounds and odd requests.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "catalog_test_support.hpp"
#include "http_request_support.hpp"
#include "service/dicomweb/dicomweb_routes.hpp"
#include "service/http/http_server.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/instance_store.hpp"
#include "temp_dir.hpp"

namespace scalestain::test {

// A GET of `target` (path and query) as the HTTP server hands it to the router.
inline HttpRequest get_request(const std::string& target, std::map<std::string, std::string> headers = {},
                               const std::string& client = "127.0.0.1") {
    return make_request("GET", target, std::move(headers), client);
}

class DicomWebFiles {
    TempDir dir_;  // first: outlives what is stored in it
    std::unique_ptr<InstanceStore> store_;

public:
    // w2d_raw.dicom (native, 8-bit RGB), w2d_jpeg.dicom (JPEG baseline), hd_sm_image.dcm, in that order.
    explicit DicomWebFiles(DicomWebOptions options = {}) {
        store_ = std::make_unique<InstanceStore>(dir_.path());
        for (const char* name : {"w2d_raw.dicom", "w2d_jpeg.dicom", "hd_sm_image.dcm"})
            metas.push_back(store_data_file(*store_, name));
        catalog = std::make_unique<InstanceCatalog>(dir_.path());
        add_dicomweb_routes(router, *catalog, nullptr, nullptr, std::move(options));
    }

    // The router's answer as it is, a streamed body not read yet.
    HttpResponse dispatch(const std::string& target, std::map<std::string, std::string> headers = {},
                          const std::string& client = "127.0.0.1") {
        return router.dispatch(get_request(target, std::move(headers), client));
    }

    // The answer with its body whole, as a client reads it.
    HttpResponse get(const std::string& target, std::map<std::string, std::string> headers = {},
                     const std::string& client = "127.0.0.1") {
        HttpResponse r = dispatch(target, std::move(headers), client);
        r.body = whole_body(r);
        return r;
    }

    std::string instance_path(const InstanceMeta& m) const {
        return "/dicom-web/studies/" + m.study_instance_uid + "/series/" + m.series_instance_uid + "/instances/" +
               m.sop_instance_uid;
    }

    std::string file_of(const InstanceMeta& m) { return catalog->find_instance(m.sop_instance_uid)->path; }

    std::vector<InstanceMeta> metas;
    std::unique_ptr<InstanceCatalog> catalog;
    HttpRouter router;
};

}  // namespace scalestain::test
