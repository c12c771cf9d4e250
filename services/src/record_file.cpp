#include "quadnav/services/record_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <filesystem>
#include <system_error>
#include <utility>

#include <fmt/format.h>

namespace quadnav::records {
namespace {

constexpr std::array<unsigned char, 8> kMagic = {0x51, 0x4E, 0x52, 0x45, 0x43, 0x0D, 0x0A, 0x1A};

// CRC-32 tables for slicing by 8: kCrcTables[k][b] is the CRC register after byte b followed
// by k zero bytes, for the reflected IEEE polynomial 0xEDB88320. Eight bytes then take eight
// lookups instead of eight dependent ones.
using CrcTables = std::array<std::array<uint32_t, 256>, 8>;
constexpr CrcTables make_crc_tables() {
  CrcTables t{};
  for (uint32_t b = 0; b < 256; ++b) {
    uint32_t c = b;
    for (int bit = 0; bit < 8; ++bit) c = (c & 1u) != 0 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[0][b] = c;
  }
  for (size_t k = 1; k < t.size(); ++k) {
    for (size_t b = 0; b < 256; ++b) t[k][b] = (t[k - 1][b] >> 8) ^ t[0][t[k - 1][b] & 0xFFu];
  }
  return t;
}
constexpr CrcTables kCrcTables = make_crc_tables();

std::string errno_text(int err) { return std::generic_category().message(err); }

// Copies bytes [from, to) of the open file `path` to the first free `path`.damaged.N and
// returns that name; throws RecordError when it cannot, before anything is cut off.
std::string keep_aside(int fd, const std::string& path, uint64_t from, uint64_t to) {
  std::string name;
  int out = -1;
  for (int n = 1; n < 1000 && out < 0; ++n) {
    name = path + ".damaged." + std::to_string(n);
    out = ::open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (out < 0 && errno != EEXIST) break;
  }
  if (out < 0) {
    throw RecordError(path + ": damaged records found, and they cannot be kept aside in " + name +
                      " (" + errno_text(errno) + "): nothing was cut off");
  }
  std::array<char, 1 << 16> buffer{};
  for (uint64_t at = from; at < to;) {
    const ssize_t got = ::pread(fd, buffer.data(), std::min<uint64_t>(buffer.size(), to - at),
                                static_cast<off_t>(at));
    if (got <= 0 || ::write(out, buffer.data(), static_cast<size_t>(got)) != got) {
      const int err = got < 0 ? errno : EIO;
      ::close(out);
      throw RecordError(path + ": damaged records found, and copying them to " + name +
                        " failed (" + errno_text(err) + "): nothing was cut off");
    }
    at += static_cast<uint64_t>(got);
  }
  if (::fsync(out) != 0 || ::close(out) != 0) {
    throw RecordError(path + ": cannot write " + name + " (" + errno_text(errno) +
                      "): nothing was cut off");
  }
  return name;
}

void put_le32(char* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xFFu);
}

uint32_t get_le32(const char* in) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<uint32_t>(static_cast<unsigned char>(in[i])) << (8 * i);
  return v;
}

// the CRC stored with a record: over its length field, then its payload
uint32_t record_crc(const char* length_le, std::string_view payload) {
  return crc32(payload, crc32(length_le, 4));
}

// Closes a file descriptor on destruction.
class UniqueFd final {
 public:
  explicit UniqueFd(int fd) : fd_(fd) {}
  ~UniqueFd() {
    if (fd_ >= 0) ::close(fd_);
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  int get() const { return fd_; }
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_;
};

// Reads up to `size` bytes at `offset`; fewer only at the end of the file. Throws on I/O errors.
size_t read_at(int fd, const std::string& path, uint64_t offset, char* out, size_t size) {
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd, out + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      throw RecordError(
          fmt::format("{}: cannot read at byte {}: {}", path, offset + done, errno_text(errno)));
    }
    if (n == 0) break;
    done += static_cast<size_t>(n);
  }
  return done;
}

// Writes all `size` bytes at `offset`; returns 0 or the errno of the failure.
int write_at(int fd, uint64_t offset, const char* data, size_t size) {
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pwrite(fd, data + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (n == 0) return EIO;  // a regular file never takes nothing; do not spin on it
    done += static_cast<size_t>(n);
  }
  return 0;
}

std::array<char, kFileHeaderBytes> make_header(uint32_t kind) {
  std::array<char, kFileHeaderBytes> header{};
  for (size_t i = 0; i < kMagic.size(); ++i) header[i] = static_cast<char>(kMagic[i]);
  put_le32(header.data() + 8, kFormatVersion);
  put_le32(header.data() + 12, kind);
  return header;
}

std::string hex_bytes(const char* data, size_t size) {
  std::string out;
  for (size_t i = 0; i < size; ++i) {
    if (i > 0) out += ' ';
    out += fmt::format("{:02X}", static_cast<unsigned char>(data[i]));
  }
  return out;
}

// The size of the open regular file `fd`; throws for anything else.
uint64_t file_size(int fd, const std::string& path) {
  struct stat st {};
  if (::fstat(fd, &st) != 0)
    throw RecordError(fmt::format("{}: cannot stat: {}", path, errno_text(errno)));
  if (!S_ISREG(st.st_mode)) throw RecordError(path + ": not a regular file");
  return static_cast<uint64_t>(st.st_size);
}

// Throws unless the file starts with the header of a `kind` record file of this version.
void check_header(int fd, const std::string& path, uint32_t kind, uint64_t size) {
  std::array<char, kFileHeaderBytes> header{};
  const size_t got = read_at(fd, path, 0, header.data(), header.size());
  if (size < kFileHeaderBytes || got < kFileHeaderBytes) {
    throw RecordError(fmt::format("{}: too short for a record file header ({} of {} bytes)", path,
                                  got, kFileHeaderBytes));
  }
  const auto expected = make_header(kind);
  if (!std::equal(kMagic.begin(), kMagic.end(), header.begin(),
                  [](unsigned char m, char h) { return m == static_cast<unsigned char>(h); })) {
    throw RecordError(fmt::format("{}: not a quadnav record file (starts {}, expected {})", path,
                                  hex_bytes(header.data(), kMagic.size()),
                                  hex_bytes(expected.data(), kMagic.size())));
  }
  const uint32_t version = get_le32(header.data() + 8);
  if (version != kFormatVersion) {
    throw RecordError(fmt::format("{}: record format version {}; this build reads version {}", path,
                                  version, kFormatVersion));
  }
  const uint32_t found = get_le32(header.data() + 12);
  if (found != kind) {
    throw RecordError(
        fmt::format("{}: holds {} records, not {}", path, kind_name(found), kind_name(kind)));
  }
}

// Walks the records after the header up to `size`, passing each intact one to `on_record` if
// given, and stops at the first torn or corrupt one.
ReadResult scan(int fd, const std::string& path, uint64_t size, const RecordCallback* on_record) {
  ReadResult result;
  result.file_bytes = size;
  uint64_t offset = kFileHeaderBytes;
  std::string payload;
  while (offset < size) {
    const uint64_t index = result.records;
    const std::string where = fmt::format("record {} at byte {}: ", index, offset);
    // sizes come from `size`, not from what a read returns, so a file that grows meanwhile
    // is still read only up to `size`
    std::array<char, kRecordHeaderBytes> head{};
    const uint64_t left = size - offset;
    if (left < head.size()) {
      result.problem =
          where + fmt::format("truncated record header ({} of {} bytes)", left, head.size());
      break;
    }
    if (read_at(fd, path, offset, head.data(), head.size()) < head.size()) {
      result.problem = where + "truncated record header (the file shrank while being read)";
      break;
    }
    const uint32_t length = get_le32(head.data());
    const uint32_t stored_crc = get_le32(head.data() + 4);
    // checked before anything is allocated for it
    if (length > kMaxRecordBytes) {
      result.problem = where + fmt::format("record length {} exceeds the limit of {} bytes", length,
                                           kMaxRecordBytes);
      break;
    }
    const uint64_t available = size - offset - kRecordHeaderBytes;
    if (available < length) {
      result.problem = where + fmt::format("truncated payload ({} of {} bytes)", available, length);
      break;
    }
    payload.resize(length);
    if (read_at(fd, path, offset + kRecordHeaderBytes, payload.data(), length) < length) {
      result.problem = where + "truncated payload (the file shrank while being read)";
      break;
    }
    const uint32_t crc = record_crc(head.data(), payload);
    if (crc != stored_crc) {
      result.problem =
          where + fmt::format("CRC mismatch (stored {:#010x}, computed {:#010x})", stored_crc, crc);
      break;
    }
    offset += kRecordHeaderBytes + length;
    ++result.records;
    if (on_record != nullptr && !(*on_record)(payload, index)) {
      result.stopped = offset < size;
      break;
    }
  }
  result.intact_bytes = offset;
  result.dropped_bytes = result.problem.empty() ? 0 : size - offset;
  return result;
}

void sync_directory_of(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (fd.get() < 0 || ::fsync(fd.get()) != 0) {
    throw RecordError(
        fmt::format("{}: cannot sync its folder {}: {}", path, dir.string(), errno_text(errno)));
  }
}

// Creates the record file at `path` holding only the header, durably. Returns its descriptor,
// or -1 when another process created `path` first.
int create_file(const std::string& path, uint32_t kind) {
  static std::atomic<uint64_t> serial{0};
  const std::string temp = fmt::format("{}.tmp.{}.{}", path, ::getpid(), serial++);
  UniqueFd fd(::open(temp.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (fd.get() < 0) {
    throw RecordError(
        fmt::format("{}: cannot create the record file: {}", path, errno_text(errno)));
  }
  const auto header = make_header(kind);
  int err = write_at(fd.get(), 0, header.data(), header.size());
  if (err == 0 && ::fdatasync(fd.get()) != 0) err = errno;
  // link, unlike rename, never replaces a file that appeared meanwhile
  if (err == 0 && ::link(temp.c_str(), path.c_str()) != 0) err = errno;
  ::unlink(temp.c_str());
  if (err == EEXIST) return -1;
  if (err != 0) {
    throw RecordError(fmt::format("{}: cannot create the record file: {}", path, errno_text(err)));
  }
  sync_directory_of(path);
  return fd.release();
}

}  // namespace

uint32_t crc32(const void* data, size_t size, uint32_t previous) {
  const auto* p = static_cast<const unsigned char*>(data);
  const CrcTables& t = kCrcTables;
  uint32_t c = previous ^ 0xFFFFFFFFu;
  for (; size >= 8; size -= 8, p += 8) {
    const uint32_t lo =
        c ^ (uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24);
    const uint32_t hi =
        uint32_t{p[4]} | uint32_t{p[5]} << 8 | uint32_t{p[6]} << 16 | uint32_t{p[7]} << 24;
    c = t[7][lo & 0xFFu] ^ t[6][(lo >> 8) & 0xFFu] ^ t[5][(lo >> 16) & 0xFFu] ^ t[4][lo >> 24] ^
        t[3][hi & 0xFFu] ^ t[2][(hi >> 8) & 0xFFu] ^ t[1][(hi >> 16) & 0xFFu] ^ t[0][hi >> 24];
  }
  for (; size > 0; --size, ++p) c = t[0][(c ^ *p) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::string kind_name(uint32_t kind) {
  std::string text;
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<char>((kind >> (8 * i)) & 0xFFu);
    if (c < 0x20 || c > 0x7E) return fmt::format("{:#010x}", kind);
    text += c;
  }
  return "'" + text + "'";
}

ReadResult read_records(const std::string& path, uint32_t kind, const RecordCallback& on_record) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) {
    if (errno == ENOENT) throw RecordError(path + ": record file not found");
    throw RecordError(fmt::format("{}: cannot open: {}", path, errno_text(errno)));
  }
  const uint64_t size = file_size(fd.get(), path);
  check_header(fd.get(), path, kind, size);
  return scan(fd.get(), path, size, &on_record);
}

RecordWriter RecordWriter::open(const std::string& path, uint32_t kind, WriterOptions options) {
  RecordWriter writer;
  writer.path_ = path;
  writer.kind_ = kind;
  writer.options_ = options;
  // a file another process creates between the two calls is opened on the next round
  for (int attempt = 0; attempt < 2 && writer.fd_ < 0; ++attempt) {
    writer.fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    if (writer.fd_ >= 0) break;
    if (errno != ENOENT)
      writer.fail(fmt::format("cannot open for appending: {}", errno_text(errno)));
    writer.fd_ = create_file(path, kind);
  }
  if (writer.fd_ < 0) writer.fail("cannot open for appending: it keeps appearing and vanishing");

  if (::flock(writer.fd_, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) writer.fail("another RecordWriter has it open");
    writer.fail(fmt::format("cannot lock: {}", errno_text(errno)));
  }
  const uint64_t size = file_size(writer.fd_, path);
  check_header(writer.fd_, path, kind, size);
  writer.recovered_ = scan(writer.fd_, path, size, nullptr);
  // the bytes cut off are kept aside first, whatever the problem: a record cut short at the end
  // is what a crash mid-append leaves, but a length field damaged to point past the end looks
  // just the same, with whole records behind it
  if (writer.recovered_.intact_bytes < size) {
    const std::string aside = keep_aside(writer.fd_, path, writer.recovered_.intact_bytes, size);
    writer.recovered_.problem += "; the " + std::to_string(size - writer.recovered_.intact_bytes) +
                                 " bytes cut off are kept in " + aside;
  }
  if (writer.recovered_.intact_bytes < size) {
    if (::ftruncate(writer.fd_, static_cast<off_t>(writer.recovered_.intact_bytes)) != 0 ||
        ::fdatasync(writer.fd_) != 0) {
      writer.fail(fmt::format("cannot cut off the damaged tail ({}): {}", writer.recovered_.problem,
                              errno_text(errno)));
    }
  }
  writer.end_ = writer.recovered_.intact_bytes;
  writer.records_ = writer.recovered_.records;
  return writer;
}

RecordWriter::RecordWriter(RecordWriter&& other) noexcept
    : path_(std::move(other.path_)),
      kind_(other.kind_),
      options_(other.options_),
      fd_(std::exchange(other.fd_, -1)),
      end_(other.end_),
      records_(other.records_),
      unsynced_(std::exchange(other.unsynced_, 0)),
      broken_(other.broken_),
      recovered_(std::move(other.recovered_)),
      frame_(std::move(other.frame_)) {}

RecordWriter& RecordWriter::operator=(RecordWriter&& other) noexcept {
  if (this != &other) {
    close_quietly();
    path_ = std::move(other.path_);
    kind_ = other.kind_;
    options_ = other.options_;
    fd_ = std::exchange(other.fd_, -1);
    end_ = other.end_;
    records_ = other.records_;
    unsynced_ = std::exchange(other.unsynced_, 0);
    broken_ = other.broken_;
    recovered_ = std::move(other.recovered_);
    frame_ = std::move(other.frame_);
  }
  return *this;
}

RecordWriter::~RecordWriter() { close_quietly(); }

void RecordWriter::fail(const std::string& what) const { throw RecordError(path_ + ": " + what); }

void RecordWriter::append(const google::protobuf::MessageLite& msg) {
  if (fd_ < 0) fail("cannot append: the writer is closed");
  if (broken_) fail("cannot append: the writer is unusable after an earlier failure");
  const size_t size = msg.ByteSizeLong();
  if (size > kMaxRecordBytes) {
    fail(fmt::format("cannot append a {} of {} bytes: records are limited to {} bytes",
                     msg.GetTypeName(), size, kMaxRecordBytes));
  }
  frame_.resize(kRecordHeaderBytes + size);
  char* payload = frame_.data() + kRecordHeaderBytes;
  if (!msg.SerializeToArray(payload, static_cast<int>(size)))
    fail("cannot serialize a " + msg.GetTypeName());
  put_le32(frame_.data(), static_cast<uint32_t>(size));
  put_le32(frame_.data() + 4, record_crc(frame_.data(), std::string_view(payload, size)));

  const int err = write_at(fd_, end_, frame_.data(), frame_.size());
  if (err != 0) {
    // a partly written record would sit in front of every later one; take it back
    if (::ftruncate(fd_, static_cast<off_t>(end_)) != 0) {
      broken_ = true;
      fail(fmt::format("cannot append record {}: {}; cutting it off again failed too: {}", records_,
                       errno_text(err), errno_text(errno)));
    }
    fail(fmt::format("cannot append record {}: {}", records_, errno_text(err)));
  }
  end_ += frame_.size();
  ++records_;
  ++unsynced_;
  if (options_.sync_every > 0 && unsynced_ >= options_.sync_every) sync();
}

void RecordWriter::sync() {
  if (fd_ < 0) fail("cannot sync: the writer is closed");
  if (::fdatasync(fd_) != 0) {
    // after a failed sync the kernel may have dropped the dirty pages: trust nothing more
    broken_ = true;
    fail(fmt::format("cannot sync: {}", errno_text(errno)));
  }
  unsynced_ = 0;
}

void RecordWriter::close() {
  if (fd_ < 0) return;
  int err = 0;
  if (unsynced_ > 0 && ::fdatasync(fd_) != 0) err = errno;
  if (::close(std::exchange(fd_, -1)) != 0 && err == 0) err = errno;
  unsynced_ = 0;
  if (err != 0) fail(fmt::format("cannot close: {}", errno_text(err)));
}

void RecordWriter::close_quietly() noexcept {
  if (fd_ < 0) return;
  if (unsynced_ > 0) ::fdatasync(fd_);
  ::close(std::exchange(fd_, -1));
  unsynced_ = 0;
}

}  // namespace quadnav::records
