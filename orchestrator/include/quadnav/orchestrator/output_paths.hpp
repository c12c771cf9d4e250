#pragma once
// Where a command writes: checked before any work, so an unwritable --out, --csv or --plot is a
// usage error (exit 2) named by its option, not a failure found after the work.

#include <filesystem>
#include <stdexcept>
#include <string>

namespace quadnav::orchestrator {

class OutputPathError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Creates `dir` and its parents and checks files can be made in it; throws OutputPathError
/// naming `option` and the reason.
void prepare_output_dir(const std::filesystem::path& dir, const std::string& option);

/// Creates the folder of `file` and checks `file` can be written (an existing one is kept as it
/// is; an absent one is not made here).
void prepare_output_file(const std::filesystem::path& file, const std::string& option);

/// As the two above, for a command line: the reason goes to stderr after "`command`: ", and
/// false says the command is to exit with kExitUsage.
bool output_dir_ready(const std::string& command, const std::filesystem::path& dir,
                      const std::string& option);
bool output_file_ready(const std::string& command, const std::filesystem::path& file,
                       const std::string& option);

}  // namespace quadnav::orchestrator
