// Which transfer syntaxes the store SCU proposes for a file, and which one it sends the file in.
#include "dicom/net/transfer_syntax_plan.hpp"

#include <gtest/gtest.h>

#include <set>

#include "pipeline/base/error.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

const std::string kExplicit(kExplicitVrLittleEndianUid);
const std::string kImplicit(kImplicitVrLittleEndianUid);
const std::string kRle = "1.2.840.10008.1.2.5";
const std::string kJ2k = "1.2.840.10008.1.2.4.90";
const std::string kJpeg = "1.2.840.10008.1.2.4.50";
const std::string kMpeg2 = "1.2.840.10008.1.2.4.100";

TEST(TransferSyntaxPlan, NamesBecomeUidsInOrderWithoutDuplicates) {
    EXPECT_EQ(transfer_syntaxes_from_names({"uncompressed", "RLE", "implicit", "explicit"}),
              (std::vector<std::string>{kExplicit, kRle, kImplicit}));
    EXPECT_EQ(transfer_syntaxes_from_names({"j2k", "jpeg", "jpegls"}),
              (std::vector<std::string>{kJ2k, "1.2.840.10008.1.2.4.91", kJpeg, "1.2.840.10008.1.2.4.51",
                                        "1.2.840.10008.1.2.4.80", "1.2.840.10008.1.2.4.81"}));
    EXPECT_EQ(transfer_syntaxes_from_names({"1.2.840.10008.1.2.5", "rle"}), (std::vector<std::string>{kRle}));
    EXPECT_TRUE(transfer_syntaxes_from_names({}).empty());
}

TEST(TransferSyntaxPlan, UnknownNameIsRefusedNamingIt) {
    {
        const test::ThrownError e = test::error_of([&] { transfer_syntaxes_from_names({"uncompressed", "webp"}); });
        EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
        EXPECT_NE(e.message.find("'webp'"), std::string::npos) << e.message;
    }
}

TEST(TransferSyntaxPlan, ProposesTheStoredSyntaxThenTheUncompressedOnes) {
    EXPECT_EQ(syntaxes_to_propose(kRle), (std::vector<std::string>{kRle, kExplicit, kImplicit}));
    EXPECT_EQ(syntaxes_to_propose(kJ2k), (std::vector<std::string>{kJ2k, kExplicit, kImplicit}));
    EXPECT_EQ(syntaxes_to_propose(kJpeg), (std::vector<std::string>{kJpeg, kExplicit, kImplicit}));
    EXPECT_EQ(syntaxes_to_propose(kExplicit), (std::vector<std::string>{kExplicit, kImplicit}));
    EXPECT_EQ(syntaxes_to_propose(kImplicit), (std::vector<std::string>{kImplicit, kExplicit}));
    // Nothing here decodes MPEG-2: such a file goes only as stored.
    EXPECT_EQ(syntaxes_to_propose(kMpeg2), (std::vector<std::string>{kMpeg2}));
}

TEST(TransferSyntaxPlan, APreferenceOrdersAndLimitsWhatIsProposed) {
    EXPECT_EQ(syntaxes_to_propose(kRle, {kExplicit, kRle}), (std::vector<std::string>{kExplicit, kRle}));
    EXPECT_EQ(syntaxes_to_propose(kRle, {kImplicit}), (std::vector<std::string>{kImplicit}));
    // Listed syntaxes the file is not stored in and cannot be decoded to are not proposed.
    EXPECT_EQ(syntaxes_to_propose(kRle, {kJ2k, kExplicit}), (std::vector<std::string>{kExplicit}));
    EXPECT_TRUE(syntaxes_to_propose(kRle, {kJ2k}).empty());
    EXPECT_TRUE(syntaxes_to_propose(kMpeg2, {kExplicit}).empty());
    EXPECT_EQ(syntaxes_to_propose(kExplicit, {kRle, kImplicit}), (std::vector<std::string>{kImplicit}));
}

TEST(TransferSyntaxPlan, SendsAsStoredWhenAcceptedElseDecodedToTheFirstAcceptedUncompressed) {
    const std::vector<std::string> proposed = syntaxes_to_propose(kRle);
    auto only = [](std::set<std::string> accepted) {
        return [accepted](const std::string& syntax) { return accepted.count(syntax) > 0; };
    };
    EXPECT_EQ(choose_send_syntax(kRle, proposed, only({kRle, kExplicit, kImplicit})), (SendSyntax{kRle, false}));
    EXPECT_EQ(choose_send_syntax(kRle, proposed, only({kExplicit, kImplicit})), (SendSyntax{kExplicit, true}));
    EXPECT_EQ(choose_send_syntax(kRle, proposed, only({kImplicit})), (SendSyntax{kImplicit, true}));
    EXPECT_EQ(choose_send_syntax(kRle, proposed, only({})), std::nullopt);
    // The proposal order is the preference: uncompressed first, although the stored syntax is accepted.
    EXPECT_EQ(choose_send_syntax(kRle, {kExplicit, kRle}, only({kRle, kExplicit})), (SendSyntax{kExplicit, true}));
    EXPECT_EQ(choose_send_syntax(kExplicit, syntaxes_to_propose(kExplicit), only({kImplicit})),
              (SendSyntax{kImplicit, true}));
}

TEST(TransferSyntaxPlan, KnowsWhichSyntaxesDecodeToUncompressed) {
    for (const std::string& s : {kExplicit, kImplicit, kRle, kJ2k, kJpeg, std::string("1.2.840.10008.1.2.4.80")})
        EXPECT_TRUE(decodable_to_uncompressed(s)) << s;
    EXPECT_FALSE(decodable_to_uncompressed("1.2.840.10008.1.2.4.70"));  // JPEG lossless: no decoder here
    EXPECT_FALSE(decodable_to_uncompressed(kMpeg2));
    EXPECT_FALSE(decodable_to_uncompressed("1.2.840.10008.1.2.4.100"));
}

}  // namespace
}  // namespace scalestain
