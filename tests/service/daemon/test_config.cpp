// load_config: defaults, file and --set precedence, every error path's message, the --print-config round
// trip, the schema (config_keys) driving reading for every key, and the shipped example file (which
// integration.test_deploy_files also holds against --print-schema).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <fstream>
#include <string>
#include <unistd.h>

#include "error_code.hpp"
#include "pipeline/base/error.hpp"
#include "service/daemon/config.hpp"
#include "service/daemon/daemon.hpp"

using namespace scalestain;

namespace {

class ConfigTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ =
            std::filesystem::temp_directory_path() / ("scalestain_config_" + std::to_string(::getpid()) + "_" +
                                                      ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }

    std::string write(const std::string& text) {
        const auto path = (dir_ / "scalestaind.toml").string();
        std::ofstream(path) << text;
        return path;
    }

    // The message of the Error(InvalidArgument) that loading throws; fails the test when it does not.
    std::string error_of(const std::string& path, const std::vector<std::string>& overrides = {}) {
        const test::ThrownError e = test::error_of([&] { load_config(path, overrides); });
        EXPECT_EQ(e.code, ErrorCode::InvalidArgument) << e.message;
        EXPECT_EQ(e.message.find('\n'), std::string::npos) << "one line expected: " << e.message;
        return e.message;
    }

    std::filesystem::path dir_;
};

TEST_F(ConfigTest, NoFileGivesTheDocumentedDefaults) {
    const Config c = load_config("");
    EXPECT_EQ(c.dicom.ae_title, "SCALESTAIN");
    EXPECT_EQ(c.dicom.port, 11112);
    EXPECT_EQ(c.dicom.max_associations, 8);
    EXPECT_TRUE(c.dicom.allowed_calling_aes.empty());
    EXPECT_EQ(c.dicom.bind, "0.0.0.0");
    EXPECT_EQ(c.dicom.timeout_seconds, 30);
    EXPECT_EQ(c.dicom.association_timeout_seconds, 30);
    EXPECT_EQ(c.http.port, 8080);
    EXPECT_EQ(c.http.bind, "127.0.0.1");
    EXPECT_EQ(c.storage.path, "/var/lib/scalestain");
    EXPECT_EQ(c.jobs.stable_seconds, 30);
    EXPECT_EQ(c.jobs.workers, 1);
    EXPECT_EQ(c.jobs.threads_per_job, 0);
    EXPECT_EQ(c.jobs.max_attempts, 3);
    EXPECT_EQ(c.jobs.max_interruptions, 5);
    EXPECT_EQ(c.jobs.incomplete_grace_seconds, 300);
    EXPECT_EQ(c.jobs.strip_delay_ms, 0);
    EXPECT_EQ(c.jobs.fault_retry_initial_seconds, 5);
    EXPECT_EQ(c.jobs.fault_retry_max_seconds, 300);
    EXPECT_EQ(c.processing.defaults.stain, "H-DAB");
    EXPECT_EQ(c.processing.defaults.channel, "dab");
    EXPECT_TRUE(c.processing.skip_he);
    EXPECT_TRUE(c.processing.defaults.omit_start_level);
    EXPECT_DOUBLE_EQ(c.processing.defaults.range.od_background, 0.17);
    EXPECT_DOUBLE_EQ(c.processing.defaults.range.od_full, 1.2);
    EXPECT_TRUE(c.processing.rules.empty());
    EXPECT_TRUE(c.destinations.empty());
    EXPECT_EQ(c.outbox.max_attempts, 10);
    EXPECT_EQ(c.log.level, LogLevel::Info);
    EXPECT_EQ(c.log.format, LogFormat::Logfmt);
    EXPECT_EQ(c, Config{});
}

TEST_F(ConfigTest, FileValuesReplaceDefaultsAndSetWinsOverTheFile) {
    const auto path = write(R"(
[dicom]
port = 4242
ae_title = "FROMFILE"
[jobs]
workers = 2
[destinations.pacs]
ae_title = "PACS"
host = "10.0.0.5"
)");
    const Config c = load_config(
        path, {"dicom.port=5555", "destinations.pacs.host=127.0.0.1", "dicom.allowed_calling_aes=[\"A\",\"B\"]",
               "log.format=json", "destinations.archive={ae_title=\"ARCH\",host=\"h\",port=11113}"});
    EXPECT_EQ(c.dicom.port, 5555);
    EXPECT_EQ(c.dicom.ae_title, "FROMFILE");
    EXPECT_EQ(c.jobs.workers, 2);
    EXPECT_EQ(c.jobs.max_attempts, 3);
    EXPECT_EQ(c.dicom.allowed_calling_aes, (std::vector<std::string>{"A", "B"}));
    EXPECT_EQ(c.log.format, LogFormat::Json);
    ASSERT_EQ(c.destinations.size(), 2u);
    EXPECT_EQ(c.destinations.at("pacs"), (Destination{"PACS", "127.0.0.1", 104, {}}));
    EXPECT_EQ(c.destinations.at("archive"), (Destination{"ARCH", "h", 11113, {}}));
}

TEST_F(ConfigTest, SetValuesThatAreNoTomlAreStringsAndNumbersCanBeText) {
    const Config c = load_config("", {"storage.path=/data/scale stain", "dicom.ae_title=123"});
    EXPECT_EQ(c.storage.path, "/data/scale stain");
    EXPECT_EQ(c.dicom.ae_title, "123");
}

TEST_F(ConfigTest, DicomBindAndAssociationTimeout) {
    const Config c = load_config("", {"dicom.bind=127.0.0.1", "dicom.association_timeout_seconds=5"});
    EXPECT_EQ(c.dicom.bind, "127.0.0.1");
    EXPECT_EQ(c.dicom.association_timeout_seconds, 5);
}

TEST_F(ConfigTest, DatabaseUrlIsPostgresqlWithoutAPasswordAndNodeNameDefaultsToTheHost) {
    const Config defaults = load_config("");
    EXPECT_EQ(defaults.database, DatabaseSettings{});  // SQLite under storage.path
    EXPECT_EQ(node_name(defaults.node), [] {
        char host[256] = {};
        ::gethostname(host, sizeof host - 1);
        return std::string(host);
    }());
    const Config c = load_config("", {"database.url=postgresql://scalestain@db.example:5432/scalestain",
                                      "database.password_file=/etc/scalestain/db-password", "node.name=node-a"});
    EXPECT_EQ(c.database.url, "postgresql://scalestain@db.example:5432/scalestain");
    EXPECT_EQ(c.database.password_file, "/etc/scalestain/db-password");
    EXPECT_EQ(node_name(c.node), "node-a");
    EXPECT_NE(error_of("", {"database.url=mysql://db/x"}).find("postgresql://"), std::string::npos);
    for (const char* url : {"postgresql://u:secret@db/x", "postgres://db/x?user=u&password=secret"}) {
        EXPECT_NE(error_of("", {std::string("database.url=") + url}).find("must not carry a password"),
                  std::string::npos)
            << url;
    }
}

TEST_F(ConfigTest, TlsTablesNeedKeyAndCertificateTogether) {
    const Config c = load_config("", {"dicom.tls.certificate=/etc/s/cert.pem", "dicom.tls.private_key=/etc/s/key.pem",
                                      "dicom.tls.trusted_certificates=/etc/s/ca", "dicom.tls.profile=bcp195-nd",
                                      "dicom.tls.require_client_certificate=true"});
    EXPECT_TRUE(c.dicom.tls.enabled());
    EXPECT_EQ(c.dicom.tls.private_key, "/etc/s/key.pem");
    EXPECT_EQ(c.dicom.tls.trusted_certificates, "/etc/s/ca");
    EXPECT_EQ(c.dicom.tls.profile, TlsProfile::Bcp195NonDowngrading);
    EXPECT_TRUE(c.dicom.tls.require_client_certificate);
    EXPECT_FALSE(c.http.tls.enabled());
    EXPECT_EQ(error_of("", {"http.tls.certificate=/c.pem"}),
              "--set http.tls.certificate=/c.pem: http.tls.private_key: missing (a certificate needs its private key)");
    EXPECT_EQ(error_of("", {"http.tls.private_key=/k.pem"}),
              "--set http.tls.private_key=/k.pem: http.tls.certificate: missing (a private key needs its certificate)");
    EXPECT_EQ(error_of("", {"dicom.tls.profile=ssl3"}),
              "--set dicom.tls.profile=ssl3: dicom.tls.profile: unknown TLS profile \"ssl3\" (known: bcp195, "
              "bcp195-nd, bcp195-ex)");
    EXPECT_NE(error_of("", {"dicom.tls.certificate=/c", "dicom.tls.private_key=/k",
                            "dicom.tls.require_client_certificate=true"})
                  .find("dicom.tls.trusted_certificates: missing"),
              std::string::npos);
    // Client certificates get their names and roles from the tokens file.
    EXPECT_NE(error_of("", {"http.tls.certificate=/c", "http.tls.private_key=/k", "http.tls.trusted_certificates=/ca"})
                  .find("http.tokens_file: missing"),
              std::string::npos);
}

TEST_F(ConfigTest, TlsDestinationsTakeTheirKeysOrDicomTls) {
    const Config c = load_config(
        "", {"dicom.tls.certificate=/s/cert.pem", "dicom.tls.private_key=/s/key.pem",
             "dicom.tls.trusted_certificates=/s/ca", "dicom.tls.require_client_certificate=true",
             "dicom.tls.profile=bcp195-nd", "destinations.inherit={ae_title=\"A\",host=\"h\",tls=true}",
             "destinations.own={ae_title=\"B\",host=\"h\",tls=true,certificate=\"/o/c.pem\",private_key=\"/o/k.pem\","
             "trusted_certificates=\"/o/ca.pem\",profile=\"bcp195-ex\"}",
             "destinations.plain={ae_title=\"C\",host=\"h\"}"});
    // require_client_certificate is the listener's alone.
    EXPECT_EQ(c.destinations.at("inherit").tls,
              (TlsSettings{"/s/cert.pem", "/s/key.pem", "/s/ca", TlsProfile::Bcp195NonDowngrading, false}));
    EXPECT_EQ(c.destinations.at("own").tls,
              (TlsSettings{"/o/c.pem", "/o/k.pem", "/o/ca.pem", TlsProfile::Bcp195Extended, false}));
    EXPECT_EQ(c.destinations.at("plain").tls, std::nullopt);
    // Without a client certificate (the peer may not ask for one), but never without trusted certificates.
    const Config anonymous =
        load_config("", {"destinations.p={ae_title=\"P\",host=\"h\",tls=true,trusted_certificates=\"/ca.pem\"}"});
    EXPECT_EQ(anonymous.destinations.at("p").tls, (TlsSettings{"", "", "/ca.pem", TlsProfile::Bcp195, false}));
    EXPECT_EQ(error_of("", {"destinations.p={ae_title=\"P\",host=\"h\",tls=true}"}),
              "--set destinations.p={ae_title=\"P\",host=\"h\",tls=true}: destinations.p.trusted_certificates: "
              "missing (the peer's certificate is verified against these; set it here or in dicom.tls)");
    EXPECT_NE(error_of("", {"destinations.p={ae_title=\"P\",host=\"h\",trusted_certificates=\"/ca.pem\"}"})
                  .find("destinations.p.trusted_certificates: set without tls = true"),
              std::string::npos);
    EXPECT_NE(error_of("", {"destinations.p={ae_title=\"P\",host=\"h\",tls=true,trusted_certificates=\"/c\","
                            "certificate=\"/c.pem\"}"})
                  .find("destinations.p.private_key: missing"),
              std::string::npos);
    EXPECT_NE(error_of("", {"destinations.p={ae_title=\"P\",host=\"h\",tls=true,trusted_certificates=\"/c\","
                            "profile=\"tls1\"}"})
                  .find("destinations.p.profile: unknown TLS profile"),
              std::string::npos);
    EXPECT_NE(error_of("", {"destinations.p={ae_title=\"P\",host=\"h\",tls=true,trusted_certificates=\"/c\","
                            "require_client_certificate=true}"})
                  .find("destinations.p.require_client_certificate: unknown key"),
              std::string::npos);
}

TEST_F(ConfigTest, RulesAreReadInOrder) {
    const auto path = write(R"(
[[processing.rules]]
series_description = "*ki-67*"
stain = "H-E-DAB"
channel = "dab"
[[processing.rules]]
calling_ae = "SCANNER"
skip = true
)");
    const Config c = load_config(path);
    ASSERT_EQ(c.processing.rules.size(), 2u);
    EXPECT_EQ(c.processing.rules[0].match_series_description, "*ki-67*");
    EXPECT_EQ(c.processing.rules[0].stain, "H-E-DAB");
    EXPECT_FALSE(c.processing.rules[0].skip);
    EXPECT_EQ(c.processing.rules[1].match_calling_ae, "SCANNER");
    EXPECT_TRUE(c.processing.rules[1].skip);
}

TEST_F(ConfigTest, ErrorsNameTheKeyAndWhereItCameFrom) {
    const auto path = write("[dicom]\nport = 70000\n");
    EXPECT_EQ(error_of(path), path + ":2: dicom.port: expected an integer from 0 to 65535, got 70000");
    EXPECT_EQ(error_of("", {"dicom.port=-1"}),
              "--set dicom.port=-1: dicom.port: expected an integer from 0 to 65535, got -1");
    EXPECT_EQ(error_of("", {"http.port=\"x\""}),
              "--set http.port=\"x\": http.port: expected an integer from 0 to 65535, got \"x\"");
    EXPECT_EQ(error_of("", {"dicom.prot=1"})
                  .rfind("--set dicom.prot=1: dicom.prot: unknown key (known keys here: ae_title, bind, port,", 0),
              0u);
    EXPECT_EQ(error_of("", {"dicom.bind=\"localhost\""}),
              "--set dicom.bind=\"localhost\": dicom.bind: expected an IPv4 address, got \"localhost\"");
    EXPECT_EQ(error_of("", {"dicom.association_timeout_seconds=0"}),
              "--set dicom.association_timeout_seconds=0: dicom.association_timeout_seconds: expected an integer "
              "from 1 to 3600, got 0");
    EXPECT_EQ(error_of("", {"dicom.port"}),
              "--set dicom.port: expected KEY=VALUE with a dotted key, e.g. dicom.port=11112");
    EXPECT_EQ(error_of("", {"processing.skip_he=1"}),
              "--set processing.skip_he=1: processing.skip_he: expected true or false, got 1");
    EXPECT_EQ(error_of("", {"dicom.allowed_calling_aes=[1]"}),
              "--set dicom.allowed_calling_aes=[1]: dicom.allowed_calling_aes: expected an array of strings, got an "
              "element 1");
    EXPECT_EQ(error_of("", {"dicom.ae_title=MUCH_TOO_LONG_AE_TITLE"}),
              "--set dicom.ae_title=MUCH_TOO_LONG_AE_TITLE: dicom.ae_title: 'MUCH_TOO_LONG_AE_TITLE' is no AE title "
              "(1 to 16 printable characters, no '\\')");
    EXPECT_EQ(error_of("", {"jobs.workers=0"}),
              "--set jobs.workers=0: jobs.workers: expected an integer from 1 to 1024, got 0");
    EXPECT_EQ(
        error_of("", {"outbox.retry_initial_seconds=100", "outbox.retry_max_seconds=50"}),
        "--set outbox.retry_max_seconds=50: outbox.retry_max_seconds: must be at least retry_initial_seconds (100)");
    EXPECT_EQ(error_of("", {"jobs.fault_retry_initial_seconds=100", "jobs.fault_retry_max_seconds=50"}),
              "--set jobs.fault_retry_max_seconds=50: jobs.fault_retry_max_seconds: must be at least "
              "fault_retry_initial_seconds (100)");
    EXPECT_EQ(error_of("", {"log.level=loud"}),
              "--set log.level=loud: log.level: unknown log level 'loud' (expected debug, info, warn or error)");
    EXPECT_EQ(error_of("", {"http.trusted_proxies=[\"10.0.0.0/33\"]"}),
              "--set http.trusted_proxies=[\"10.0.0.0/33\"]: http.trusted_proxies: expected IP addresses or CIDR "
              "ranges (192.0.2.7, 10.0.0.0/8, ::1), got \"10.0.0.0/33\"");
    EXPECT_EQ(error_of("", {"http.public_url=\"https://pacs.example.org/x?y=1\""}),
              "--set http.public_url=\"https://pacs.example.org/x?y=1\": http.public_url: expected an http:// or "
              "https:// URL of a host[:port] and a path, no query, got \"https://pacs.example.org/x?y=1\"");
    EXPECT_NE(error_of("", {"http.public_url=\"ftp://pacs\""}).find("http.public_url: expected an http://"),
              std::string::npos);
    EXPECT_EQ(error_of("", {"dicom=3"}), "--set dicom=3: dicom: expected a table, got 3");
    EXPECT_EQ(error_of("", {"dicom=3", "dicom.port=1"}), "--set dicom.port=1: dicom is not a table");
    EXPECT_EQ(error_of((dir_ / "missing.toml").string()),
              "config file " + (dir_ / "missing.toml").string() + " does not exist or is no regular file");
}

TEST_F(ConfigTest, StainCodecAndDestinationErrors) {
    const std::string stain = error_of("", {"processing.default_stain=H-XYZ"});
    EXPECT_EQ(stain.rfind("--set processing.default_stain=H-XYZ: processing.default_stain: ", 0), 0u) << stain;
    EXPECT_NE(stain.find("H-DAB"), std::string::npos) << "lists the presets: " << stain;
    const std::string channel = error_of("", {"processing.default_channel=eosin"});
    EXPECT_EQ(channel.rfind("--set processing.default_channel=eosin: processing.default_channel: ", 0), 0u) << channel;
    const std::string codec = error_of("", {"processing.codec=webp"});
    EXPECT_EQ(codec.rfind("--set processing.codec=webp: processing.codec: ", 0), 0u) << codec;
    EXPECT_NE(codec.find("j2k"), std::string::npos) << codec;
    EXPECT_EQ(error_of("", {"destinations.pacs.ae_title=PACS"}),
              "--set destinations.pacs.ae_title=PACS: destinations.pacs.host: missing (every destination needs "
              "ae_title and host)");
    EXPECT_EQ(error_of("", {"destinations.pacs={ae_title=\"P\",host=\"h\",port=0}"}),
              "--set destinations.pacs={ae_title=\"P\",host=\"h\",port=0}: destinations.pacs.port: expected an "
              "integer from 1 to 65535, got 0");
}

// `scalestain convert --codec htj2k` writes HTJ2K, but the daemon could not send it: DCMTK 3.6.7's DIMSE
// layer refuses every message on an HTJ2K presentation context.
TEST_F(ConfigTest, Htj2kIsACodecOfTheCliNotOfTheDaemon) {
    const std::string codec = error_of("", {"processing.codec=htj2k"});
    EXPECT_EQ(codec.rfind("--set processing.codec=htj2k: processing.codec: ", 0), 0u) << codec;
    EXPECT_NE(codec.find("DIMSE"), std::string::npos) << codec;
}

TEST_F(ConfigTest, CarriersAddTheParametricMap) {
    EXPECT_FALSE(Config{}.processing.defaults.parametric_map);
    const Config c = load_config(write("[processing]\ncarriers = [\"parametric-map\"]\n"), {});
    EXPECT_TRUE(c.processing.defaults.parametric_map);
    EXPECT_FALSE(load_config(write("[processing]\ncarriers = []\n"), {}).processing.defaults.parametric_map);
    const std::string unknown = error_of(write("[processing]\ncarriers = [\"wsi-overlay\"]\n"));
    EXPECT_NE(unknown.find("processing.carriers"), std::string::npos) << unknown;
    EXPECT_NE(unknown.find("parametric-map"), std::string::npos) << "names the known carriers: " << unknown;
}

TEST_F(ConfigTest, DestinationTransferSyntaxesAreNamesOrUids) {
    const Config c =
        load_config("", {"destinations.pacs={ae_title=\"P\",host=\"h\",transfer_syntaxes=[\"uncompressed\","
                         "\"1.2.840.10008.1.2.5\",\"implicit\"]}",
                         "outbox.max_attempts=4"});
    EXPECT_EQ(c.destinations.at("pacs").transfer_syntaxes,
              (std::vector<std::string>{"1.2.840.10008.1.2.1", "1.2.840.10008.1.2.5", "1.2.840.10008.1.2"}));
    EXPECT_EQ(c.outbox.max_attempts, 4);
    EXPECT_EQ(error_of("", {"destinations.pacs={ae_title=\"P\",host=\"h\",transfer_syntaxes=[\"webp\"]}"}),
              "--set destinations.pacs={ae_title=\"P\",host=\"h\",transfer_syntaxes=[\"webp\"]}: "
              "destinations.pacs.transfer_syntaxes: unknown transfer syntax 'webp' (a UID or one of: explicit, "
              "implicit, j2k, jpeg, jpegls, rle, uncompressed)");
    EXPECT_NE(error_of("", {"destinations.pacs={ae_title=\"P\",host=\"h\",transfer_syntaxes=[]}"}).find("empty"),
              std::string::npos);
    EXPECT_NE(error_of("", {"outbox.max_attempts=-1"}).find("outbox.max_attempts"), std::string::npos);
}

TEST_F(ConfigTest, ImportanceRangeIsNumbersWithFullAboveBackground) {
    const Config c = load_config(write("[processing]\nod_background = 0.12\nod_full = 2\n"));
    EXPECT_DOUBLE_EQ(c.processing.defaults.range.od_background, 0.12);
    EXPECT_DOUBLE_EQ(c.processing.defaults.range.od_full, 2.0);  // an integer is a number too
    EXPECT_DOUBLE_EQ(load_config("", {"processing.od_background=0.3"}).processing.defaults.range.od_background, 0.3);
    EXPECT_EQ(error_of("", {"processing.od_background=1.5"}),
              "--set processing.od_background=1.5: processing.od_background: must be below od_full (1.2)");
    const std::string narrow = error_of("", {"processing.od_background=0.1", "processing.od_full=0.1000000001"});
    EXPECT_EQ(narrow.rfind("--set processing.od_full=0.1000000001: processing.od_full: importance range", 0), 0u)
        << narrow;
    EXPECT_EQ(error_of("", {"processing.od_full=0.1"}),
              "--set processing.od_full=0.1: processing.od_full: must exceed od_background (0.17)");
    EXPECT_EQ(error_of("", {"processing.od_full=\"high\""}),
              "--set processing.od_full=\"high\": processing.od_full: expected a number from -10 to 10, got \"high\"");
    EXPECT_EQ(error_of("", {"processing.od_full=nan"}),
              "--set processing.od_full=nan: processing.od_full: expected a number from -10 to 10, got nan");
}

TEST_F(ConfigTest, RulesCanSetTheImportanceRange) {
    const Config c = load_config(
        write("[processing]\nod_full = 1.5\n[[processing.rules]]\ncoded_stain = \"C1*\"\nod_background = 0.12\n"));
    ASSERT_EQ(c.processing.rules.size(), 1u);
    EXPECT_EQ(c.processing.rules[0].od_background, 0.12);  // the rule's only action
    EXPECT_FALSE(c.processing.rules[0].od_full.has_value());
    // Checked against the value it leaves to processing: 2.0 is above processing.od_full (1.2).
    const auto high = write("[[processing.rules]]\nstain = \"H-DAB\"\nod_background = 2\n");
    EXPECT_EQ(error_of(high), high + ":3: processing.rules[0].od_background: must be below od_full (1.2)");
    const auto both = write("[[processing.rules]]\nskip = true\nod_full = 2\n");
    EXPECT_EQ(error_of(both), both +
                                  ":2: processing.rules[0].skip: a rule either skips or sets stain, channel, "
                                  "od_background, od_full or a gate, not both");
}

TEST_F(ConfigTest, EstimateKeysReachTheConversionDefaults) {
    const Config plain = load_config(write("[processing]\n"));
    EXPECT_FALSE(plain.processing.defaults.estimate_vectors);
    EXPECT_FALSE(plain.processing.defaults.estimate_floor);
    const Config c = load_config(write("[processing]\nestimate_vectors = true\nestimate_floor = true\n"));
    EXPECT_TRUE(c.processing.defaults.estimate_vectors);
    EXPECT_TRUE(c.processing.defaults.estimate_floor);
    EXPECT_EQ(load_config(write(to_toml(c))), c);
    EXPECT_NE(error_of(write("[processing]\nestimate_vectors = 1\n")).find("processing.estimate_vectors"),
              std::string::npos);
    // A rule may set them alone (an action of its own), each unset one the default's.
    const Config rules =
        load_config(write("[processing]\nestimate_floor = true\n\n[[processing.rules]]\n"
                          "coded_stain = \"AEC\"\nestimate_vectors = true\n"));
    const ConversionParams p = rules.processing.rules[0].applied_to(rules.processing.defaults);
    EXPECT_TRUE(p.estimate_vectors);
    EXPECT_TRUE(p.estimate_floor);
    EXPECT_EQ(load_config(write(to_toml(rules))), rules);
}

TEST_F(ConfigTest, GateKeysAndPerRuleOverrides) {
    const auto path = write(
        "[processing]\ngate_floor = 0.05\ngate_size = 5\n\n[[processing.rules]]\ncoded_stain = \"AEC\"\n"
        "gate = \"none\"\n\n[[processing.rules]]\ncoded_stain = \"FR\"\ngate_floor = 0.08\n");
    const Config c = load_config(path);
    EXPECT_EQ(c.processing.defaults.gate, (ImportanceGate{GateKind::Median, 5, 0.05}));
    ASSERT_EQ(c.processing.rules.size(), 2u);
    EXPECT_EQ(c.processing.rules[0].applied_to(c.processing.defaults).gate, (ImportanceGate{GateKind::None, 5, 0.05}));
    EXPECT_EQ(c.processing.rules[1].applied_to(c.processing.defaults).gate,
              (ImportanceGate{GateKind::Median, 5, 0.08}));
    EXPECT_EQ(load_config(write(to_toml(c))), c);
    // The floor must stay below od_background (0.17), also where a rule leaves it to the defaults.
    const auto high = write("[processing]\ngate_floor = 0.2\n");
    EXPECT_NE(error_of(high).find(":2: processing.gate_floor: gate floor must be within [0, od_background"),
              std::string::npos)
        << error_of(high);
    const auto rule = write("[[processing.rules]]\nstain = \"H-DAB\"\nod_background = 0.05\n");
    EXPECT_NE(error_of(rule).find("processing.rules[0].gate: gate floor must be within"), std::string::npos)
        << error_of(rule);
    const auto kind = write("[processing]\ngate = \"open\"\n");
    EXPECT_EQ(error_of(kind), kind + ":2: processing.gate: must be \"median\" or \"none\", got \"open\"");
}

TEST_F(ConfigTest, RuleErrorsPointAtTheRule) {
    const auto path = write(
        "[[processing.rules]]\ncalling_ae = \"A\"\nskip = true\n\n[[processing.rules]]\nskip = true\nstain = "
        "\"H-E\"\n");
    EXPECT_EQ(error_of(path), path +
                                  ":6: processing.rules[1].skip: a rule either skips or sets stain, channel, "
                                  "od_background, od_full or a gate, not both");
    const auto no_action = write("[[processing.rules]]\ncalling_ae = \"A\"\n");
    EXPECT_EQ(error_of(no_action), no_action +
                                       ":1: processing.rules[0]: a rule needs an action: skip = true, stain, "
                                       "channel, od_background, od_full or a gate");
    // H-E has no dab channel, and the rule leaves the channel at the default "dab".
    const auto mismatch = write("[[processing.rules]]\nstain = \"H-E\"\n");
    const std::string message = error_of(mismatch);
    EXPECT_EQ(message.rfind(mismatch + ":1: processing.rules[0].channel: ", 0), 0u) << message;
}

TEST_F(ConfigTest, TomlSyntaxErrorsGiveLineAndColumn) {
    const auto path = write("[dicom]\nport = = 3\n");
    const std::string message = error_of(path);
    EXPECT_EQ(message.rfind(path + ":2:", 0), 0u) << message;
    EXPECT_NE(message.find("invalid TOML"), std::string::npos) << message;
}

TEST_F(ConfigTest, PrintedConfigReadsBackEqual) {
    Config c;
    c.dicom.ae_title = "RT";
    c.dicom.port = 0;
    c.dicom.allowed_calling_aes = {"A", "B C"};
    c.storage.path = "/tmp/with \"quotes\" and \\";
    c.storage.min_free_bytes = 12345;
    c.jobs.threads_per_job = 4;
    c.jobs.strip_delay_ms = 250;
    c.jobs.fault_retry_initial_seconds = 2;
    c.jobs.fault_retry_max_seconds = 60;
    c.jobs.max_interruptions = 7;
    c.jobs.incomplete_grace_seconds = 12;
    c.processing.defaults.codec = FrameCodec::JpegBaseline;
    c.processing.defaults.jpeg_quality = 75;
    c.processing.skip_he = false;
    c.processing.defaults.omit_start_level = false;
    c.processing.defaults.parametric_map = true;
    c.processing.defaults.range = {0.12, 1.75};
    c.processing.rules.push_back(ProcessingRule{"", "*CD3*", "", "", false, "H-E-DAB", "dab"});
    c.processing.rules.push_back(ProcessingRule{"", "", "", "SCANNER", true, "", ""});
    c.processing.rules.push_back(ProcessingRule{"ZN*", "", "", "", false, "", "", 0.3, std::nullopt});
    c.destinations["pacs"] = Destination{"PACS", "10.1.2.3", 11113, {"1.2.840.10008.1.2", "1.2.840.10008.1.2.5"}};
    c.destinations["with space"] = Destination{"X", "h", 1, {}};
    c.destinations["tls"] = Destination{"T", "h", 2, {}, TlsSettings{"", "", "/ca", TlsProfile::Bcp195Extended, false}};
    c.destinations["mtls"] = Destination{"M", "h", 3, {}, TlsSettings{"/c", "/k", "/ca", TlsProfile::Bcp195, false}};
    c.outbox.retry_initial_seconds = 5;
    c.outbox.max_attempts = 0;
    c.log.level = LogLevel::Debug;
    c.log.format = LogFormat::Json;
    c.http.tokens_file = "/etc/scalestain/tokens";
    c.http.max_frames_per_request = 17;
    c.http.max_concurrent_per_client = 3;
    c.http.trusted_proxies = {"10.0.0.0/8", "::1", "192.0.2.7"};
    c.http.public_url = "https://pacs.example.org/scalestain";
    c.audit.path = "/var/log/scalestain/audit.log";
    c.http.tls = TlsSettings{"/c.pem", "/k.pem", "/ca.pem", TlsProfile::Bcp195Extended, true};
    EXPECT_EQ(load_config(write(to_toml(c))), c) << to_toml(c);
    EXPECT_EQ(load_config(write(to_toml(Config{}))), Config{});
}

// The schema (config_keys) is the one list of keys: each key once, typed and described, and the reader
// behind it takes every key's printed default as that default, refuses every key given a value of another
// type naming the key, and refuses an unknown key in every table listing exactly the schema's keys.
bool in_entry(const ConfigKey& k) {
    return k.path.find("NAME") != std::string::npos || k.path.find("[]") != std::string::npos;
}
bool is_table(const ConfigKey& k) { return k.type == "table"; }
bool is_value(const ConfigKey& k) {
    return !in_entry(k) && k.type != "table" && !k.type.ends_with("tables") && !k.type.starts_with("tables");
}

TEST_F(ConfigTest, SchemaListsEachKeyOnceTypedAndDescribed) {
    const std::vector<ConfigKey> keys = config_keys();
    std::set<std::string> paths;
    for (const auto& k : keys) {
        EXPECT_TRUE(paths.insert(k.path).second) << "listed twice: " << k.path;
        EXPECT_FALSE(k.type.empty()) << k.path;
        EXPECT_FALSE(k.description.empty()) << k.path;
        EXPECT_EQ(k.description.find('\t'), std::string::npos) << k.path;
        if (is_value(k)) EXPECT_FALSE(k.default_toml.empty()) << "a fixed key has a default: " << k.path;
    }
    const auto port = std::find_if(keys.begin(), keys.end(), [](const ConfigKey& k) { return k.path == "dicom.port"; });
    ASSERT_NE(port, keys.end());
    EXPECT_EQ(port->type, "integer");
    EXPECT_EQ(port->default_toml, "11112");
    EXPECT_EQ(port->allowed, "0..65535");
    for (const std::string path : {"destinations.NAME.host", "processing.rules[].stain", "http.tls.profile"})
        EXPECT_EQ(paths.count(path), 1u) << path;
    EXPECT_NE(config_schema_text().find("dicom.port\tinteger\t11112\t0..65535\t"), std::string::npos);
}

TEST_F(ConfigTest, EverySchemaDefaultReadsBackAsTheDefault) {
    for (const auto& k : config_keys()) {
        if (!is_value(k)) continue;
        EXPECT_EQ(load_config("", {k.path + "=" + k.default_toml}), Config{}) << k.path << "=" << k.default_toml;
    }
}

TEST_F(ConfigTest, EverySchemaKeyRefusesAValueOfAnotherType) {
    for (const auto& k : config_keys()) {
        if (!is_value(k)) continue;
        const std::string set = k.path + "={x=1}";
        EXPECT_EQ(error_of("", {set}).rfind("--set " + set + ": " + k.path + ": expected ", 0), 0u)
            << error_of("", {set});
    }
}

TEST_F(ConfigTest, EveryTableRefusesUnknownKeysListingTheSchemasKeys) {
    const std::vector<ConfigKey> keys = config_keys();
    for (const auto& table : keys) {
        if (!is_table(table) || in_entry(table)) continue;
        std::string known;
        for (const auto& k : keys)
            if (k.path.starts_with(table.path + ".") && k.path.find('.', table.path.size() + 1) == std::string::npos &&
                !in_entry(k))
                known += (known.empty() ? "" : ", ") + k.path.substr(table.path.size() + 1);
        const std::string set = table.path + ".no_such_key=1";
        EXPECT_EQ(error_of("", {set}),
                  "--set " + set + ": " + table.path + ".no_such_key: unknown key (known keys here: " + known + ")");
    }
}

TEST_F(ConfigTest, TheShippedExampleLoads) {
    const Config c = load_config(std::string(SCALESTAIN_TEST_DATA) + "/../../deploy/scalestaind.toml");
    EXPECT_EQ(c.dicom.port, 11112);
    // A fresh install sends nothing anywhere until its archive is named: the example destination is commented.
    EXPECT_TRUE(c.destinations.empty());
    ASSERT_EQ(c.processing.rules.size(), 3u);
    EXPECT_EQ(c.processing.rules[1].od_background, 0.08);
    EXPECT_EQ(c.http.max_frames_per_request, HttpConfig{}.max_frames_per_request);
    EXPECT_EQ(c.http.max_concurrent_per_client, HttpConfig{}.max_concurrent_per_client);
}

}  // namespace
