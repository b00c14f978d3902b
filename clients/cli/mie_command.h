// `penumbra mie`: Lorenz-Mie results for one sphere, or an RGB phase table for a droplet
// cloud (preset or explicit) or for a user's table file. DESIGN.md section 2a.
#pragma once

#include <string>
#include <vector>

namespace penumbra::cli {

// args: everything after "mie". Returns the process exit status (0 ok, 2 usage or bad input).
int mie_command(const std::vector<std::string>& args);

// The usage lines, for `penumbra` with no or bad arguments.
const char* mie_usage();

}  // namespace penumbra::cli
