#include "quadnav/services/domain_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include <fmt/format.h>

namespace quadnav::services {

namespace {

std::filesystem::path lock_dir() {
  const char* env = std::getenv("QUADNAV_LOCK_DIR");
  return (env != nullptr && *env != '\0') ? std::filesystem::path(env)
                                          : std::filesystem::path("/tmp/quadnav-locks");
}

std::string read_holder(int fd) {
  char buf[512];
  const ssize_t n = pread(fd, buf, sizeof buf - 1, 0);
  std::string s(buf, n > 0 ? static_cast<size_t>(n) : 0);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s.empty() ? "another process" : s;
}

}  // namespace

bool DomainLock::try_take(uint32_t domain, const std::string& holder, DomainLock* lock,
                          std::string* held_by) {
  return try_lock(domain, holder, lock, held_by, LOCK_EX, true);
}

bool DomainLock::try_share(uint32_t domain, const std::string& holder, DomainLock* lock,
                           std::string* held_by) {
  return try_lock(domain, holder, lock, held_by, LOCK_SH, true);
}

bool DomainLock::is_free(uint32_t domain) {
  DomainLock probe;
  std::string ignored;
  return try_lock(domain, "", &probe, &ignored, LOCK_EX, false);
}

bool DomainLock::try_lock(uint32_t domain, const std::string& holder, DomainLock* lock,
                          std::string* held_by, int operation, bool describe) {
  const std::filesystem::path dir = lock_dir();
  std::error_code ec;
  if (std::filesystem::create_directories(dir, ec)) {
    // shared by every user of the machine, as the DDS domains are
    chmod(dir.c_str(), 01777);
  }
  const std::filesystem::path file = dir / fmt::format("domain-{}.lock", domain);
  // An existing lock is opened without O_CREAT: with fs.protected_regular (Debian sets 2) an
  // O_CREAT open of another user's file in a sticky world-writable folder fails with EACCES,
  // root's too. A new one is made with O_EXCL (another process may make it first: open that).
  // One this user may not write (made 0644 by an older quadnav) is locked read-only: flock
  // does not need write access, only the holder's description goes unwritten.
  int fd = -1;
  for (int attempt = 0; attempt < 3 && fd < 0; ++attempt) {
    fd = open(file.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0 && errno == EACCES) fd = open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 && errno == ENOENT) {
      fd = open(file.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      if (fd < 0 && errno != EEXIST) break;
    }
  }
  if (fd < 0) {
    throw std::runtime_error(
        fmt::format("cannot open the DDS domain lock {}: {} (set "
                    "QUADNAV_LOCK_DIR to a writable folder)",
                    file.string(), std::strerror(errno)));
  }
  // every user takes the same locks: not the umask's 0644 (the owner alone may change it)
  (void)fchmod(fd, 0666);
  if (flock(fd, operation | LOCK_NB) != 0) {
    const int err = errno;
    if (err == EWOULDBLOCK) *held_by = read_holder(fd);
    close(fd);
    if (err != EWOULDBLOCK) {
      throw std::runtime_error(
          fmt::format("cannot lock {}: {}", file.string(), std::strerror(err)));
    }
    return false;
  }
  const std::string text = fmt::format("pid {}: {}\n", getpid(), holder);
  if (describe && (ftruncate(fd, 0) != 0 || pwrite(fd, text.data(), text.size(), 0) < 0)) {
    // the claim holds without its description; a refused run then says "another process"
  }
  *lock = DomainLock();
  lock->fd_ = fd;
  lock->domain_ = domain;
  return true;
}

DomainLock::DomainLock(DomainLock&& other) noexcept : fd_(other.fd_), domain_(other.domain_) {
  other.fd_ = -1;
}

DomainLock& DomainLock::operator=(DomainLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = other.fd_;
    domain_ = other.domain_;
    other.fd_ = -1;
  }
  return *this;
}

pid_t holder_pid(const std::string& held_by) {
  if (held_by.rfind("pid ", 0) != 0) return -1;
  const long pid = std::strtol(held_by.c_str() + 4, nullptr, 10);
  return pid > 0 ? static_cast<pid_t>(pid) : -1;
}

DomainLock::~DomainLock() {
  if (fd_ >= 0) close(fd_);  // the description stays in the file; the lock is what counts
}

std::vector<DomainLock> claim_domains(uint32_t first, int count, bool exact,
                                      const std::string& holder) {
  constexpr uint32_t kLastDomain = 232;  // Cyclone's domain ids end here
  std::vector<DomainLock> locks;
  std::string held_by;
  for (uint32_t d = first; static_cast<int>(locks.size()) < count; ++d) {
    if (d > kLastDomain) {
      throw std::invalid_argument(
          fmt::format("only {} of the {} DDS domains needed are free on this machine from {} to {}",
                      locks.size(), count, first, kLastDomain));
    }
    DomainLock lock;
    if (DomainLock::try_take(d, holder, &lock, &held_by)) {
      locks.push_back(std::move(lock));
      continue;
    }
    if (exact) {
      // where the next `count` free domains in a row start, for the message
      uint32_t free_from = d + 1;
      for (uint32_t e = d + 1; e <= kLastDomain && e - free_from < static_cast<uint32_t>(count);
           ++e) {
        if (!DomainLock::is_free(e)) free_from = e + 1;
      }
      throw std::invalid_argument(fmt::format(
          "DDS domain {} is in use on this machine by {}; two process sets on one domain would "
          "read each other's topics: wait for it, stop it, or start from a free domain (e.g. "
          "{})",
          d, held_by, free_from));
    }
  }
  return locks;
}

std::optional<std::vector<DomainLock>> claim_domains_or_explain(const std::string& program,
                                                                uint32_t first, int count) {
  try {
    return claim_domains(first, count, true, program);
  } catch (const std::exception& e) {
    std::cerr << program << ": " << e.what() << " (--domain chooses another)\n";
    return std::nullopt;
  }
}

}  // namespace quadnav::services
