// DICOMweb routes on a temporary store filled with the DICOM files of tests/data/dicom, dispatched through
// the router as the HTTP server does.
#include "service/dicomweb/dicomweb_routes.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "catalog_test_support.hpp"
#include "dicomweb_test_support.hpp"
#include "http_request_support.hpp"
#include "json_test_support.hpp"
#include "log_capture.hpp"
#include "dicom/read/instance_frames.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "service/common/metrics.hpp"
#include "service/dicomweb/multipart.hpp"
#include "service/http/forwarded.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/store/instance_catalog.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

const std::string kStudyRaw = "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330";
const std::string kStudyJpeg = "1.2.276.0.7230010.3.1.2.296485632.4444.1646683084.97877";

class DicomWebTest : public ::testing::Test {
protected:
    void SetUp() override {
        store_ = std::make_unique<InstanceStore>(dir_.path());
        for (const char* name : {"w2d_raw.dicom", "w2d_jpeg.dicom", "hd_sm_image.dcm"})
            metas_.push_back(test::store_data_file(*store_, name));
        catalog_ = std::make_unique<InstanceCatalog>(dir_.path());
        queue_ = std::make_unique<JobQueue>(dir_.path(), 3);
        intake_ = std::make_unique<InstanceIntake>(*store_, *queue_, metrics_);
        DicomWebOptions options;
        options.cors_origins = {"http://viewer.example"};
        add_dicomweb_routes(router_, *catalog_, store_.get(), intake_.get(), options);
    }

    HttpResponse get(const std::string& target, std::map<std::string, std::string> headers = {}) {
        HttpResponse response = router_.dispatch(test::get_request(target, std::move(headers)));
        response.body = whole_body(response);  // a streamed answer (frames) made whole, as a client reads it
        return response;
    }

    // STOW-RS of `files` (their bytes), one part each, to /dicom-web/studies, from `client` (the peer).
    HttpResponse stow(const std::vector<std::string>& files, std::map<std::string, std::string> headers = {},
                      const std::string& client = "127.0.0.1") {
        std::string body;
        for (const std::string& file : files) append_part(body, "b", "application/dicom", "", file);
        close_multipart(body, "b");
        HttpRequest r = test::make_request("POST", "/dicom-web/studies", std::move(headers), client);
        r.headers["content-type"] = "multipart/related; type=\"application/dicom\"; boundary=b";
        r.body = body;
        return router_.dispatch(r);
    }

    std::string instance_path(const InstanceMeta& m) {
        return "/dicom-web/studies/" + m.study_instance_uid + "/series/" + m.series_instance_uid + "/instances/" +
               m.sop_instance_uid;
    }

    test::TempDir dir_;
    std::unique_ptr<InstanceStore> store_;
    std::unique_ptr<InstanceCatalog> catalog_;
    std::unique_ptr<JobQueue> queue_;
    MetricsRegistry registry_;
    DaemonMetrics metrics_{registry_};
    std::unique_ptr<InstanceIntake> intake_;
    std::vector<InstanceMeta> metas_;
    HttpRouter router_;
};

std::size_t count(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

TEST_F(DicomWebTest, QidoStudiesMatchesAndPages) {
    const HttpResponse all = get("/dicom-web/studies");
    ASSERT_EQ(all.status, 200) << all.body;
    EXPECT_EQ(all.content_type, "application/dicom+json");
    EXPECT_EQ(count(all.body, "\"0020000D\""), 3u) << all.body;
    const HttpResponse one = get("/dicom-web/studies?StudyInstanceUID=" + kStudyRaw);
    EXPECT_EQ(count(one.body, "\"0020000D\""), 1u);
    EXPECT_NE(one.body.find(kStudyRaw), std::string::npos);
    const HttpResponse list = get("/dicom-web/studies?0020000D=" + kStudyRaw + "," + kStudyJpeg);
    EXPECT_EQ(count(list.body, "\"0020000D\""), 2u);
    const HttpResponse paged = get("/dicom-web/studies?limit=1&offset=1");
    EXPECT_EQ(count(paged.body, "\"0020000D\""), 1u);
    EXPECT_EQ(get("/dicom-web/studies?limit=0").status, 400);
    EXPECT_EQ(get("/dicom-web/studies?NoSuchKeyword=1").status, 400);
    EXPECT_EQ(get("/dicom-web/studies?offset=5").body, "[]");
}

TEST_F(DicomWebTest, QidoSeriesAndInstances) {
    const InstanceMeta& raw = metas_[0];
    const HttpResponse series = get("/dicom-web/studies/" + raw.study_instance_uid + "/series");
    ASSERT_EQ(series.status, 200) << series.body;
    EXPECT_NE(series.body.find(raw.series_instance_uid), std::string::npos);
    const HttpResponse instances =
        get("/dicom-web/studies/" + raw.study_instance_uid + "/series/" + raw.series_instance_uid + "/instances");
    ASSERT_EQ(instances.status, 200);
    EXPECT_NE(instances.body.find(raw.sop_instance_uid), std::string::npos);
    EXPECT_NE(instances.body.find("\"00081190\""), std::string::npos);  // Retrieve URL
    EXPECT_EQ(count(get("/dicom-web/instances").body, "\"00080018\""), 3u);
    EXPECT_EQ(get("/dicom-web/studies/1.2.3/series").status, 404);
    const HttpResponse wildcard = get("/dicom-web/series?SeriesDescription=test1*");
    EXPECT_EQ(count(wildcard.body, "\"0020000E\""), 2u) << wildcard.body;
}

TEST_F(DicomWebTest, MetadataIsTheWholeHeaderWithPixelDataAsBulkData) {
    const HttpResponse r = get(instance_path(metas_[0]) + "/metadata");
    ASSERT_EQ(r.status, 200) << r.body;
    EXPECT_NE(r.body.find("\"00480006\""), std::string::npos);  // Total Pixel Matrix Columns
    EXPECT_NE(r.body.find("\"7FE00010\":{\"vr\":\"OW\",\"BulkDataURI\""), std::string::npos);  // native 8-bit: OW
    EXPECT_EQ(r.body.find("\"00020010\""), std::string::npos);  // no file meta information
    EXPECT_NE(r.headers.at("Cache-Control").find("immutable"), std::string::npos);
    EXPECT_EQ(get(instance_path(metas_[0]) + "/metadata", {{"if-none-match", r.headers.at("ETag")}}).status, 304);
    EXPECT_EQ(get("/dicom-web/studies/" + metas_[0].study_instance_uid + "/series/1.2.3/metadata").status, 404);
    // The BulkDataURI resolves: every frame of the instance.
    const std::size_t at = r.body.find("\"BulkDataURI\":\"") + 15;
    const std::string uri = r.body.substr(at, r.body.find('"', at) - at);
    const HttpResponse bulk = get(uri, {{"accept", "multipart/related; type=\"application/octet-stream\""}});
    ASSERT_EQ(bulk.status, 200) << uri << ": " << bulk.body;
    InstanceFrames frames(catalog_->find_instance(metas_[0].sop_instance_uid)->path);
    EXPECT_EQ(parse_multipart(bulk.body, parse_media_type(bulk.content_type).param("boundary")).size(),
              std::size_t(frames.number_of_frames()));
}

TEST_F(DicomWebTest, CorsPreflightAndStowToAnotherStudy) {
    const HttpRequest preflight =
        test::make_request("OPTIONS", "/dicom-web/studies",
                           {{"origin", "http://viewer.example"}, {"access-control-request-method", "POST"}});
    const HttpResponse p = router_.dispatch(preflight);
    EXPECT_EQ(p.status, 204);
    EXPECT_EQ(p.headers.at("Access-Control-Allow-Origin"), "http://viewer.example");
    EXPECT_NE(p.headers.at("Access-Control-Allow-Methods").find("POST"), std::string::npos);

    std::ifstream in(test::data_file("gmi_camelyon_jpeg.dcm"), std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::string body;
    append_part(body, "b", "application/dicom", "", file);
    close_multipart(body, "b");
    HttpRequest r = test::make_request("POST", "/dicom-web/studies/" + kStudyRaw);
    r.headers["content-type"] = "multipart/related; type=\"application/dicom\"; boundary=b";
    r.body = body;
    const HttpResponse response = router_.dispatch(r);
    EXPECT_EQ(response.status, 409) << response.body;
    EXPECT_NE(response.body.find("\"00081197\":{\"vr\":\"US\",\"Value\":[43264]}"), std::string::npos) << response.body;
}

// An empty body, held or spooled to an empty file (Content-Length: 0, chunked with no chunk), is a 400 that
// says so, and nothing is stored.
TEST_F(DicomWebTest, StowOfAnEmptyBodyIs400SayingSo) {
    test::TempDir spool;
    std::ofstream(spool.file("empty.part")).flush();
    for (const std::string file : {std::string(), spool.file("empty.part")}) {
        SCOPED_TRACE(file.empty() ? "held" : "spooled");
        HttpRequest r = test::make_request("POST", "/dicom-web/studies");
        r.headers["content-type"] = "multipart/related; type=\"application/dicom\"; boundary=b";
        r.body_file = file;
        const HttpResponse response = router_.dispatch(r);
        EXPECT_EQ(response.status, 400) << response.body;
        EXPECT_NE(response.body.find("the request body is empty"), std::string::npos) << response.body;
    }
}

// STOW-RS goes through the same intake validation as C-STORE, with the same statuses as Failure Reasons:
// a part with Rows 0 (0xA900), one in PALETTE COLOR (0x0122), and a good one stored (202: some stored).
TEST_F(DicomWebTest, StowRefusesWhatIntakeValidationRefuses) {
    const auto read = [](const std::string& path) {
        std::ifstream in(path, std::ios::binary);
        return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    };
    // Mutations of hd_sm_image.dcm kept in the fuzz corpus (tests/fuzz/corpus).
    const std::string corpus = std::string(SCALESTAIN_TEST_DATA) + "/../fuzz/corpus/instance_validator/";
    const HttpResponse response = stow({read(corpus + "rows-0.dcm"), read(corpus + "palette-color.dcm"),
                                        read(test::data_file("gmi_camelyon_jpeg.dcm"))});
    EXPECT_EQ(response.status, 202) << response.body;
    EXPECT_NE(response.body.find("\"00081197\":{\"vr\":\"US\",\"Value\":[43264]}"), std::string::npos) << response.body;
    EXPECT_NE(response.body.find("\"00081197\":{\"vr\":\"US\",\"Value\":[290]}"), std::string::npos) << response.body;
    EXPECT_EQ(count(response.body, "\"00081197\""), 2u) << response.body;
    EXPECT_EQ(count(response.body, "\"00081155\""), 3u) << response.body;  // two failed, one referenced
}

// The C-STORE policy (tests/service/dimse/test_store_handler.cpp) over STOW-RS: an identical re-send is
// stored once (200), other content under a stored SOP Instance UID fails with Failure Reason 0x0111 (273)
// and 409, the stored copy stays the first and the refused object is kept in conflicts/.
TEST_F(DicomWebTest, StowRefusesOtherContentUnderAStoredUidAsCStoreDoes) {
    std::ifstream in(test::data_file("w2d_jpeg.dicom"), std::ios::binary);
    const std::string first((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string modified = test::with_jpeg_byte_changed(first);
    const std::string sop = metas_[1].sop_instance_uid;
    const std::string stored_sha = catalog_->find_instance(sop)->sha256;
    EXPECT_EQ(stow({first}).status, 200);
    const HttpResponse refused = stow({modified});
    EXPECT_EQ(refused.status, 409) << refused.body;
    EXPECT_NE(refused.body.find("\"00081197\":{\"vr\":\"US\",\"Value\":[273]}"), std::string::npos) << refused.body;
    EXPECT_EQ(catalog_->find_instance(sop)->sha256, stored_sha);
    EXPECT_EQ(catalog_->conflict_count(), 1);
}

std::string file_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The instance's source in the intake log and the audit is the peer the request came from, not an
// X-Forwarded-For anyone may send; the Retrieve URL uses the connection's scheme, not X-Forwarded-Proto.
TEST_F(DicomWebTest, StowFromAnUntrustedPeerIgnoresForwardedHeaders) {
    test::LogCapture log;
    const HttpResponse r = stow({file_bytes(test::data_file("gmi_camelyon_jpeg.dcm"))},
                                {{"host", "daemon:8080"},
                                 {"x-forwarded-for", "203.0.113.66"},
                                 {"x-forwarded-proto", "https"},
                                 {"x-forwarded-host", "evil.example"}},
                                "192.0.2.10");
    ASSERT_EQ(r.status, 200) << r.body;
    EXPECT_NE(r.body.find("\"00081190\":{\"vr\":\"UR\",\"Value\":[\"http://daemon:8080/dicom-web/studies/"),
              std::string::npos)
        << r.body;
    EXPECT_TRUE(log.has({"event=instance_stored", "peer=192.0.2.10"}));
    EXPECT_TRUE(log.has({"event=audit", "how=STOW", "client=192.0.2.10"}));
    EXPECT_TRUE(log.with("203.0.113.66").empty());
}

// Whatever bytes a client puts in Host, or a trusted proxy in X-Forwarded-Host/-Proto, every DICOM JSON
// answer stays valid JSON: an invalid host makes no URL (the URLs stay relative), and every string is
// escaped by the one escaper.
TEST_F(DicomWebTest, NoHeaderValueMakesInvalidJson) {
    router_.set_forwarding(std::make_shared<const ForwardedPolicy>(std::vector<std::string>{"127.0.0.1"}, ""));
    const std::string slide = file_bytes(test::data_file("gmi_camelyon_jpeg.dcm"));
    for (int c = 0; c < 256; ++c) {
        const std::string value = std::string("h") + char(c) + "\"x\\";
        for (const char* header : {"host", "x-forwarded-host", "x-forwarded-proto"}) {
            SCOPED_TRACE(std::string(header) + " with byte " + std::to_string(c));
            const std::map<std::string, std::string> headers{{"host", "daemon"}, {header, value}};
            const HttpResponse qido = get("/dicom-web/instances", headers);
            EXPECT_EQ(qido.status, 200);
            EXPECT_TRUE(test::valid_json(qido.body)) << qido.body;
            const HttpResponse metadata = get(instance_path(metas_[0]) + "/metadata", headers);
            EXPECT_TRUE(test::valid_json(metadata.body)) << metadata.body;
            if (c < 0x20 || c == '"' || c == '\\') {  // STOW (a whole slide each) for the bytes JSON escapes
                const HttpResponse stored = stow({slide}, headers);
                EXPECT_EQ(stored.status, 200) << stored.body;
                EXPECT_TRUE(test::valid_json(stored.body)) << stored.body;
            }
        }
    }
}

TEST_F(DicomWebTest, FramesAsStoredOrDecoded) {
    const InstanceMeta& jpeg = metas_[1];
    const std::string url = instance_path(jpeg) + "/frames/1,2";
    const HttpResponse stored =
        get(url, {{"accept", "multipart/related; type=\"application/octet-stream\"; transfer-syntax=*"}});
    ASSERT_EQ(stored.status, 200) << stored.body;
    const auto boundary = parse_media_type(stored.content_type).param("boundary");
    const auto parts = parse_multipart(stored.body, boundary);
    ASSERT_EQ(parts.size(), 2u);
    InstanceFrames frames(catalog_->find_instance(jpeg.sop_instance_uid)->path);
    const auto first = frames.stored_frame(1);
    EXPECT_EQ(parts[0].body, std::string(first.begin(), first.end()));
    EXPECT_EQ(static_cast<unsigned char>(parts[0].body[0]), 0xFF);

    const HttpResponse decoded = get(instance_path(jpeg) + "/frames/1", {{"accept", "application/octet-stream"}});
    ASSERT_EQ(decoded.status, 200) << decoded.body;
    const auto dparts = parse_multipart(decoded.body, parse_media_type(decoded.content_type).param("boundary"));
    ASSERT_EQ(dparts.size(), 1u);
    EXPECT_EQ(dparts[0].body.size(), std::size_t(frames.rows()) * frames.columns() * 3);

    EXPECT_EQ(get(url, {{"accept", "multipart/related; type=\"image/jls\""}}).status, 406);
    EXPECT_EQ(get(instance_path(jpeg) + "/frames/0").status, 400);
    EXPECT_EQ(get(instance_path(jpeg) + "/frames/999").status, 404);
    const HttpResponse cors = get(url, {{"origin", "http://viewer.example"}});
    EXPECT_EQ(cors.headers.at("Access-Control-Allow-Origin"), "http://viewer.example");
    EXPECT_EQ(get(url, {{"origin", "http://evil.example"}}).headers.count("Access-Control-Allow-Origin"), 0u);
}

// The single part of a frames answer.
std::vector<std::uint8_t> only_part(const HttpResponse& r) {
    const auto parts = parse_multipart(r.body, parse_media_type(r.content_type).param("boundary"));
    EXPECT_EQ(parts.size(), 1u);
    return parts.empty() ? std::vector<std::uint8_t>{}
                         : std::vector<std::uint8_t>(parts[0].body.begin(), parts[0].body.end());
}

std::vector<std::uint8_t> bytes_of(const RgbImage& image) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(image.data());
    return {p, p + image.size_bytes()};
}

TEST_F(DicomWebTest, FramesTranscodedOnRequest) {
    const InstanceMeta& jpeg = metas_[1];
    InstanceFrames frames(catalog_->find_instance(jpeg.sop_instance_uid)->path);
    const std::string url = instance_path(jpeg) + "/frames/3";
    // A stored JPEG frame asked for as JPEG baseline passes through.
    const HttpResponse same =
        get(url, {{"accept", "multipart/related; type=\"image/jpeg\"; transfer-syntax=1.2.840.10008.1.2.4.50"}});
    ASSERT_EQ(same.status, 200) << same.body;
    EXPECT_EQ(only_part(same), frames.stored_frame(3));
    // JPEG 2000 lossless of the decoded samples.
    const HttpResponse j2k = get(url, {{"accept", "multipart/related; type=\"image/jp2\""}});
    ASSERT_EQ(j2k.status, 200) << j2k.body;
    EXPECT_NE(j2k.content_type.find("transfer-syntax=1.2.840.10008.1.2.4.90"), std::string::npos) << j2k.content_type;
    EXPECT_EQ(bytes_of(decode_j2k_rgb(only_part(j2k))), frames.decoded_frame(3));
    // Native frames to JPEG baseline: within JPEG loss of the samples.
    const InstanceMeta& raw = metas_[0];
    InstanceFrames raw_frames(catalog_->find_instance(raw.sop_instance_uid)->path);
    const HttpResponse lossy =
        get(instance_path(raw) + "/frames/3", {{"accept", "multipart/related; type=\"image/jpeg\""}});
    ASSERT_EQ(lossy.status, 200) << lossy.body;
    const auto ours = bytes_of(decode_jpeg_rgb(only_part(lossy)));
    const auto theirs = raw_frames.decoded_frame(3);
    ASSERT_EQ(ours.size(), theirs.size());
    double diff = 0;
    for (std::size_t i = 0; i < ours.size(); ++i) diff += std::abs(int(ours[i]) - int(theirs[i]));
    EXPECT_LT(diff / double(ours.size()), 4.0);
    // transfer-syntax=* of native frames: as stored.
    EXPECT_EQ(only_part(get(instance_path(raw) + "/frames/3",
                            {{"accept", "multipart/related; type=\"application/octet-stream\"; transfer-syntax=*"}})),
              theirs);
    EXPECT_EQ(
        get(url, {{"accept", "multipart/related; type=\"image/jls\"; transfer-syntax=1.2.840.10008.1.2.4.80"}}).status,
        406);
}

TEST_F(DicomWebTest, RenderedFramesInstancesAndThumbnails) {
    const InstanceMeta& raw = metas_[0];
    InstanceFrames frames(catalog_->find_instance(raw.sop_instance_uid)->path);
    const HttpResponse png = get(instance_path(raw) + "/frames/2/rendered", {{"accept", "image/png"}});
    ASSERT_EQ(png.status, 200) << png.body;
    EXPECT_EQ(png.content_type, "image/png");
    const std::vector<std::uint8_t> png_bytes(png.body.begin(), png.body.end());
    EXPECT_EQ(bytes_of(decode_png_rgb(png_bytes)), frames.decoded_frame(2));
    EXPECT_EQ(get(instance_path(raw) + "/frames/2/rendered", {{"accept", "image/gif"}}).status, 406);
    const HttpResponse jpeg = get(instance_path(raw) + "/frames/2/rendered");  // no Accept: JPEG
    EXPECT_EQ(jpeg.content_type, "image/jpeg");

    // The whole 957 x 715 instance; into a viewport, aspect kept.
    const HttpResponse whole = get(instance_path(raw) + "/rendered?viewport=100,100", {{"accept", "image/png"}});
    ASSERT_EQ(whole.status, 200) << whole.body;
    const RgbImage fitted = decode_png_rgb(std::vector<std::uint8_t>(whole.body.begin(), whole.body.end()));
    EXPECT_EQ(fitted.width(), 100);
    EXPECT_EQ(fitted.height(), 75);  // 715 * 100 / 957, rounded
    EXPECT_EQ(get(instance_path(raw) + "/rendered?viewport=1,2,3,4").status, 400);
    EXPECT_EQ(get(instance_path(raw) + "/rendered?quality=0").status, 400);

    const HttpResponse thumbnail = get("/dicom-web/studies/" + raw.study_instance_uid + "/series/" +
                                       raw.series_instance_uid + "/thumbnail?viewport=64,64");
    ASSERT_EQ(thumbnail.status, 200) << thumbnail.body;
    const RgbImage small = decode_jpeg_rgb(std::vector<std::uint8_t>(thumbnail.body.begin(), thumbnail.body.end()));
    EXPECT_EQ(small.width(), 64);
}

TEST_F(DicomWebTest, RenderedWholeOnlyWithinThePixelLimit) {
    HttpRouter router;
    DicomWebOptions options;
    options.max_rendered_pixels = 500 * 500;
    add_dicomweb_routes(router, *catalog_, nullptr, nullptr, options);
    HttpRequest r;
    r.method = "GET";
    r.path = instance_path(metas_[0]) + "/rendered";
    const HttpResponse refused = router.dispatch(r);
    EXPECT_EQ(refused.status, 400);
    EXPECT_NE(refused.body.find("957 x 715 pixels"), std::string::npos) << refused.body;
    r.path = instance_path(metas_[0]) + "/frames/1/rendered";
    EXPECT_EQ(router.dispatch(r).status, 200);
    r.path = instance_path(metas_[0]) + "/thumbnail";  // the series has no smaller level, no thumbnail image
    EXPECT_EQ(router.dispatch(r).status, 400);
    r.path = instance_path(metas_[2]) + "/thumbnail";  // 50 x 50
    EXPECT_EQ(router.dispatch(r).status, 200);
}

TEST_F(DicomWebTest, StowStoresIntoTheIntake) {
    std::ifstream in(test::data_file("gmi_camelyon_jpeg.dcm"), std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::string body;
    append_part(body, "xyz", "application/dicom", "", file);
    append_part(body, "xyz", "application/dicom", "", "not dicom at all");
    close_multipart(body, "xyz");
    HttpRequest r = test::make_request("POST", "/dicom-web/studies");
    r.headers["content-type"] = "multipart/related; type=\"application/dicom\"; boundary=xyz";
    r.body = body;
    const HttpResponse response = router_.dispatch(r);
    EXPECT_EQ(response.status, 202) << response.body;
    EXPECT_NE(response.body.find("\"00081199\""), std::string::npos);
    EXPECT_NE(response.body.find("\"00081198\""), std::string::npos);
    EXPECT_EQ(count(get("/dicom-web/studies").body, "\"0020000D\""), 4u);
    r.headers["content-type"] = "application/json";
    EXPECT_EQ(router_.dispatch(r).status, 415);
}

}  // namespace
}  // namespace scalestain
