// What the DICOMweb services share: media types, the URLs of resources, error answers, ETags, and the
// lookup of the instances a WADO-RS path names. Private to service/dicomweb.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "service/common/error_status.hpp"
#include "service/http/http_server.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain::dicomweb {

inline constexpr const char* kDicomJson = "application/dicom+json";
inline constexpr const char* kExplicitLittle = "1.2.840.10008.1.2.1";
inline constexpr const char* kImplicitLittle = "1.2.840.10008.1.2";
inline constexpr const char* kImmutable = "public, max-age=31536000, immutable";
inline constexpr const char* kBoundary = "scalestain-dicomweb-6b1f0e2a";

struct Attr {
    std::uint16_t group, element;
    const char* vr;
};

inline constexpr Attr kStudyInstanceUid{0x0020, 0x000D, "UI"};
inline constexpr Attr kSeriesInstanceUid{0x0020, 0x000E, "UI"};
inline constexpr Attr kSopInstanceUid{0x0008, 0x0018, "UI"};
inline constexpr Attr kSopClassUid{0x0008, 0x0016, "UI"};

// The URLs of a request's resources: "http://host:port/dicom-web" and the paths under it.
struct Base {
    std::string url;
    std::string study(const std::string& s) const { return url + "/studies/" + s; }
    std::string series(const std::string& s, const std::string& x) const { return study(s) + "/series/" + x; }
    std::string instance(const std::string& s, const std::string& x, const std::string& i) const {
        return series(s, x) + "/instances/" + i;
    }
};

// The request's HttpRequest::base_url followed by `prefix`: "https://pacs.example.org/scalestain/dicom-web",
// or "/dicom-web" alone when the base is unknown. No header is read here.
Base base_of(const HttpRequest& request, const std::string& prefix);

// The JSON error body of the HTTP server with `status`.
HttpResponse error(int status, std::string_view code, const std::string& message);
// The error answer of a refusal (406, 415), with its status from service/common/error_status.hpp.
HttpResponse refused(HttpRefusal refusal, const std::string& message);
// A DICOM JSON answer (application/dicom+json) of `body`, spelled by json_text.
HttpResponse dicom_json(const nlohmann::ordered_json& body);
// True when the request's If-None-Match names `etag`.
bool not_modified(const HttpRequest& request, const std::string& etag);
// The value of a request header (names lower-cased), empty when absent.
std::string header(const HttpRequest& request, const char* name);

// The instances a metadata, frames or rendered request names (its study, series and instance
// parameters), after checking that they exist where named; Error(NotFound) otherwise.
std::vector<StoredInstance> instances_named(InstanceCatalog& catalog, const HttpRequest& request);

}  // namespace scalestain::dicomweb
