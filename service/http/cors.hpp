// CORS response headers for browser clients served from other origins (http.cors_origins): DICOMweb's
// answers and the token check's refusals of them, so a cross-origin viewer can read a 401 and ask for a token.
#pragma once

#include <string>
#include <vector>

#include "service/http/http_server.hpp"

namespace scalestain {

// Adds Access-Control-Allow-Origin (the request's Origin, or "*" when `origins` holds "*"), Vary: Origin and
// Access-Control-Expose-Headers when the request's Origin is allowed; nothing when `origins` is empty.
void add_cors(const std::vector<std::string>& origins, const HttpRequest& request, HttpResponse& response);

}  // namespace scalestain
