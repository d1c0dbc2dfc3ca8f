// DCMTK's storescp as a real C-STORE destination for the retrieve and forwarding tests: started on a
// given port, writing every received data set bit-preserving into a folder, killed on destruction.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "net_test_support.hpp"

namespace net_test {

class StoreScpProcess {
public:
    // +B: written exactly as received; +xa: every transfer syntax DCMTK knows.
    StoreScpProcess(std::string ae_title, int port, std::string output_dir)
        : StoreScpProcess(std::move(ae_title), port, std::move(output_dir), {"+xa", "+B"}) {}
    // With other storescp options instead of "+xa +B" (none: storescp's default, uncompressed only).
    StoreScpProcess(std::string ae_title, int port, std::string output_dir, std::vector<std::string> options)
        : ae_(std::move(ae_title)), port_(port), dir_(std::move(output_dir)) {
        std::filesystem::create_directories(dir_);
        const std::string port_text = std::to_string(port_);
        std::vector<std::string> args = {"storescp", "-aet", ae_};
        args.insert(args.end(), options.begin(), options.end());
        args.insert(args.end(), {"-od", dir_, port_text});
        std::vector<char*> argv;
        for (std::string& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        pid_ = ::fork();
        if (pid_ < 0) throw std::runtime_error("fork failed");
        if (pid_ == 0) {
            ::execvp("storescp", argv.data());
            ::_exit(127);
        }
        const std::string echo = "echoscu -aec " + ae_ + " 127.0.0.1 " + port_text;
        if (!wait_until([&] { return run(echo).exit_code == 0; }))
            throw std::runtime_error("storescp did not start on port " + port_text);
    }
    ~StoreScpProcess() {
        ::kill(pid_, SIGTERM);
        int status = 0;
        ::waitpid(pid_, &status, 0);
    }
    StoreScpProcess(const StoreScpProcess&) = delete;
    StoreScpProcess& operator=(const StoreScpProcess&) = delete;

    // The files received so far.
    std::vector<std::string> received() const {
        std::vector<std::string> files;
        for (const auto& entry : std::filesystem::directory_iterator(dir_))
            if (entry.is_regular_file()) files.push_back(entry.path().string());
        return files;
    }

private:
    std::string ae_;
    int port_;
    std::string dir_;
    pid_t pid_ = -1;
};

}  // namespace net_test
