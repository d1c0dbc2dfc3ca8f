// The bounds of WADO-RS against a hostile client: the frames one request lists, answers streamed one frame
// at a time (frames and bulk data), and the per-client limit of costly requests in progress (frames, bulk
// data, rendered), a streamed answer holding its slot until it is read out.
#include <gtest/gtest.h>

#include "dicom/read/instance_frames.hpp"
#include "dicomweb_test_support.hpp"
#include "json_test_support.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain {
namespace {

std::string repeated(const std::string& frame, std::size_t n) {
    std::string list;
    for (std::size_t i = 0; i < n; ++i) list += (i ? "," : "") + frame;
    return list;
}

std::vector<MultipartPart> parts_of(const HttpResponse& r) {
    return parse_multipart(r.body, parse_media_type(r.content_type).param("boundary"));
}

TEST(WadoBounds, AFrameListAboveTheLimitIs413BeforeAnyFrameIsRead) {
    DicomWebOptions options;
    options.max_frames_per_request = 40;
    test::DicomWebFiles web(options);
    const std::string instance = web.instance_path(web.metas[1]);
    // The probe's request: one frame listed 7,000 times.
    const HttpResponse refused = web.dispatch(instance + "/frames/" + repeated("1", 7000));
    EXPECT_EQ(refused.status, 413);
    EXPECT_EQ(refused.content_type, "application/json");
    EXPECT_TRUE(test::valid_json(refused.body)) << refused.body;
    EXPECT_NE(refused.body.find("\"too_many_frames\""), std::string::npos) << refused.body;
    EXPECT_NE(refused.body.find("at most 40"), std::string::npos) << refused.body;
    EXPECT_FALSE(refused.stream);
    EXPECT_EQ(web.dispatch(instance + "/frames/" + repeated("1", 41)).status, 413);
    // The limit itself passes, every frame transcoded, the parts in the order listed.
    const HttpResponse allowed =
        web.get(instance + "/frames/" + repeated("2", 40), {{"accept", "application/octet-stream"}});
    ASSERT_EQ(allowed.status, 200) << allowed.body;
    const auto parts = parts_of(allowed);
    ASSERT_EQ(parts.size(), 40u);
    InstanceFrames frames(web.file_of(web.metas[1]));
    const auto decoded = frames.decoded_frame(2);
    for (const MultipartPart& part : parts) {
        EXPECT_EQ(part.body, std::string(decoded.begin(), decoded.end()));
        EXPECT_NE(part.headers.at("content-location").find("/frames/2"), std::string::npos);
    }
}

TEST(WadoBounds, FramesAndBulkDataAreStreamedFrameByFrame) {
    test::DicomWebFiles web;
    const InstanceMeta& jpeg = web.metas[1];
    InstanceFrames frames(web.file_of(jpeg));
    HttpResponse r =
        web.dispatch(web.instance_path(jpeg) + "/frames/1,3", {{"accept", "multipart/related; type=\"image/jpeg\""}});
    ASSERT_EQ(r.status, 200) << r.body;
    ASSERT_TRUE(r.stream);
    EXPECT_TRUE(r.body.empty());  // nothing made before it is sent
    // One part per piece: the first frame, the third, then the closing delimiter.
    const std::string first = r.stream();
    const auto stored = frames.stored_frame(1);
    EXPECT_EQ(first.rfind("--", 0), 0u);
    EXPECT_NE(first.find(std::string(stored.begin(), stored.end())), std::string::npos);
    EXPECT_LT(first.size(), stored.size() + 512);
    EXPECT_FALSE(r.stream().empty());  // frame 3
    EXPECT_EQ(r.stream(), "--" + parse_media_type(r.content_type).param("boundary") + "--\r\n");
    EXPECT_TRUE(r.stream().empty());

    // The Pixel Data bulk data: every frame, streamed the same way, whatever the instance's size.
    HttpResponse bulk = web.dispatch(web.instance_path(jpeg) + "/bulkdata/7FE00010",
                                     {{"accept", "multipart/related; type=\"application/octet-stream\""}});
    ASSERT_EQ(bulk.status, 200) << bulk.body;
    ASSERT_TRUE(bulk.stream);
    bulk.body = whole_body(bulk);
    EXPECT_EQ(parts_of(bulk).size(), std::size_t(frames.number_of_frames()));
}

TEST(WadoBounds, AClientOverItsConcurrencyLimitGets503WithRetryAfter) {
    DicomWebOptions options;
    options.max_concurrent_per_client = 2;
    test::DicomWebFiles web(options);
    const std::string instance = web.instance_path(web.metas[0]);
    // Two streamed answers not read yet: both slots of client A are taken until they are.
    HttpResponse first = web.dispatch(instance + "/frames/1", {}, "10.0.0.1");
    HttpResponse second = web.dispatch(instance + "/bulkdata/7FE00010", {}, "10.0.0.1");
    ASSERT_EQ(first.status, 200);
    ASSERT_EQ(second.status, 200);
    for (const std::string& costly : {instance + "/frames/2", instance + "/bulkdata/7FE00010",
                                      instance + "/frames/1/rendered", instance + "/rendered?viewport=64,64"}) {
        const HttpResponse busy = web.dispatch(costly, {}, "10.0.0.1");
        EXPECT_EQ(busy.status, 503) << costly;
        EXPECT_EQ(busy.headers.count("Retry-After"), 1u) << costly;
        EXPECT_NE(busy.body.find("max_concurrent_per_client"), std::string::npos) << busy.body;
        EXPECT_TRUE(test::valid_json(busy.body)) << busy.body;
    }
    // Other clients, and A's cheap requests, are not held up.
    EXPECT_EQ(web.get(instance + "/frames/2", {}, "10.0.0.2").status, 200);
    EXPECT_EQ(web.get("/dicom-web/studies", {}, "10.0.0.1").status, 200);
    EXPECT_EQ(web.get(instance + "/metadata", {}, "10.0.0.1").status, 200);
    // An answer read out gives its slot back; one dropped unread (the client went away) too.
    EXPECT_FALSE(whole_body(first).empty());
    EXPECT_EQ(web.get(instance + "/frames/2", {}, "10.0.0.1").status, 200);
    second = HttpResponse{};
    // Answers made whole in the handler (rendered) hold a slot only while they are made.
    for (int i = 0; i < 5; ++i) EXPECT_EQ(web.get(instance + "/frames/1/rendered", {}, "10.0.0.1").status, 200);
    HttpResponse a = web.dispatch(instance + "/frames/1", {}, "10.0.0.1");
    HttpResponse b = web.dispatch(instance + "/frames/1", {}, "10.0.0.1");
    EXPECT_EQ(a.status, 200);
    EXPECT_EQ(b.status, 200);
    EXPECT_EQ(web.dispatch(instance + "/frames/1", {}, "10.0.0.1").status, 503);
}

}  // namespace
}  // namespace scalestain
