// The CLI's commands. Each takes the arguments after its name, returns the process exit status, and may
// throw scalestain::Error, which main() reports in one line and maps to an exit code.
#pragma once

#include <string>
#include <vector>

namespace scalestain::cli {

using Args = std::vector<std::string>;

int run_stains(const Args& args);
int run_deconvolve(const Args& args);
int run_pyramid(const Args& args);
int run_info(const Args& args);
int run_convert(const Args& args);
int run_synth(const Args& args);
int run_token(const Args& args);
int run_job(const Args& args);

}  // namespace scalestain::cli
