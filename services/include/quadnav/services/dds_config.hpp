#pragma once
// Which Cyclone DDS configuration a process uses, resolved once with clear errors.

#include <stdexcept>
#include <string>

namespace quadnav::services {

/// The configuration is sound but what it needs on this host is not there yet (iceoryx's RouDi
/// for shared memory): a service exits kExitDdsError (3), which systemd restarts, not
/// kExitUsage, which it does not.
class DdsUnavailable final : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The Cyclone configuration for a process, in order of precedence:
///   1. `flag_value` (--dds-config): a file path (or a comma-separated list of them, merged
///      later over earlier, as Cyclone merges lists), "loopback" for the built-in loopback-only
///      configuration, "shm" for it with iceoryx shared memory (deploy/cyclonedds/shm.xml), or
///      "env" to defer to CYCLONEDDS_URI;
///   2. the CYCLONEDDS_URI environment variable, when set (XML, or file:// paths and plain
///      paths, one or a comma-separated list; each file is checked);
///   3. the built-in loopback configuration, so nothing leaves this machine by accident.
/// Returns the XML (or Cyclone URI list) to hand to dds_create_domain. Throws
/// std::runtime_error naming the file when a configuration file is missing or unreadable, and
/// DdsUnavailable when the configuration enables shared memory but iceoryx's RouDi daemon is
/// not running (without it, every participant would wait a minute for RouDi and then abort).
std::string resolve_dds_config(const std::string& flag_value);

/// What resolve_dds_config(flag_value) is made of, for an error about it: "the built-in
/// loopback configuration", or where it came from and each file with the offset its text
/// starts at in what Cyclone was handed, which its messages name ("CYCLONEDDS_URI+N line L").
std::string describe_dds_config(const std::string& flag_value);

/// Throws std::invalid_argument when the configuration `flag_value` stands for (as in
/// resolve_dds_config) enables shared memory, naming `who`. For the lockstep runners (quadnav
/// bench, quadnav train nav
/// --dds-envs): they read state/ground_truth at every 2 ms tick, and Cyclone's iceoryx reader
/// then runs out of chunks (TOO_MANY_CHUNKS_HELD_IN_PARALLEL) and stops delivering within an
/// episode, so a worker would be marked failed with no ground truth.
void refuse_shared_memory(const std::string& flag_value, const std::string& who);

/// True when an iceoryx RouDi daemon runs on this host (it holds /tmp/roudi.lock).
bool roudi_running();

/// The built-in loopback-only configuration (deploy/cyclonedds/loopback.xml).
const std::string& loopback_dds_config();

}  // namespace quadnav::services
