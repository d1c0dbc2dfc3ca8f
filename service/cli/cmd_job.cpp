// `scalestain job`: the job API of a running scalestaind, for the operator at its console. `job list`
// prints the jobs (optionally of one state) as the daemon answers them (JSON, for jq); `job retry ID`
// requeues a job that failed for good (POST /api/v1/jobs/{id}/retry, the ops role), its attempts reset.
// The bearer token comes from a file or the environment, never from the command line, where `ps` would
// show it to every user of the machine.
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "pipeline/base/error.hpp"
#include "service/cli/command_line.hpp"
#include "service/cli/commands.hpp"
#include "service/common/error_status.hpp"
#include "service/http/http_client.hpp"

namespace scalestain::cli {

namespace {

constexpr const char* kUsage =
    "usage: scalestain job list [--state STATE] [--url URL] [--token-file FILE] [--ca-file FILE]\n"
    "       scalestain job retry JOB_ID [--url URL] [--token-file FILE] [--ca-file FILE]\n\n"
    "Talks to a running scalestaind's job API. `list` prints its jobs (all, or of one STATE: queued, running,\n"
    "done, failed, skipped) as the JSON of GET /api/v1/jobs. `retry` requeues a job that failed for good\n"
    "(POST /api/v1/jobs/{id}/retry): it runs again with its attempts reset; a job that has not failed is\n"
    "refused (exit 65).\n\n"
    "--url        the daemon's HTTP address (default http://127.0.0.1:8080, its default http.port)\n"
    "--token-file a file whose first line is a bearer token of the ops role (`scalestain token add`); without\n"
    "             it the token is taken from $SCALESTAIN_TOKEN, and none is sent when that is unset too\n"
    "--ca-file    HTTPS: the CA certificates (PEM) to verify the daemon with; default: the system's\n\n"
    "Exit status: 0 done, 64 refused request or credential, 65 conflict, 66 no such job, 75 daemon not\n"
    "reachable or not ready.";

std::string token_of(const CommandLine& cl) {
    if (const auto file = cl.value("token-file")) {
        std::ifstream in(*file);
        std::string token;
        if (!in || !std::getline(in, token)) throw Error(ErrorCode::NotFound, "cannot read a token from " + *file);
        while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
        return token;
    }
    const char* env = std::getenv("SCALESTAIN_TOKEN");
    return env ? env : "";
}

// The answer's body for a success; for anything else the error its status means, with the daemon's words.
std::string answer_body(const HttpClientResponse& response, const std::string& what) {
    if (response.status >= 200 && response.status < 300) return response.body;
    std::string body = response.body;
    while (!body.empty() && (body.back() == '\n' || body.back() == '\r')) body.pop_back();
    throw Error(error_code_of_http_status(response.status),
                what + ": HTTP " + std::to_string(response.status) + " " + body);
}

}  // namespace

int run_job(const Args& args) {
    const CommandLine cl(args, OptionSpec{{"url", "token-file", "ca-file", "state"}, {}});
    if (cl.help() || cl.positionals().empty()) {
        std::puts(kUsage);
        return cl.help() ? 0 : 64;
    }
    std::string base = cl.value_or("url", "http://127.0.0.1:8080");
    while (!base.empty() && base.back() == '/') base.pop_back();
    HttpClientRequest request;
    request.bearer_token = token_of(cl);
    if (const auto ca = cl.value("ca-file")) request.ca_file = *ca;
    const std::string& command = cl.positionals()[0];
    if (command == "list") {
        cl.expect_positionals(1, "scalestain job list [--state STATE]");
        request.url = base + "/api/v1/jobs";
        if (const auto state = cl.value("state")) {
            if (state->empty() || state->find_first_not_of("abcdefghijklmnopqrstuvwxyz") != std::string::npos)
                throw Error(ErrorCode::InvalidArgument, "job state '" + *state + "' is not a state's name");
            request.url += "?state=" + *state;
        }
        std::printf("%s\n", answer_body(http_fetch(request), "listing the jobs").c_str());
        return 0;
    }
    if (command == "retry") {
        cl.expect_positionals(2, "scalestain job retry JOB_ID");
        const std::string& id = cl.positionals()[1];
        if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
            throw Error(ErrorCode::InvalidArgument, "job id '" + id + "' is not a number");
        request.method = "POST";
        request.url = base + "/api/v1/jobs/" + id + "/retry";
        const std::string body = answer_body(http_fetch(request), "retrying job " + id);
        std::fprintf(stderr, "job %s requeued\n", id.c_str());
        std::printf("%s\n", body.c_str());
        return 0;
    }
    throw Error(ErrorCode::InvalidArgument, "unknown job command '" + command + "' (list, retry)");
}

}  // namespace scalestain::cli
