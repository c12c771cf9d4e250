#pragma once
// The text form of CheckpointMeta stored inside every checkpoint, and the checks a user of a
// checkpoint makes against it. Free of libtorch.

#include <string>

#include "quadnav/perception/nets.hpp"

namespace quadnav::perception {

/// Current version of the metadata text; a checkpoint with another one is refused.
inline constexpr int kCheckpointMetaVersion = 1;

/// "key<TAB>value" lines, values escaped (\\, \t, \n); label positions as %.17g numbers.
std::string encode_meta(const CheckpointMeta& meta);

/// Parses encode_meta() text; throws CheckpointError naming `path` and the bad line.
CheckpointMeta decode_meta(const std::string& text, const std::string& path);

/// Throws CheckpointError naming `path` unless `meta` is a `model` checkpoint whose input is
/// width x height (0 means any) and whose label table has the right length for its classes.
void require_meta(const CheckpointMeta& meta, const std::string& path, const std::string& model,
                  int width = 0, int height = 0);

/// The commit this binary was built from (`git describe --dirty` at its last build), or "unknown".
std::string build_git_commit();

/// Now as an ISO-8601 UTC timestamp.
std::string utc_now();

}  // namespace quadnav::perception
