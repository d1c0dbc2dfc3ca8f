// The job API: GET /api/v1/jobs[?state=S&series=UID&limit=N] (newest first, default limit 100, at most
// 1000) answers {"jobs":[JOB,...]}; GET /api/v1/jobs/{id} answers one JOB:
//   {"id":7,"state":"done","series":"1.2.3","attempts":1,"progress":1,"error":"",
//    "derived_series":["1.2.9"],"plan":{"stain":"H-DAB","channel":"dab","rule":""},
//    "created_at_ms":1714567890123,"started_at_ms":...,"finished_at_ms":...}
// (times in Unix epoch milliseconds, null when not reached). An unknown state, a limit out of range or an
// id that is not a positive number is 400 invalid_argument; an unknown id is 404 not_found.
#pragma once

#include <string>

#include "service/http/http_server.hpp"
#include "service/jobs/job_queue.hpp"

namespace scalestain {

// The JSON object of one job (the JOB above). Pure.
std::string job_json(const Job& job);

// Adds both routes. `queue` must outlive the server; handlers only read it (thread-safe).
void add_job_routes(HttpRouter& router, JobQueue& queue);

}  // namespace scalestain
