// The job API over a real job queue (SQLite): the JSON of a job, listing with filters, and the answers to
// bad parameters and unknown ids, dispatched through the HTTP router as the server does.
#include <gtest/gtest.h>

#include "service/common/index_db.hpp"
#include "service/http/forwarded.hpp"
#include "service/http/http_server.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/http/job_routes.hpp"
#include "http_request_support.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

HttpResponse request(const HttpRouter& router, const std::string& method, const std::string& target) {
    return router.dispatch(test::make_request(method, target));
}

HttpResponse get(const HttpRouter& router, const std::string& target) { return request(router, "GET", target); }

// The rows the catalog writes for a received series: its study and the series in it.
void index_series(const std::string& storage, const std::string& study, const std::string& series) {
    Database db = open_index(index_path_for(storage));
    db.prepare("INSERT INTO studies (study_instance_uid) VALUES (?) ON CONFLICT DO NOTHING").bind(1, study).run();
    db.prepare(
          "INSERT INTO series (series_instance_uid, study_instance_uid, modality, origin) VALUES (?, ?, 'SM', "
          "'received')")
        .bind(1, series)
        .bind(2, study)
        .run();
}

class JobRoutesTest : public ::testing::Test {
protected:
    JobRoutesTest() : queue(dir.path(), 3) { add_job_routes(router, queue); }
    test::TempDir dir;
    JobQueue queue;
    HttpRouter router;
};

TEST_F(JobRoutesTest, OneJobAsJson) {
    index_series(dir.path(), "1.2", "1.2.3");
    const std::int64_t id = queue.enqueue_or_requeue("1.2.3", JobPlan{"H-DAB", "dab", "processing.rules[1]"});
    ASSERT_EQ(queue.claim_next()->id, id);
    queue.complete(id, {"1.2.9"});
    const Job done = queue.get(id);

    const HttpResponse r = get(router, "/api/v1/jobs/" + std::to_string(id));
    EXPECT_EQ(r.status, 200);
    EXPECT_EQ(r.content_type.rfind("application/json", 0), 0u) << r.content_type;
    const std::string expected =
        "{\"id\":" + std::to_string(id) +
        ",\"state\":\"done\",\"series\":\"1.2.3\",\"study\":\"1.2\",\"attempts\":1,\"interruptions\":0,\"progress\":1,"
        "\"error\":\"\","
        "\"derived_series\":[\"1.2.9\"],\"plan\":{\"stain\":\"H-DAB\",\"channel\":\"dab\","
        "\"rule\":\"processing.rules[1]\",\"od_background\":null,\"od_full\":null,\"gate\":null,"
        "\"estimate_vectors\":null,\"estimate_floor\":null},"
        "\"created_at_ms\":" +
        std::to_string(to_index_time(done.created_at)) +
        ",\"started_at_ms\":" + std::to_string(to_index_time(*done.started_at)) +
        ",\"finished_at_ms\":" + std::to_string(to_index_time(*done.finished_at)) +
        ",\"viewer_url\":\"/viewer/?study=1.2&series=1.2.3\"}";
    // The same keys in the same order with the same values (a number's spelling, 1 or 1.0, may differ).
    EXPECT_EQ(nlohmann::ordered_json::parse(r.body), nlohmann::ordered_json::parse(expected)) << r.body;
}

TEST_F(JobRoutesTest, OnlyADoneJobThatDerivedSeriesLinksToTheViewer) {
    index_series(dir.path(), "1.2", "1.2.3");
    index_series(dir.path(), "1.2", "1.2.4");
    const std::int64_t id = queue.enqueue_or_requeue("1.2.3");
    EXPECT_NE(job_json(queue.get(id)).find(",\"viewer_url\":null}"), std::string::npos);  // queued
    ASSERT_EQ(queue.claim_next()->id, id);
    EXPECT_EQ(job_viewer_url(queue.get(id)), "");  // running
    queue.complete(id, {"1.2.9"});
    EXPECT_EQ(job_viewer_url(queue.get(id)), "/viewer/?study=1.2&series=1.2.3");
    // Behind a proxy serving the daemon under a path (http.public_url), the link keeps that path.
    EXPECT_EQ(job_viewer_url(queue.get(id), "/scalestain"), "/scalestain/viewer/?study=1.2&series=1.2.3");
    router.set_forwarding(
        std::make_shared<const ForwardedPolicy>(std::vector<std::string>{}, "https://pacs.example.org/scalestain"));
    EXPECT_NE(get(router, "/api/v1/jobs/" + std::to_string(id))
                  .body.find(",\"viewer_url\":\"/scalestain/viewer/?study=1.2&series=1.2.3\""),
              std::string::npos);

    // Done without a derived series (nothing to blend): no link.
    const std::int64_t empty = queue.enqueue_or_requeue("1.2.4");
    ASSERT_EQ(queue.claim_next()->id, empty);
    queue.complete(empty, {});
    EXPECT_EQ(job_viewer_url(queue.get(empty)), "");
    // A series the catalog does not know (its study unknown): no link, the study is "".
    const std::int64_t unknown = queue.enqueue_or_requeue("1.2.5");
    ASSERT_EQ(queue.claim_next()->id, unknown);
    queue.complete(unknown, {"1.2.10"});
    EXPECT_EQ(queue.get(unknown).study_instance_uid, "");
    EXPECT_EQ(job_viewer_url(queue.get(unknown)), "");
}

TEST_F(JobRoutesTest, DeliveriesAreShownByDestinationWhenGiven) {
    const std::int64_t id = queue.enqueue_or_requeue("1.2.3", JobPlan{"H-DAB", "dab", ""});
    const Job job = queue.get(id);
    const std::vector<DeliverySummary> deliveries = {{"pacs", 1, 2, 3, "PACS accepted no \"context\""},
                                                     {"archive", 0, 0, 0, ""}};
    const std::string json = job_json(job, &deliveries);
    EXPECT_NE(json.find(",\"deliveries\":[{\"destination\":\"pacs\",\"pending\":1,\"sent\":2,\"failed\":3,"
                        "\"last_error\":\"PACS accepted no \\\"context\\\"\"},{\"destination\":\"archive\","
                        "\"pending\":0,\"sent\":0,\"failed\":0,\"last_error\":\"\"}]}"),
              std::string::npos)
        << json;
    EXPECT_EQ(job_json(job).find("deliveries"), std::string::npos);
}

TEST_F(JobRoutesTest, APlanWithARulesRangeShowsIt) {
    const std::int64_t id =
        queue.enqueue_or_requeue("1.2.4", {"H-DAB", "dab", "processing.rules[0]", ImportanceRange{0.08, 1.5}});
    const std::string json = job_json(queue.get(id));
    EXPECT_NE(json.find("\"rule\":\"processing.rules[0]\",\"od_background\":0.08,\"od_full\":1.5,\"gate\":null,"
                        "\"estimate_vectors\":null,\"estimate_floor\":null}"),
              std::string::npos)
        << json;
    // A rule's gate is kept in the queue's database and shown.
    const std::int64_t gated = queue.enqueue_or_requeue(
        "1.2.5", {"H-DAB", "dab", "processing.rules[1]", std::nullopt, ImportanceGate{GateKind::Median, 5, 0.04}});
    EXPECT_EQ(queue.get(gated).plan.gate, (ImportanceGate{GateKind::Median, 5, 0.04}));
    const std::string gated_json = job_json(queue.get(gated));
    EXPECT_NE(gated_json.find("\"od_full\":null,\"gate\":{\"kind\":\"median\",\"size\":5,\"floor\":0.04},"
                              "\"estimate_vectors\":null"),
              std::string::npos)
        << gated_json;
}

TEST_F(JobRoutesTest, AQueuedJobHasNullTimesAndEscapedText) {
    queue.enqueue_or_requeue("1.2.3");
    const Job j = queue.list().front();
    const std::string json = job_json(j);
    EXPECT_NE(json.find("\"started_at_ms\":null,\"finished_at_ms\":null,\"viewer_url\":null}"), std::string::npos)
        << json;
    Job odd = j;
    odd.error = "bad \"quote\"\n";
    EXPECT_NE(job_json(odd).find("\"error\":\"bad \\\"quote\\\"\\n\""), std::string::npos);
}

TEST_F(JobRoutesTest, ListFiltersByStateAndSeriesAndLimits) {
    const std::int64_t a = queue.enqueue_or_requeue("1.2.1");
    const std::int64_t b = queue.enqueue_or_requeue("1.2.2");
    const std::int64_t c = queue.enqueue_or_requeue("1.2.3");
    ASSERT_EQ(queue.claim_next()->id, a);  // a is running, b and c queued

    auto ids_of = [&](const std::string& target) {
        const HttpResponse r = get(router, target);
        EXPECT_EQ(r.status, 200) << r.body;
        // The ids in the order the body lists them.
        std::vector<std::int64_t> ids;
        const std::string key = "{\"id\":";
        for (std::size_t at = r.body.find(key); at != std::string::npos; at = r.body.find(key, at + 1))
            ids.push_back(std::stoll(r.body.substr(at + key.size())));
        return ids;
    };
    EXPECT_EQ(ids_of("/api/v1/jobs"), (std::vector<std::int64_t>{c, b, a}));  // newest first
    EXPECT_EQ(ids_of("/api/v1/jobs?state=queued"), (std::vector<std::int64_t>{c, b}));
    EXPECT_EQ(ids_of("/api/v1/jobs?state=running"), (std::vector<std::int64_t>{a}));
    EXPECT_EQ(ids_of("/api/v1/jobs?series=1.2.2"), (std::vector<std::int64_t>{b}));
    EXPECT_EQ(ids_of("/api/v1/jobs?limit=1"), (std::vector<std::int64_t>{c}));
    EXPECT_EQ(get(router, "/api/v1/jobs?state=done").body, "{\"jobs\":[]}");
}

TEST_F(JobRoutesTest, BadParametersAre400AndUnknownIds404) {
    for (const char* target :
         {"/api/v1/jobs?state=finished", "/api/v1/jobs?limit=0", "/api/v1/jobs?limit=1001", "/api/v1/jobs?limit=ten",
          "/api/v1/jobs?colour=red", "/api/v1/jobs/abc", "/api/v1/jobs/-1"}) {
        const HttpResponse r = get(router, target);
        EXPECT_EQ(r.status, 400) << target;
        EXPECT_NE(r.body.find("\"invalid_argument\""), std::string::npos) << target << " " << r.body;
    }
    const HttpResponse missing = get(router, "/api/v1/jobs/42");
    EXPECT_EQ(missing.status, 404);
    EXPECT_NE(missing.body.find("\"not_found\""), std::string::npos) << missing.body;
}

// A failed job is put back in the queue by an operator, its attempts starting again; any other state is a
// 409, an unknown job a 404.
TEST_F(JobRoutesTest, RetryRequeuesAFailedJobAndRefusesAnyOtherWith409) {
    const std::int64_t id = queue.enqueue_or_requeue("1.2.3");
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(queue.claim_next());
        queue.fail(id, "broken");
    }
    ASSERT_EQ(queue.get(id).state, JobState::Failed);
    const std::string target = "/api/v1/jobs/" + std::to_string(id) + "/retry";

    const HttpResponse retried = request(router, "POST", target);
    EXPECT_EQ(retried.status, 200) << retried.body;
    EXPECT_NE(retried.body.find("\"state\":\"queued\""), std::string::npos) << retried.body;
    EXPECT_NE(retried.body.find("\"attempts\":0"), std::string::npos) << retried.body;
    const Job job = queue.get(id);
    EXPECT_EQ(job.state, JobState::Queued);
    EXPECT_EQ(job.attempts, 0);
    EXPECT_EQ(job.error, "");
    EXPECT_EQ(queue.claim_next()->id, id);  // claimable at once

    const HttpResponse running = request(router, "POST", target);
    EXPECT_EQ(running.status, 409) << running.body;
    EXPECT_NE(running.body.find("\"conflict\""), std::string::npos) << running.body;
    EXPECT_NE(running.body.find("it is running"), std::string::npos) << running.body;
    EXPECT_EQ(request(router, "POST", "/api/v1/jobs/999/retry").status, 404);
    EXPECT_EQ(request(router, "POST", "/api/v1/jobs/x/retry").status, 400);
}

}  // namespace
}  // namespace scalestain
