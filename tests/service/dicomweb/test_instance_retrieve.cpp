// WADO-RS retrieve of study, series and instance resources (PS3.18 10.4.1): multipart/related
// application/dicom parts, the stored bytes when the Accept allows them, streamed in pieces, 404 and 406
// through the one status mapping, and the per-client limit.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "dicom/read/instance_frames.hpp"
#include "dicomweb_test_support.hpp"
#include "json_test_support.hpp"
#include "service/dicomweb/detail/instance_parts.hpp"
#include "service/dicomweb/detail/pushed_pieces.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain {
namespace {

const std::string kAny = "multipart/related; type=\"application/dicom\"; transfer-syntax=*";

std::string bytes_of(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

std::vector<MultipartPart> parts_of(const HttpResponse& r) {
    return parse_multipart(r.body, parse_media_type(r.content_type).param("boundary"));
}

std::string study_path(const InstanceMeta& m) { return "/dicom-web/studies/" + m.study_instance_uid; }
std::string series_path(const InstanceMeta& m) { return study_path(m) + "/series/" + m.series_instance_uid; }

// Each part is the stored file of `m`, with its syntax and its URL.
void expect_stored_part(test::DicomWebFiles& web, const MultipartPart& part, const InstanceMeta& m) {
    EXPECT_EQ(part.headers.at("content-type"), "application/dicom; transfer-syntax=" + m.transfer_syntax_uid);
    EXPECT_EQ(part.headers.at("content-location"), web.instance_path(m));
    EXPECT_TRUE(part.body == bytes_of(web.file_of(m))) << m.sop_instance_uid;
}

TEST(InstanceRetrieve, StudySeriesAndInstanceAreTheStoredFilesWithAnySyntax) {
    test::DicomWebFiles web;
    for (const InstanceMeta& m : web.metas) {
        for (const std::string& target : {study_path(m), series_path(m), web.instance_path(m)}) {
            const HttpResponse r = web.get(target, {{"accept", kAny}});
            ASSERT_EQ(r.status, 200) << target << ": " << r.body;
            const MediaType type = parse_media_type(r.content_type);
            EXPECT_EQ(type.type, "multipart/related");
            EXPECT_EQ(type.param("type"), "application/dicom");
            EXPECT_EQ(r.headers.at("Vary"), "Accept");
            const auto parts = parts_of(r);
            ASSERT_EQ(parts.size(), 1u) << target;  // each test file is a study of its own
            expect_stored_part(web, parts[0], m);
        }
    }
}

TEST(InstanceRetrieve, TheStoredSyntaxNamedOrTheDefaultOfAnUncompressedFileSendsTheStoredBytes) {
    test::DicomWebFiles web;
    const InstanceMeta& jpeg = web.metas[1];
    const HttpResponse named = web.get(
        series_path(jpeg),
        {{"accept", "multipart/related; type=\"application/dicom\"; transfer-syntax=" + jpeg.transfer_syntax_uid}});
    ASSERT_EQ(named.status, 200) << named.body;
    expect_stored_part(web, parts_of(named).at(0), jpeg);
    // w2d_raw is stored as Explicit VR Little Endian, the syntax asked for when none is named.
    const InstanceMeta& raw = web.metas[0];
    ASSERT_EQ(raw.transfer_syntax_uid, "1.2.840.10008.1.2.1");
    for (const std::string& accept : {std::string("multipart/related; type=\"application/dicom\""), std::string()}) {
        const HttpResponse r = web.get(web.instance_path(raw), {{"accept", accept}});
        ASSERT_EQ(r.status, 200) << r.body;
        expect_stored_part(web, parts_of(r).at(0), raw);
    }
}

// The part written to a file, read back as an instance: its syntax and every frame decoded.
void expect_transcoded_part(test::DicomWebFiles& web, const MultipartPart& part, const InstanceMeta& m,
                            const std::string& ts, const std::string& file) {
    EXPECT_EQ(part.headers.at("content-type"), "application/dicom; transfer-syntax=" + ts);
    EXPECT_EQ(part.headers.at("content-location"), web.instance_path(m));
    {
        std::ofstream out(file, std::ios::binary);
        out << part.body;
    }
    InstanceFrames sent(file);
    InstanceFrames stored(web.file_of(m));
    EXPECT_EQ(sent.transfer_syntax_uid(), ts);
    EXPECT_FALSE(sent.encapsulated());
    ASSERT_EQ(sent.number_of_frames(), stored.number_of_frames());
    for (int n = 1; n <= stored.number_of_frames(); ++n)
        EXPECT_TRUE(sent.decoded_frame(n) == stored.decoded_frame(n)) << "frame " << n;
}

TEST(InstanceRetrieve, AnotherSyntaxIsTranscodedAndNoneNamedIsExplicitVrLittleEndian) {
    test::DicomWebFiles web;
    test::TempDir dir;
    const InstanceMeta& jpeg = web.metas[1];
    // PS3.18's default for application/dicom: what Orthanc gets when it names no syntax.
    for (const std::string& accept : {std::string("multipart/related; type=\"application/dicom\""), std::string()}) {
        const HttpResponse r = web.get(series_path(jpeg), {{"accept", accept}});
        ASSERT_EQ(r.status, 200) << r.body;
        expect_transcoded_part(web, parts_of(r).at(0), jpeg, "1.2.840.10008.1.2.1", dir.path() + "/explicit.dcm");
    }
    const HttpResponse implicit =
        web.get(web.instance_path(jpeg),
                {{"accept", "multipart/related; type=\"application/dicom\"; transfer-syntax=1.2.840.10008.1.2"}});
    ASSERT_EQ(implicit.status, 200) << implicit.body;
    expect_transcoded_part(web, parts_of(implicit).at(0), jpeg, "1.2.840.10008.1.2", dir.path() + "/implicit.dcm");
}

TEST(InstanceRetrieve, UnknownUidsAre404AndAnAcceptNotSatisfied406) {
    test::DicomWebFiles web;
    const InstanceMeta& m = web.metas[1];
    for (const std::string& target : {std::string("/dicom-web/studies/1.2.3"), study_path(m) + "/series/1.2.3",
                                      study_path(m) + "/series/" + m.series_instance_uid + "/instances/1.2.3",
                                      study_path(web.metas[0]) + "/series/" + m.series_instance_uid}) {
        const HttpResponse r = web.get(target, {{"accept", kAny}});
        EXPECT_EQ(r.status, 404) << target;
        EXPECT_TRUE(test::valid_json(r.body)) << r.body;
    }
    for (const std::string& accept :
         {std::string("application/json"), std::string("multipart/related; type=\"image/jpeg\""),
          std::string("multipart/related; type=\"application/dicom\"; transfer-syntax=1.2.840.10008.1.2.4.201")}) {
        const HttpResponse r = web.get(study_path(m), {{"accept", accept}});
        EXPECT_EQ(r.status, 406) << accept;
        EXPECT_FALSE(r.stream);
        EXPECT_NE(r.body.find("\"not_acceptable\""), std::string::npos) << r.body;
        // Says what would do: the stored syntax, or a transcoded one.
        EXPECT_NE(r.body.find("transfer-syntax=* or " + m.transfer_syntax_uid + ", 1.2.840.10008.1.2.1"),
                  std::string::npos)
            << r.body;
    }
}

TEST(InstanceRetrieve, InstancesAreStreamedInPiecesOfBoundedSize) {
    test::DicomWebFiles web;
    const InstanceMeta& raw = web.metas[0];  // 2.4 MB: several pieces
    const std::string stored = bytes_of(web.file_of(raw));
    ASSERT_GT(stored.size(), 2 * dicomweb::kPieceBytes);
    HttpResponse r = web.dispatch(series_path(raw), {{"accept", kAny}});
    ASSERT_EQ(r.status, 200);
    ASSERT_TRUE(r.stream);
    EXPECT_TRUE(r.body.empty());  // nothing read before it is sent
    std::string body;
    std::size_t pieces = 0;
    for (std::string piece = r.stream(); !piece.empty(); piece = r.stream(), ++pieces) {
        EXPECT_LE(piece.size(), dicomweb::kPieceBytes + 1024);
        body += piece;
    }
    EXPECT_GE(pieces, 3u);
    r.body = body;
    expect_stored_part(web, parts_of(r).at(0), raw);

    // Transcoded (w2d_jpeg to Explicit VR Little Endian, 2.4 MB decoded): the transcoder at most
    // kPushedAhead ahead, so a piece holds that and one frame (256x256 RGB) at most.
    HttpResponse transcoded = web.dispatch(series_path(web.metas[1]), {});
    ASSERT_EQ(transcoded.status, 200);
    std::size_t total = 0;
    pieces = 0;
    for (std::string piece = transcoded.stream(); !piece.empty(); piece = transcoded.stream(), ++pieces) {
        EXPECT_LE(piece.size(), dicomweb::kPushedAhead + 256 * 256 * 3 + 1024);
        total += piece.size();
    }
    EXPECT_GT(total, 12u * 256 * 256 * 3);
    EXPECT_GE(pieces, 3u);
}

TEST(InstanceRetrieve, ARetrieveHoldsAClientSlotUntilItIsReadOut) {
    DicomWebOptions options;
    options.max_concurrent_per_client = 1;
    test::DicomWebFiles web(options);
    const std::string study = study_path(web.metas[0]);
    HttpResponse first = web.dispatch(study, {{"accept", kAny}}, "10.0.0.1");
    ASSERT_EQ(first.status, 200);
    const HttpResponse busy = web.dispatch(study, {{"accept", kAny}}, "10.0.0.1");
    EXPECT_EQ(busy.status, 503);
    EXPECT_EQ(busy.headers.count("Retry-After"), 1u);
    EXPECT_EQ(web.get(study, {{"accept", kAny}}, "10.0.0.2").status, 200);
    EXPECT_FALSE(whole_body(first).empty());
    EXPECT_EQ(web.get(study, {{"accept", kAny}}, "10.0.0.1").status, 200);
    // A transcoded answer dropped half read (the client went away) stops its transcoder and frees the slot.
    const std::string jpeg = study_path(web.metas[1]);
    HttpResponse dropped = web.dispatch(jpeg, {}, "10.0.0.1");
    ASSERT_EQ(dropped.status, 200);
    EXPECT_FALSE(dropped.stream().empty());
    EXPECT_EQ(web.dispatch(jpeg, {}, "10.0.0.1").status, 503);
    dropped = HttpResponse{};
    EXPECT_EQ(web.get(jpeg, {}, "10.0.0.1").status, 200);
}

TEST(InstanceRetrieve, PreflightsOfTheResourcesAllowGet) {
    test::DicomWebFiles web;
    const InstanceMeta& m = web.metas[0];
    for (const std::string& target : {study_path(m), series_path(m), web.instance_path(m)}) {
        const HttpResponse r = web.router.dispatch(test::make_request("OPTIONS", target));
        EXPECT_EQ(r.status, 204) << target;
        EXPECT_NE(r.headers.at("Allow").find("GET"), std::string::npos) << target;
    }
}

}  // namespace
}  // namespace scalestain
