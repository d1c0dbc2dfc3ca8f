// scalestaind: the Scale Stain DICOM daemon. This only reads the command line and the configuration and
// runs service/daemon/daemon.hpp's Daemon until SIGTERM/SIGINT; errors become one line on stderr and an exit code.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/base/error.hpp"
#include "service/daemon/config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/common/error_status.hpp"
#include "service/common/log.hpp"

namespace {

// Read when no --config is given and the file exists.
constexpr const char* kDefaultConfig = "/etc/scalestain/scalestaind.toml";

constexpr const char* kUsage =
    "usage: scalestaind [--config FILE] [--set KEY=VALUE ...] [--print-config] [--print-schema]\n"
    "                   [--help] [--version]\n"
    "\n"
    "  --config FILE     TOML configuration (default /etc/scalestain/scalestaind.toml if it exists;\n"
    "                    deploy/scalestaind.toml documents every key)\n"
    "  --set KEY=VALUE   override one key, e.g. --set dicom.port=11112 --set 'dicom.allowed_calling_aes=[\"A\"]'\n"
    "  --print-config    print the effective configuration as TOML and exit\n"
    "  --print-schema    list every key (type, default, allowed values, meaning), tab-separated, and exit\n"
    "\n"
    "Stops cleanly on SIGTERM or SIGINT.\n";

struct Arguments {
    std::string config;
    std::vector<std::string> overrides;
    bool print_config = false;
    bool print_schema = false;
    bool help = false;
    bool version = false;
};

Arguments parse(int argc, char** argv) {
    using scalestain::Error;
    using scalestain::ErrorCode;
    Arguments a;
    bool config_given = false;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        auto value = [&](const std::string& name) -> std::string {
            if (arg.size() > name.size() && arg.compare(0, name.size() + 1, name + "=") == 0)
                return arg.substr(name.size() + 1);
            if (arg != name) return {};
            if (i + 1 >= argc) throw Error(ErrorCode::InvalidArgument, "missing value of " + name);
            return argv[++i];
        };
        if (arg == "--help" || arg == "-h") a.help = true;
        else if (arg == "--version") a.version = true;
        else if (arg == "--print-config") a.print_config = true;
        else if (arg == "--print-schema") a.print_schema = true;
        else if (arg == "--config" || arg.starts_with("--config=")) {
            a.config = value("--config");
            config_given = true;
        } else if (arg == "--set" || arg.starts_with("--set=")) a.overrides.push_back(value("--set"));
        else throw Error(ErrorCode::InvalidArgument, "unknown argument '" + arg + "' (try --help)");
    }
    std::error_code ec;
    if (!config_given && std::filesystem::exists(kDefaultConfig, ec)) a.config = kDefaultConfig;
    return a;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        const Arguments args = parse(argc, argv);
        if (args.help) {
            std::fputs(kUsage, stdout);
            return 0;
        }
        if (args.version) {
            std::printf("scalestaind %s\n", SCALESTAIN_VERSION);
            return 0;
        }
        if (args.print_schema) {
            std::fputs(scalestain::config_schema_text().c_str(), stdout);
            return 0;
        }
        scalestain::Config config = scalestain::load_config(args.config, args.overrides);
        if (args.print_config) {
            std::fputs(scalestain::to_toml(config).c_str(), stdout);
            return 0;
        }
        scalestain::Daemon daemon(std::move(config));
        try {
            daemon.start();
        } catch (const scalestain::Error& e) {
            scalestain::log_error("start_failed", {{"error", scalestain::to_string(e.code())}, {"message", e.what()}});
            return scalestain::exit_code(e.code());
        }
        daemon.wait();
        daemon.stop();
        return 0;
    } catch (const scalestain::Error& e) {
        std::fprintf(stderr, "scalestaind: %s\n", e.what());
        return scalestain::exit_code(e.code());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "scalestaind: internal error: %s\n", e.what());
        return 70;
    }
}
