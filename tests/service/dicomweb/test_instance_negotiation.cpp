// The transfer syntax each instance of a WADO-RS retrieve is sent in, for each Accept header (PS3.18 8.7.3).
#include "service/dicomweb/detail/instance_negotiation.hpp"

#include <gtest/gtest.h>

#include "service/dicomweb/detail/web_common.hpp"

namespace scalestain::dicomweb {
namespace {

const std::string kJpeg = "1.2.840.10008.1.2.4.50";
const std::string kJ2k = "1.2.840.10008.1.2.4.90";
const std::string kImplicit = "1.2.840.10008.1.2";
const std::string kEle = kExplicitLittle;

// A transcoder that decodes anything to the two little endian syntaxes, and nothing else.
bool to_little_endian(const std::string&, const std::string& wanted) { return wanted == kEle || wanted == kImplicit; }

std::optional<std::string> choose(const std::string& accept, const std::string& stored,
                                  const CanTranscode& can = to_little_endian) {
    return choose_instance_syntax(accept, stored, can);
}

TEST(InstanceNegotiation, AnySyntaxOrTheStoredOneSendsTheStoredBytes) {
    for (const std::string& stored : {kJpeg, kJ2k, kEle}) {
        EXPECT_EQ(choose("multipart/related; type=\"application/dicom\"; transfer-syntax=*", stored), stored);
        EXPECT_EQ(choose("multipart/related; type=application/dicom; transfer-syntax=" + stored, stored), stored);
        EXPECT_EQ(choose("multipart/related; type=\"application/dicom\"; transfer-syntax=*", stored, nullptr), stored);
    }
}

TEST(InstanceNegotiation, NoSyntaxNamedIsExplicitVrLittleEndian) {
    // PS3.18 Table 8.7.3-2: application/dicom's default transfer syntax; an empty Accept is */*.
    for (const std::string& accept : {std::string("multipart/related; type=\"application/dicom\""),
                                      std::string("multipart/related"), std::string("*/*"), std::string()}) {
        EXPECT_EQ(choose(accept, kJpeg), kEle) << accept;
        EXPECT_EQ(choose(accept, kEle, nullptr), kEle) << accept;  // stored so: no transcoding needed
        EXPECT_EQ(choose(accept, kJpeg, nullptr), std::nullopt) << accept;
    }
}

TEST(InstanceNegotiation, AnotherSyntaxIsTranscodedWhenTheTranscoderMakesIt) {
    EXPECT_EQ(choose("multipart/related; type=\"application/dicom\"; transfer-syntax=" + kImplicit, kJpeg), kImplicit);
    EXPECT_EQ(choose("multipart/related; type=\"application/dicom\"; transfer-syntax=" + kJ2k, kJpeg), std::nullopt);
}

TEST(InstanceNegotiation, RangesAreTriedByQualityAndOthersIgnored) {
    // The best range that can be satisfied wins; q=0 ranges and other media types never do.
    const std::string accept = "multipart/related; type=\"application/dicom\"; transfer-syntax=" + kJ2k +
                               ", multipart/related; type=\"application/dicom\"; transfer-syntax=*; q=0.5, "
                               "multipart/related; type=\"application/dicom\"; transfer-syntax=" +
                               kImplicit + "; q=0.8";
    EXPECT_EQ(choose(accept, kJpeg), kImplicit);
    EXPECT_EQ(choose(accept, kJ2k), kJ2k);
    EXPECT_EQ(choose("multipart/related; type=\"application/dicom\"; transfer-syntax=*; q=0", kJpeg), std::nullopt);
    for (const std::string& other :
         {std::string("application/dicom"), std::string("application/zip"), std::string("application/json"),
          std::string("multipart/related; type=\"image/jpeg\""), std::string("image/*")})
        EXPECT_EQ(choose(other, kJpeg), std::nullopt) << other;
    EXPECT_EQ(choose("application/json, multipart/related; type=\"APPLICATION/DICOM\"; transfer-syntax=*", kJpeg),
              kJpeg);
}

}  // namespace
}  // namespace scalestain::dicomweb
