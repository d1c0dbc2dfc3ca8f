// The browser viewer's files (service/viewer/dist, bundled at install time) served from disk under a URL
// prefix: GET PREFIX/ is index.html, GET PREFIX/NAME a file of the folder; GET PREFIX redirects to PREFIX/.
// Names are one path segment of letters, digits, '.', '_' and '-' not starting with '.', so nothing outside
// the folder can be named, and a symbolic link in the folder is not followed (404), wherever it points; a
// 404 names the file asked for, not the folder. The folder is read at each request (an upgrade that rebundles it needs
// no restart); responses carry a Content-Type by extension, an ETag (size and modification time) and "Cache-Control:
// no-cache" (the browser revalidates: 304 when the ETag matches).
#pragma once

#include <string>

#include "service/http/http_server.hpp"

namespace scalestain {

// Adds the routes under `prefix` ("/viewer"). `folder` need not exist at start-up: until it does, every
// file answers 404 saying the viewer is not installed (the bundle step is in deploy/install-deps.sh).
void add_static_routes(HttpRouter& router, const std::string& prefix, const std::string& folder);

// The Content-Type of a file name by its extension; application/octet-stream for unknown ones.
std::string content_type_of(const std::string& name);

}  // namespace scalestain
