#include "service/dicomweb/dicomweb_routes.hpp"

#include <memory>
#include <optional>

#include "pipeline/base/error.hpp"
#include "service/common/audit.hpp"
#include "service/common/error_status.hpp"
#include "service/dicomweb/detail/frame_cache.hpp"
#include "service/dicomweb/detail/qido_routes.hpp"
#include "service/dicomweb/detail/rendered_routes.hpp"
#include "service/dicomweb/detail/stow_routes.hpp"
#include "service/dicomweb/detail/wado_routes.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/http/client_slots.hpp"
#include "service/http/cors.hpp"
#include "service/http/query_string.hpp"

namespace scalestain {
namespace {

using namespace dicomweb;

// The services behind the routes, one per PS3.18 service; STOW-RS only with a store and an intake.
struct DicomWeb {
    DicomWeb(InstanceCatalog& catalog, InstanceStore* store, InstanceIntake* intake, DicomWebOptions o)
        : options(std::move(o)),
          qido(catalog, options.prefix),
          frames(options.max_cached_instances),
          wado(catalog, frames, options.prefix, options.max_frames_per_request),
          slots(options.max_concurrent_per_client),
          rendered(catalog, frames, options.prefix, options.max_rendered_pixels) {
        if (store && intake) stow.emplace(*store, *intake, options.prefix);
    }

    DicomWebOptions options;
    QidoRoutes qido;
    FramesCache frames;
    WadoRoutes wado;
    ClientSlots slots;  // of the costly routes: instances, frames, bulk data, rendered
    RenderedRoutes rendered;
    std::optional<StowRoutes> stow;
};

// ------------------------------------------------------------------------------------------ audit

// The audit line of a QIDO-RS or WADO-RS request: the study and series its path names, else those its
// query matches on (QIDO: StudyInstanceUID / 0020000D, SeriesInstanceUID / 0020000E).
void audit_read(const char* how, const HttpRequest& request, int status) {
    const auto named = [&](const char* param, const char* keyword, const char* tag) {
        if (const auto it = request.params.find(param); it != request.params.end()) return it->second;
        for (const auto& [key, value] : parse_query(request.query))
            if (key == keyword || key == tag) return value;
        return std::string();
    };
    const std::string study = named("study", "StudyInstanceUID", "0020000D");
    const std::string series = named("series", "SeriesInstanceUID", "0020000E");
    const std::string instance = request.params.count("instance") ? request.params.at("instance") : std::string();
    audit({request.principal, how, study, series, request.client, std::to_string(status), instance});
}

// The answer to a client over its concurrency limit: the limit's status, and when to try again.
HttpResponse busy(const std::string& client, std::size_t limit) {
    HttpResponse r = error(http_status(ErrorCode::ResourceExhausted), to_string(ErrorCode::ResourceExhausted),
                           "client " + client + " already has " + std::to_string(limit) +
                               " instance, frames, bulk data or rendered requests in progress "
                               "(http.max_concurrent_per_client); retry when one is done");
    r.headers["Retry-After"] = "1";
    return r;
}

}  // namespace

void add_dicomweb_routes(HttpRouter& router, InstanceCatalog& catalog, InstanceStore* store, InstanceIntake* intake,
                         DicomWebOptions options) {
    auto web = std::make_shared<DicomWeb>(catalog, store, intake, std::move(options));
    const std::string& prefix = web->options.prefix;
    // Every answer, errors included, goes through here: PS3.18 statuses and the CORS headers.
    // Reads are audited here, one line per request; STOW-RS audits each instance it stores (`how` empty).
    // `costly`: the request takes one of its client's slots, until its answer is made or, streamed, sent.
    const auto wrap = [web](const char* how, auto handler, bool costly = false) {
        return [web, how, handler, costly](const HttpRequest& request) {
            HttpResponse response;
            try {
                std::shared_ptr<void> slot;
                if (costly && !(slot = web->slots.try_take(request.client))) {
                    response = busy(request.client, web->slots.per_client());
                } else {
                    response = handler(*web, request);
                    if (slot && response.stream)
                        response.stream = [slot, next = std::move(response.stream)] { return next(); };
                }
            } catch (const Error& e) {
                response = error(http_status(e.code()), to_string(e.code()), e.what());
            } catch (const std::exception& e) {
                response = error(500, "internal", e.what());
            }
            add_cors(web->options.cors_origins, request, response);
            if (*how) audit_read(how, request, response.status);
            return response;
        };
    };
    const auto wrap_costly = [wrap](const char* how, auto handler) { return wrap(how, handler, true); };
    const auto preflight = [web](const std::string& methods) {
        return [web, methods](const HttpRequest& request) {
            HttpResponse response;
            response.status = 204;
            response.headers["Allow"] = methods;
            add_cors(web->options.cors_origins, request, response);
            if (response.headers.count("Access-Control-Allow-Origin")) {
                response.headers["Access-Control-Allow-Methods"] = methods;
                const auto asked = request.headers.find("access-control-request-headers");
                response.headers["Access-Control-Allow-Headers"] =
                    asked != request.headers.end() ? asked->second
                                                   : "Accept, Content-Type, If-None-Match, Authorization";
                response.headers["Access-Control-Max-Age"] = "600";
            }
            return response;
        };
    };
    struct Qido {
        const char* pattern;
        QidoLevel level;
    };
    const Qido qidos[] = {{"/studies", QidoLevel::Study},
                          {"/studies/{study}/series", QidoLevel::Series},
                          {"/studies/{study}/series/{series}/instances", QidoLevel::Instance},
                          {"/series", QidoLevel::Series},
                          {"/instances", QidoLevel::Instance},
                          {"/studies/{study}/instances", QidoLevel::Instance}};
    for (const Qido& q : qidos) {
        const QidoLevel level = q.level;
        router.add("GET", prefix + q.pattern,
                   wrap("QIDO", [level](DicomWeb& w, const HttpRequest& r) { return w.qido.search(r, level); }));
        const bool post = std::string(q.pattern) == "/studies" && web->stow.has_value();
        router.add("OPTIONS", prefix + q.pattern, preflight(post ? "GET, HEAD, POST, OPTIONS" : "GET, HEAD, OPTIONS"));
    }
    for (const char* pattern : {"/studies/{study}/metadata", "/studies/{study}/series/{series}/metadata",
                                "/studies/{study}/series/{series}/instances/{instance}/metadata"}) {
        router.add("GET", prefix + pattern,
                   wrap("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.wado.metadata(r); }));
        router.add("OPTIONS", prefix + pattern, preflight("GET, HEAD, OPTIONS"));
    }
    // Instances retrieved: costly like frames, a slot of the client's until the last byte is sent.
    for (const char* pattern : {"/studies/{study}", "/studies/{study}/series/{series}",
                                "/studies/{study}/series/{series}/instances/{instance}"}) {
        router.add("GET", prefix + pattern,
                   wrap_costly("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.wado.instances(r); }));
        const bool post = std::string(pattern) == "/studies/{study}" && web->stow.has_value();
        router.add("OPTIONS", prefix + pattern, preflight(post ? "GET, HEAD, POST, OPTIONS" : "GET, HEAD, OPTIONS"));
    }
    const std::string frames = prefix + "/studies/{study}/series/{series}/instances/{instance}/frames/{frames}";
    router.add("GET", frames, wrap_costly("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.wado.frames(r); }));
    router.add("OPTIONS", frames, preflight("GET, HEAD, OPTIONS"));
    const std::string instance = prefix + "/studies/{study}/series/{series}/instances/{instance}";
    const std::pair<std::string, HttpResponse (RenderedRoutes::*)(const HttpRequest&)> pictures[] = {
        {frames + "/rendered", &RenderedRoutes::frame},
        {instance + "/rendered", &RenderedRoutes::instance},
        {instance + "/thumbnail", &RenderedRoutes::thumbnail},
        {prefix + "/studies/{study}/series/{series}/thumbnail", &RenderedRoutes::thumbnail}};
    for (const auto& [pattern, method] : pictures) {
        router.add("GET", pattern, wrap_costly("WADO", [method](DicomWeb& w, const HttpRequest& r) {
                       return (w.rendered.*method)(r);
                   }));
        router.add("OPTIONS", pattern, preflight("GET, HEAD, OPTIONS"));
    }
    const std::string bulk = prefix + "/studies/{study}/series/{series}/instances/{instance}/bulkdata/{tag}";
    router.add("GET", bulk,
               wrap_costly("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.wado.pixel_data(r); }));
    router.add("OPTIONS", bulk, preflight("GET, HEAD, OPTIONS"));
    if (web->stow.has_value()) {
        router.add("POST", prefix + "/studies",
                   wrap("", [](DicomWeb& w, const HttpRequest& r) { return w.stow->store(r); }));
        router.add("POST", prefix + "/studies/{study}",
                   wrap("", [](DicomWeb& w, const HttpRequest& r) { return w.stow->store(r); }));
    }
}

}  // namespace scalestain
