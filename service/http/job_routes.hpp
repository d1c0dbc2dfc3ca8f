// The job API: GET /api/v1/jobs[?state=S&series=UID&limit=N] (newest first, default limit 100, at most
// 1000) answers {"jobs":[JOB,...]}; GET /api/v1/jobs/{id} answers one JOB:
//   {"id":7,"state":"done","series":"1.2.3","study":"1.2","attempts":1,"interruptions":0,"progress":1.0,
//    "error":"",
//    "derived_series":["1.2.9"],"plan":{"stain":"H-DAB","channel":"dab","rule":""},
//    "created_at_ms":1714567890123,"started_at_ms":...,"finished_at_ms":...,
//    "viewer_url":"/viewer/?study=1.2&series=1.2.3"}
// (times in Unix epoch milliseconds, null when not reached; "study" is "" until the series is indexed;
// "viewer_url", the daemon's viewer opened on the source slide with its Scale Stain series, only for a done
// job that derived series, else null). With an outbox, each JOB also has
//   "deliveries":[{"destination":"pacs","pending":0,"sent":12,"failed":0,"last_error":""}]
// what became of the sends of its derived series, by destination (last_error: the most recent failure's
// reason, e.g. the peer accepted no presentation context; an entry that ended failed is not retried).
// POST /api/v1/jobs/{id}/retry puts a failed job back in the queue (JobQueue::retry: attempts and
// interruptions start again) and answers its JOB; a job that is not failed is 409 conflict. Each retry,
// refused ones too, is an audit line (how=JOB-RETRY). An unknown state,
// a limit out of range or an id that is not a positive number is 400 invalid_argument; an unknown id is 404 not_found.
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "service/forward/outbox.hpp"
#include "service/http/http_server.hpp"
#include "service/jobs/job_queue.hpp"

namespace scalestain {

// The viewer's URL (same origin, the URL state service/viewer/src/main.js reads) of a done job's slide, or ""
// when the job is not done, derived nothing or its study is unknown. `base_path` (HttpRequest::base_path,
// the path of http.public_url) goes first, so that the link holds behind a proxy that serves the daemon
// under a path. Pure.
std::string job_viewer_url(const Job& job, std::string_view base_path = {});

// The JSON object of one job (the JOB above), with "deliveries" when `deliveries` is given, keys in the order
// shown above. Pure.
nlohmann::ordered_json job_object(const Job& job, const std::vector<DeliverySummary>* deliveries = nullptr,
                                  std::string_view base_path = {});
// job_object as JSON text (service/common/json_text.hpp).
std::string job_json(const Job& job, const std::vector<DeliverySummary>* deliveries = nullptr,
                     std::string_view base_path = {});

// Adds the three routes. `queue` (and `outbox`, when not null) must outlive the server; handlers only read them
// (thread-safe).
void add_job_routes(HttpRouter& router, JobQueue& queue, Outbox* outbox = nullptr);

}  // namespace scalestain
