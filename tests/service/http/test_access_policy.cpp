// The access policy: the role each route needs, and the gate through a router: 401 with the Bearer
// challenge (and error="invalid_token" for an unknown token), 403 for another role, open routes without a
// token, the refusal counted by reason and logged without the token, the principal passed to the route.
#include <gtest/gtest.h>

#include "http_request_support.hpp"
#include "log_capture.hpp"
#include "pipeline/base/sha256.hpp"
#include "service/common/metrics.hpp"
#include "service/http/access_policy.hpp"

using namespace scalestain;

TEST(AccessPolicy, RequiredRolePerRoute) {
    EXPECT_EQ(required_role("GET", "/healthz"), std::nullopt);
    EXPECT_EQ(required_role("GET", "/readyz"), std::nullopt);
    EXPECT_EQ(required_role("GET", "/viewer/"), std::nullopt);
    EXPECT_EQ(required_role("GET", "/viewer/viewer.js"), std::nullopt);
    EXPECT_EQ(required_role("OPTIONS", "/dicom-web/studies"), std::nullopt);
    EXPECT_EQ(required_role("GET", "/metrics"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/api/v1/jobs"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/api/v1/jobs/3"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/dicom-web/studies"), AccessRole::Viewer);
    EXPECT_EQ(required_role("HEAD", "/dicom-web/studies/1.2/series/3.4/instances/5.6/frames/1"), AccessRole::Viewer);
    EXPECT_EQ(required_role("POST", "/dicom-web/studies"), AccessRole::Ingest);
    EXPECT_EQ(required_role("POST", "/dicom-web/studies/1.2"), AccessRole::Ingest);
    // Deny by default: unknown paths and look-alike prefixes need ops.
    EXPECT_EQ(required_role("GET", "/"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/viewerx"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/dicom-webx/studies"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/healthz/x"), AccessRole::Ops);
    EXPECT_EQ(required_role("GET", "/web/studies", "/web"), AccessRole::Viewer);
}

namespace {

struct GatedRouter {
    GatedRouter()
        : failures(registry.counter_family("auth_failures_total", "refusals", {"reason"})),
          gate(parse_token_file("mon ops sha256:" + to_hex(sha256("ops-secret")) +
                                    "\nalice viewer sha256:" + to_hex(sha256("viewer-secret")) +
                                    "\nscanner ingest subject:CN=scanner,O=Example Hospital\n",
                                "tokens"),
               "/dicom-web", &failures) {
        const auto who = [](const HttpRequest& r) { return HttpResponse::text(200, "principal=" + r.principal); };
        router.add("GET", "/metrics", who);
        router.add("GET", "/healthz", who);
        router.add("GET", "/dicom-web/studies", who);
        router.add("OPTIONS", "/dicom-web/studies", who);
        router.add("POST", "/dicom-web/studies", who);
        router.set_gate(gate.as_router_gate());
    }

    HttpResponse get(const std::string& path, const std::string& authorization = "", const std::string& method = "GET",
                     const std::string& certificate = "") {
        HttpRequest r = test::make_request(method, path, {}, "192.0.2.7");
        r.client_certificate = certificate;
        if (!authorization.empty()) r.headers["authorization"] = authorization;
        return router.dispatch(r);
    }

    double count(const std::string& reason) { return double(failures.with({reason}).value()); }

    MetricsRegistry registry;
    MetricFamily<Counter>& failures;
    AccessGate gate;
    HttpRouter router;
};

}  // namespace

TEST(AccessGate, MissingTokenIs401WithTheBearerChallenge) {
    GatedRouter g;
    const HttpResponse r = g.get("/metrics");
    EXPECT_EQ(r.status, 401);
    EXPECT_EQ(r.headers.at("WWW-Authenticate"), "Bearer realm=\"scalestain\"");
    EXPECT_EQ(g.count("missing"), 1);
    EXPECT_EQ(g.get("/metrics", "Basic bW9uOm9wcy1zZWNyZXQ=").status, 401);  // another scheme is no token
    EXPECT_EQ(g.count("missing"), 2);
}

TEST(AccessGate, UnknownTokenIs401InvalidTokenAndNeverLogged) {
    const test::LogCapture log;
    GatedRouter g;
    const HttpResponse r = g.get("/dicom-web/studies", "Bearer not-a-token-at-all");
    EXPECT_EQ(r.status, 401);
    EXPECT_EQ(r.headers.at("WWW-Authenticate"), "Bearer realm=\"scalestain\", error=\"invalid_token\"");
    EXPECT_EQ(g.count("invalid"), 1);
    const auto lines = log.with("event=http_auth_failed");
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_NE(lines[0].find("reason=invalid"), std::string::npos) << lines[0];
    EXPECT_NE(lines[0].find("client=192.0.2.7"), std::string::npos) << lines[0];
    EXPECT_NE(lines[0].find("path=/dicom-web/studies"), std::string::npos) << lines[0];
    EXPECT_EQ(lines[0].find("not-a-token-at-all"), std::string::npos) << lines[0];
}

TEST(AccessGate, OtherRoleIs403AndTheRightOnePassesWithItsName) {
    GatedRouter g;
    EXPECT_EQ(g.get("/metrics", "Bearer viewer-secret").status, 403);
    EXPECT_EQ(g.get("/dicom-web/studies", "Bearer ops-secret").status, 403);
    EXPECT_EQ(g.count("forbidden"), 2);
    const HttpResponse ok = g.get("/metrics", "Bearer ops-secret");
    EXPECT_EQ(ok.status, 200);
    EXPECT_EQ(ok.body, "principal=mon");
    EXPECT_EQ(g.get("/dicom-web/studies", "bearer viewer-secret").body, "principal=alice");
    EXPECT_EQ(g.count("missing") + g.count("invalid"), 0);
}

TEST(AccessGate, TheBearerSchemeIsCaseInsensitive) {
    GatedRouter g;
    for (const std::string scheme : {"Bearer", "bearer", "BEARER", "BeArEr"}) {
        const HttpResponse r = g.get("/metrics", scheme + " ops-secret");
        EXPECT_EQ(r.status, 200) << scheme;
        EXPECT_EQ(r.body, "principal=mon") << scheme;
    }
    // More than one space before the token (RFC 6750's 1*SP) is still the token.
    EXPECT_EQ(g.get("/metrics", "BEARER   ops-secret").body, "principal=mon");
    // Not the scheme: no token sent.
    EXPECT_EQ(g.get("/metrics", "Bearerops-secret").status, 401);
    EXPECT_EQ(g.get("/metrics", "Bearers ops-secret").status, 401);
    EXPECT_EQ(g.count("missing"), 2);
    EXPECT_EQ(g.count("invalid"), 0);
}

TEST(AccessGate, AListedClientCertificateAuthenticatesWithItsNameAndRole) {
    const test::LogCapture log;
    GatedRouter g;
    const std::string scanner = "CN=scanner,O=Example Hospital";
    EXPECT_EQ(g.get("/metrics", "", "GET", scanner).status, 403);
    EXPECT_EQ(g.count("forbidden"), 1);
    EXPECT_EQ(g.get("/dicom-web/studies", "", "POST", scanner).body, "principal=scanner");
    // A token sent decides over the certificate.
    EXPECT_EQ(g.get("/metrics", "Bearer ops-secret", "GET", scanner).body, "principal=mon");
    EXPECT_EQ(g.get("/metrics", "Bearer wrong", "GET", scanner).status, 401);
    // A verified certificate whose subject is not listed authenticates nobody.
    const HttpResponse unknown = g.get("/metrics", "", "GET", "CN=stranger,O=Example Hospital");
    EXPECT_EQ(unknown.status, 401);
    EXPECT_EQ(unknown.headers.at("WWW-Authenticate"), "Bearer realm=\"scalestain\"");
    EXPECT_EQ(g.count("unknown_certificate"), 1);
    const auto lines = log.with("reason=unknown_certificate");
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_NE(lines[0].find("certificate=\"CN=stranger,O=Example Hospital\""), std::string::npos) << lines[0];
}

TEST(AccessGate, OpenRoutesAndPreflightsNeedNoToken) {
    GatedRouter g;
    EXPECT_EQ(g.get("/healthz").status, 200);
    EXPECT_EQ(g.get("/dicom-web/studies", "", "OPTIONS").status, 200);
    // An unknown path is refused before routing: its existence is not told to anyone without a token.
    EXPECT_EQ(g.get("/nothing").status, 401);
    EXPECT_EQ(g.get("/nothing", "Bearer ops-secret").status, 404);
}
