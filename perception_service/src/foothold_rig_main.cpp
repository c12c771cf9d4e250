// foothold_rig: the walking rig of the counterfactual foothold trainer, in a process of its
// own. `quadnav train foothold --labels counterfactual` starts it and talks to it over its
// standard input and output (foothold_rig.hpp); it forks a copy of itself per class at every
// lift-off, which costs half what forking quadnav (libtorch and ~300 libraries) costs.
// Not for running by hand.
#include <unistd.h>

#include <cstdio>

#include "quadnav/perception/foothold_rig.hpp"

int main(int argc, char** /*argv*/) {
  if (argc > 1 || ::isatty(STDIN_FILENO)) {
    std::fprintf(stderr,
                 "foothold_rig: the walking rig `quadnav train foothold --labels counterfactual` "
                 "starts and talks to over its standard input and output; it takes no "
                 "arguments and is not run by hand\n");
    return 2;
  }
  // the protocol keeps standard output for itself: anything printed goes to standard error
  const int out = ::dup(STDOUT_FILENO);
  ::dup2(STDERR_FILENO, STDOUT_FILENO);
  return quadnav::perception::serve_foothold_rig(STDIN_FILENO, out);
}
