#include "service/dicomweb/detail/web_common.hpp"

#include "pipeline/base/error.hpp"
#include "service/common/json_text.hpp"

namespace scalestain::dicomweb {

Base base_of(const HttpRequest& request, const std::string& prefix) {
    // base_url is decided once per request (service/http/forwarded.hpp): empty leaves the URLs relative.
    return Base{request.base_url + prefix};
}

HttpResponse error(int status, std::string_view code, const std::string& message) {
    return HttpResponse::json(status, http_error_body(code, message));
}

HttpResponse refused(HttpRefusal refusal, const std::string& message) {
    return error(http_status(refusal),
                 refusal == HttpRefusal::NotAcceptable ? "not_acceptable" : "unsupported_media_type", message);
}

HttpResponse dicom_json(const nlohmann::ordered_json& body) {
    HttpResponse r;
    r.content_type = kDicomJson;
    r.body = json_text(body);
    return r;
}

bool not_modified(const HttpRequest& request, const std::string& etag) {
    const auto it = request.headers.find("if-none-match");
    return it != request.headers.end() &&
           (it->second == etag || it->second == "*" || it->second.find(etag) != std::string::npos);
}

std::string header(const HttpRequest& request, const char* name) {
    const auto it = request.headers.find(name);
    return it == request.headers.end() ? std::string() : it->second;
}

std::vector<StoredInstance> instances_named(InstanceCatalog& catalog, const HttpRequest& request) {
    const std::string& study = request.params.at("study");
    const auto p = [&](const char* name) -> const std::string* {
        const auto it = request.params.find(name);
        return it == request.params.end() ? nullptr : &it->second;
    };
    if (const std::string* sop = p("instance")) {
        auto found = catalog.find_instance(*sop);
        if (!found || found->meta.series_instance_uid != *p("series") || found->meta.study_instance_uid != study)
            throw Error(ErrorCode::NotFound,
                        "no instance " + *sop + " in series " + *p("series") + " of study " + study);
        return {std::move(*found)};
    }
    std::vector<SeriesRecord> series;
    if (const std::string* x = p("series")) {
        auto found = catalog.find_series(*x);
        if (!found || found->study_instance_uid != study)
            throw Error(ErrorCode::NotFound, "no series " + *x + " in study " + study);
        series.push_back(std::move(*found));
    } else {
        if (!catalog.find_study(study)) throw Error(ErrorCode::NotFound, "no study " + study);
        series = catalog.series_of_study(study);
    }
    std::vector<StoredInstance> out;
    for (const SeriesRecord& s : series)
        for (StoredInstance& i : catalog.instances_of_series(s.series_instance_uid)) out.push_back(std::move(i));
    return out;
}

}  // namespace scalestain::dicomweb
