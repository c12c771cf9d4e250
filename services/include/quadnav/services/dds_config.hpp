#pragma once
// Which Cyclone DDS configuration a process uses, resolved once with clear errors.

#include <string>

namespace quadnav::services {

/// The Cyclone configuration for a process, in order of precedence:
///   1. `flag_value` (--dds-config): a file path, "loopback" for the built-in loopback-only
///      configuration, "shm" for it with iceoryx shared memory (deploy/cyclonedds/shm.xml), or
///      "env" to defer to CYCLONEDDS_URI;
///   2. the CYCLONEDDS_URI environment variable, when set (file:// paths are checked);
///   3. the built-in loopback configuration, so nothing leaves this machine by accident.
/// Returns the XML (or Cyclone URI list) to hand to dds_create_domain. Throws
/// std::runtime_error naming the file when a configuration file is missing or unreadable, and
/// when the configuration enables shared memory but iceoryx's RouDi daemon is not running
/// (without it, every participant would wait a minute for RouDi and then abort).
std::string resolve_dds_config(const std::string& flag_value);

/// True when an iceoryx RouDi daemon runs on this host (it holds /tmp/roudi.lock).
bool roudi_running();

/// The built-in loopback-only configuration (deploy/cyclonedds/loopback.xml).
const std::string& loopback_dds_config();

}  // namespace quadnav::services
